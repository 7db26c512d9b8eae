"""c4il_learner.experiments.figures: the thesis' correspondence figures 3.2, 4.3 and 4.4 from the
shipped robots."""

from __future__ import annotations

from pathlib import Path

from c4il_learner.commands.experiment import run
from c4il_learner.experiments.figures import FIGURES

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_figures_command_writes_three_pngs(tmp_path: Path) -> None:
    import argparse

    assert run(argparse.Namespace(experiment="figures", out=tmp_path, preset="body")) == 0
    for stem, *_ in FIGURES:
        data = (tmp_path / f"{stem}.png").read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000, stem
    assert {p.name for p in tmp_path.iterdir()} == {f"{stem}.png" for stem, *_ in FIGURES}
