"""`c4il experiment ... --backend ray` on a local Ray with 2 workers: the same runs, files and
results as the process pool, and a run whose worker is killed mid-run resumes from its checkpoint."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from c4il_learner.experiments.ray_backend import WORKER_FILE, RayRunner
from c4il_learner.experiments.runner import ExperimentSettings, SubprocessRunner, run_experiment

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
TINY = {
    "total_timesteps": 512,
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 1,
    "eval_every": 256,
    "eval_episodes": 1,
    "checkpoint_every": 128,
    "progress_every": 128,
    "expert_bag": str(BAG),
}


@pytest.fixture(scope="module")
def ray_runner() -> Iterator[RayRunner]:
    runner = RayRunner(max_retries=2, num_cpus=2)  # a local Ray, 2 workers
    try:
        yield runner
    finally:
        runner.close()


def _untimed(table: Path) -> list[dict[str, str]]:
    with table.open(newline="") as f:
        rows = [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]
    assert rows, table
    return rows


def _settings(out: Path, config: dict[str, object], modes: tuple[str, ...]) -> ExperimentSettings:
    return ExperimentSettings(out_dir=out, modes=modes, seeds=(0,), base_config=dict(config), workers=2)


def test_runs_on_ray_give_what_the_process_pool_gives(tmp_path: Path, ray_runner: RayRunner) -> None:
    modes = ("env", "correspondence")
    pool = run_experiment(_settings(tmp_path / "pool", TINY, modes), runner=SubprocessRunner(), log=print)
    on_ray = run_experiment(_settings(tmp_path / "ray", TINY, modes), runner=ray_runner, log=print)
    for name in ("env_s0", "correspondence_s0"):
        kept = tmp_path / "ray" / "finished" / name
        assert json.loads((kept / "summary.json").read_text())["num_timesteps"] >= 512
        # Seeded and single-threaded: the same evaluations and episodes to the digit, wherever the
        # run executed (all but the wall times).
        for table in ("evaluations.csv", "episodes.csv"):
            assert _untimed(kept / table) == _untimed(tmp_path / "pool" / "finished" / name / table)
        worker = json.loads((tmp_path / "ray" / "runs" / name / WORKER_FILE).read_text())
        assert worker["pid"] != os.getpid()  # trained in a Ray worker, not here
    for mode in modes:  # the report's figures: the same, but for the time the runs took
        for figure in ("final_return", "best_return", "final_time_balanced_s"):
            assert on_ray["per_mode"][mode][figure] == pool["per_mode"][mode][figure], (mode, figure)
    assert (tmp_path / "ray" / "results.md").is_file()


def test_a_run_whose_worker_is_killed_resumes_from_its_checkpoint(
    tmp_path: Path, ray_runner: RayRunner
) -> None:
    out = tmp_path / "exp"
    config = {**TINY, "total_timesteps": 2048, "eval_every": 1024}
    run_dir = out / "runs" / "env_s0"
    done: dict[str, object] = {}

    def experiment() -> None:
        done["results"] = run_experiment(_settings(out, config, ("env",)), runner=ray_runner, log=print)

    thread = threading.Thread(target=experiment)
    thread.start()
    deadline = time.monotonic() + 180
    checkpoint = run_dir / "checkpoints" / "latest.json"
    while not (checkpoint.is_file() and (run_dir / WORKER_FILE).is_file()):
        assert thread.is_alive() and time.monotonic() < deadline, "the run never wrote a checkpoint"
        time.sleep(0.2)
    killed = json.loads((run_dir / WORKER_FILE).read_text())["pid"]
    os.kill(killed, signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive() and "results" in done
    summary = json.loads((out / "finished" / "env_s0" / "summary.json").read_text())
    assert summary["num_timesteps"] >= 2048
    log = (run_dir / "train.log").read_text()
    assert log.count("ray task on") == 2, log  # Ray started the task again...
    assert "resuming from the checkpoint at step" in log, log  # ...and it went on from its checkpoint
    assert json.loads((run_dir / WORKER_FILE).read_text())["pid"] != killed


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--backend", "ray", "--graph"], "--backend ray runs in-process training only"),
        (["--ray-address", "127.0.0.1:1"], "--ray-address needs --backend ray"),
        (
            ["--backend", "ray", "--ray-address", "127.0.0.1:1"],
            "could not join the Ray cluster at 127.0.0.1:1",
        ),
    ],
)
def test_bad_backend_flags_are_refused_before_any_run(tmp_path: Path, flags: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "c4il_learner.cli", "experiment", "ip2idp", "--out", str(tmp_path), *flags],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "runs").exists()


def _processes_of_session(sid: int) -> dict[int, str]:
    """pid -> command of the live processes in session ``sid`` (from /proc)."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
            cmdline = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue  # gone meanwhile
        # The fields after the command's ")": state, ppid, pgrp, session, ...
        fields = text.rpartition(")")[2].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            found[int(stat.parent.name)] = cmdline
    return found


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_while_ray_starts_stops_the_experiment_and_all_of_ray(
    tmp_path: Path, signum: signal.Signals
) -> None:
    # The signal lands inside ray.init: once its raylet runs, Ray still starts its agents and connects.
    command = ["experiment", "ip2idp", "--backend", "ray", "--workers", "2", "--out", str(tmp_path / "exp")]
    proc = subprocess.Popen(
        [sys.executable, "-m", "c4il_learner.cli", *command, "--expert-bag", str(BAG)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # Ray's processes are in the session: any left after is an orphan
    )
    try:
        deadline = time.monotonic() + 120
        while not any("raylet/raylet" in cmd for cmd in _processes_of_session(proc.pid).values()):
            assert proc.poll() is None and time.monotonic() < deadline, "Ray never started"
            time.sleep(0.05)
        proc.send_signal(signum)
        out, _ = proc.communicate(timeout=90)
        assert proc.returncode == 130 and "c4il: interrupted" in out, (proc.returncode, out)
        assert "Traceback" not in out and "SIGTERM received" not in out, out
        deadline = time.monotonic() + 20
        while (left := _processes_of_session(proc.pid)) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not left, f"Ray processes left running: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for pid in _processes_of_session(proc.pid):
            os.kill(pid, signal.SIGKILL)
