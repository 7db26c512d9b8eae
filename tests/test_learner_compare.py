"""`c4il experiment compare`: two experiments' evaluations side by side, step by step."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from c4il_learner.errors import ConfigError
from c4il_learner.experiments.report import compare_runs
from c4il_learner.training.evaluation import EVALUATIONS_HEADER


def write_evals(folder: Path, rows: list[tuple[int, float]]) -> None:
    folder.mkdir(parents=True)
    with (folder / "evaluations.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(EVALUATIONS_HEADER)
        for step, mean in rows:
            values = {
                "step": step,
                "mean_return": mean,
                "std_return": 1.0,
                "mean_time_balanced_s": mean / 200,
            }
            writer.writerow([values.get(name, 0) for name in EVALUATIONS_HEADER])


def test_rows_pair_the_same_run_at_the_same_steps(tmp_path: Path) -> None:
    write_evals(tmp_path / "a" / "runs" / "combined_s0", [(10_000, 100.0), (20_000, 300.0), (30_000, 900.0)])
    write_evals(tmp_path / "b" / "runs" / "combined_s0", [(10_000, 120.0), (20_000, 250.0)])
    write_evals(tmp_path / "b" / "runs" / "env_s9", [(10_000, 5.0)])  # no counterpart: left out
    table = compare_runs(tmp_path / "a", tmp_path / "b").splitlines()
    assert table[2] == "| combined_s0 | 10,000 | 100 ± 1 | 120 ± 1 | 0.5 s | 0.6 s |"
    assert table[3] == "| combined_s0 | 20,000 | 300 ± 1 | 250 ± 1 | 1.5 s | 1.2 s |"
    assert len(table) == 4


def test_no_common_run_is_an_error_naming_the_folders(tmp_path: Path) -> None:
    write_evals(tmp_path / "a" / "runs" / "env_s0", [(10_000, 1.0)])
    write_evals(tmp_path / "b" / "runs" / "combined_s0", [(10_000, 1.0)])
    with pytest.raises(ConfigError, match=r"no run of .*b has a counterpart"):
        compare_runs(tmp_path / "a", tmp_path / "b")
