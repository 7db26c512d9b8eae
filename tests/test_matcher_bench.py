"""`c4il bench` runs end to end on a tiny budget and prints every figure it promises (no timing asserts)."""

from __future__ import annotations

import re

import pytest

from c4il_learner.cli import main


def test_bench_smoke(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--repeat", "1", "--batch", "8", "--nodes", "8"]) == 0
    out = capsys.readouterr().out
    for text in (
        "per-step reward",
        "pendulum pair",
        "8-node pair",
        "factorised power iteration",
        "dense-K power iteration",
        "speed-up",
        "permutation recovered: True",
        "correspondence solve, preset body",
    ):
        assert text in out
    assert re.search(r"\b(6\d) x +\1 graph nodes +solve +\d+\.\d+ ms", out)  # the 60-node solve


def test_bench_rejects_bad_sizes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--batch", "0"]) == 2
    assert "--batch" in capsys.readouterr().out
