"""`c4il soak` with few steps: every sample, process and reward check is in its outputs (never speed)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.timeout(240)
def test_short_soak_records_every_process_and_a_consistent_verdict(tmp_path: Path) -> None:
    out = tmp_path / "soak"
    # A child process inherits conftest's random ROS_DOMAIN_ID, and so do the nodes it starts.
    argv = [sys.executable, "-m", "c4il_learner.commands.soak", "--steps", "600", "--sample-every", "100"]
    run = subprocess.run([*argv, "--out", str(out)], capture_output=True, text=True, timeout=200)
    assert run.returncode in (0, 1), f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    result = json.loads((out / "soak.json").read_text())

    assert result["steps_done"] == 600 and result["error"] is None and not result["interrupted"]
    samples = result["samples"]
    assert [s["step"] for s in samples] == list(range(0, 601, 100))  # one at the start, then every 100
    processes = {"sim_node", "matcher_node", "soak"}
    for s in samples:
        assert set(s["memory"]) == processes
        assert all(0 < m["rss_kib"] <= m["hwm_kib"] for m in s["memory"].values())
    # sim_node's latched ~/status is heard (its counts lag up to its 1 s period).
    assert samples[-1]["counters"]["sim_node"]["steps"] >= 0
    assert result["missing_r_corr"] == 0 and result["non_finite_rewards"] == 0

    verdict = result["verdict"]
    assert verdict["warmup_step"] == 100 and verdict["end_step"] == 600
    assert set(verdict["growth"]) == processes
    first, last = samples[1]["memory"], samples[-1]["memory"]
    for name, g in verdict["growth"].items():
        assert g["growth_mib"] == pytest.approx((last[name]["rss_kib"] - first[name]["rss_kib"]) / 1024)
    within = all(g["growth_mib"] <= verdict["max_growth_mib"] for g in verdict["growth"].values())
    assert verdict["passed"] is within and run.returncode == (0 if within else 1)
    assert (verdict["reason"] == "ok") is within

    assert (out / "memory.png").stat().st_size > 0
    summary = (out / "summary.md").read_text()
    assert "| process | RSS at step 100 (MiB) | RSS at step 600 (MiB) |" in summary
    for name in processes:
        assert f"| {name} | " in summary
