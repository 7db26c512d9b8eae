"""`c4il demo --quick` end to end: the whole node graph as processes, and nothing left running."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

C4IL = str(Path(sys.executable).parent / "c4il")


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # A zombie is gone for our purpose only once reaped; anything else still runs.
    status = Path(f"/proc/{pid}/status")
    return status.exists() and "zombie" in status.read_text()


@pytest.mark.timeout(600)
@pytest.mark.parametrize(("graph", "envs_per_sim"), [("separate", 1), ("composed", 4)])
def test_quick_demo_runs_the_graph_end_to_end_and_stops_every_process(
    tmp_path: Path, graph: str, envs_per_sim: int
) -> None:
    """The separate graph with one environment, the composed one with a simulator of four."""
    out = tmp_path / "demo"
    run = subprocess.run(
        [C4IL, "demo", "--quick", "--graph", graph, "--envs-per-sim", str(envs_per_sim), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=540,
    )
    assert run.returncode == 0, f"demo failed:\n{run.stdout[-4000:]}\n{run.stderr[-2000:]}"
    started = dict(re.findall(r"started (\w+)\s+pid (\d+)", run.stdout))
    # The matcher reads the demonstration itself (no bag_player hop in the training graph).
    expected = ["learner_node", "matcher_node", "sim_node"] if graph == "separate" else ["composed_graph"]
    assert sorted(started) == expected
    assert all(gone(int(pid)) for pid in started.values()), f"processes left running: {started}"

    summary = json.loads((out / "summary.json").read_text())
    assert summary["reward_mode"] == "combined" and summary["envs_per_sim"] == envs_per_sim
    learner = json.loads((out / "learner" / "config.json").read_text())
    assert (learner["n_envs"], learner["n_steps"]) == (envs_per_sim, 2048 // envs_per_sim)
    assert summary["timesteps"] >= 3000
    assert summary["training_steps_per_s"] > 0
    for key in ("return_before", "return_after", "time_balanced_after_s"):
        assert summary[key] is not None and summary[key] >= 0, key
    assert 0 <= summary["full_episodes_after"] <= summary["evaluation_episodes"] == 2
    # --quick says plainly that it shows the graph working, not a balanced pendulum.
    assert summary["quick"] and not summary["balanced"]
    text = (out / "summary.md").read_text()
    assert text.startswith("# C4IL demo")
    assert "only show that the graph works" in text and "too few to balance" in text
    assert f"{summary['full_episodes_after']} of 2 |" in text
    assert "only show that the graph works" in run.stdout
    assert (out / "learning_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The learner's logs keep the two rewards apart: the correspondence return is filled in.
    episodes = (out / "learner" / "episodes.csv").read_text().splitlines()
    header = episodes[0].split(",")
    corr = [row.split(",")[header.index("corr_return")] for row in episodes[1:]]
    assert corr and all(float(c) > 0 for c in corr)
    assert "results:" in run.stdout
