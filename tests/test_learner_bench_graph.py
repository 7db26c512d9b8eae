"""`c4il bench-graph --quick --json`: every figure is there and sane (never its speed)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

C4IL = str(Path(sys.executable).parent / "c4il")


@pytest.mark.timeout(400)
def test_quick_bench_graph_reports_every_figure() -> None:
    run = subprocess.run(
        [C4IL, "bench-graph", "--quick", "--json"], capture_output=True, text=True, timeout=360
    )
    assert run.returncode == 0, f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    results = json.loads(run.stdout)
    assert results["timesteps"] == 600 and results["executor"] in ("events", "single")
    (row,) = results["runs"]
    assert row["n_envs"] == 1
    local = row["in_process"]
    assert local["steps_per_s"] > 0 and local["cpu_us_per_step"]["all"] > 0
    expected_processes = {
        "separate": {"sim_node", "matcher_node", "learner_node"},
        "composed": {"composed_graph"},
    }
    for mode, processes in expected_processes.items():
        graph = row[mode]
        assert graph["steps_per_s"] > 0
        assert math.isclose(graph["ratio"], graph["steps_per_s"] / local["steps_per_s"])
        cpu = graph["cpu_us_per_step"]
        assert set(cpu) == processes | {"all"}, cpu
        assert all(v > 0 for v in cpu.values()) and math.isclose(cpu["all"], sum(cpu[p] for p in processes))
        latency = graph["latency_ms"]
        assert 0 < latency["median"] <= latency["p99"]
        assert graph["processes"] == len(processes)
