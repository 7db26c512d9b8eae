"""`c4il experiment ip2idp --graph`: a run trained through the node graph gives the same files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

C4IL = str(Path(sys.executable).parent / "c4il")


@pytest.mark.timeout(600)
def test_graph_experiment_trains_through_the_nodes_and_writes_the_report(tmp_path: Path) -> None:
    """Composed. The separate graph trains an experiment's run in the GWIL test below, and the same
    graph (`GraphRunner`) with the combined reward in test_learner_batch_env's `c4il train --graph
    separate` and in test_learner_demo: a separate case here repeated them (23 s of a worker)."""
    out = tmp_path / "graph"
    cmd = [C4IL, "experiment", "ip2idp", "--graph", "composed", "--seeds", "1", "--modes", "combined"]
    cmd += ["--timesteps", "2048", "--eval-every", "2048", "--eval-episodes", "1", "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=540)
    assert run.returncode == 0, f"{run.stdout[-3000:]}\n{run.stderr[-2000:]}"
    run_dir = out / "runs" / "combined_s0"
    log = (run_dir / "train.log").read_text()
    assert "started composed_graph" in log
    # The learner really trained on the matcher's reward: every training episode has a
    # correspondence return, from CorrespondenceReward messages that crossed DDS.
    episodes = (run_dir / "episodes.csv").read_text().splitlines()
    column = episodes[0].split(",").index("corr_return")
    assert len(episodes) > 1 and all(float(row.split(",")[column]) > 0 for row in episodes[1:])
    # The matcher's last line counts what it published (in the one process' log).
    assert "'published'" in log
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["num_timesteps"] >= 2048
    assert "| combined | 1/1 |" in (out / "results.md").read_text()


@pytest.mark.timeout(600)
def test_gwil_reward_trains_through_the_graph_from_the_learners_own_reading_of_the_bag(
    tmp_path: Path,
) -> None:
    out = tmp_path / "graph_gw"
    cmd = [C4IL, "experiment", "ip2idp", "--graph", "--seeds", "1", "--modes", "gw"]
    cmd += ["--timesteps", "2048", "--eval-every", "2048", "--eval-episodes", "1", "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=540)
    assert run.returncode == 0, f"{run.stdout[-3000:]}\n{run.stderr[-2000:]}"
    run_dir = out / "runs" / "gw_s0"
    assert "started learner_node" in (run_dir / "train.log").read_text()
    # GWIL's couplings were made in the learner node, from the observations of the StepResults
    rows = (run_dir / "gw_episodes.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) > 1 and all(float(r.split(",")[header.index("gw_return")]) <= 0 for r in rows[1:])
    config = json.loads((run_dir / "config.json").read_text())
    assert config["reward_mode"] == "gw" and config["expert_bag"].endswith("inverted_pendulum_expert")
    assert "| GWIL (gw) | 1/1 |" in (out / "results.md").read_text()
