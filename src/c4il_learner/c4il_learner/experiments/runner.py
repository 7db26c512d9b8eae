"""Run an experiment: every (reward mode, seed) run of it, a few at a time, then its report.

Each (mode, seed) run is its own process (`c4il train`), up to ``workers`` at a time; a run
already finished is skipped and an interrupted one resumes from its checkpoint, so the same
experiment run again finishes an interrupted one. A finished run's small files are kept in the
experiment's ``finished/`` folder (`c4il_learner.experiments.results.keep_run_record`), which is
committed: an experiment continued on a fresh clone, without the run folders, skips those runs
too. When the runs are done, `run_experiment` writes the report (`c4il_learner.experiments.report`).

How a run is executed is a hook: `run_experiment` takes a ``runner`` (`RunFn`), a blocking
function that runs one `RunSpec` into ``spec.out_dir`` the way `c4il_learner.training.core.train` does
(same files). `SubprocessRunner` (the default) runs ``c4il train``; a runner that trains through
the ROS node graph (`c4il_learner.graph.runner`) plugs in the same way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from c4il_learner.errors import ConfigError, ExperimentError
from c4il_learner.experiments.report import write_report
from c4il_learner.experiments.results import FINISHED_DIR, keep_run_record
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import REWARD_MODES


@dataclass(frozen=True)
class RunSpec:
    """One run of an experiment.

    :param mode: reward mode.
    :param seed: seed.
    :param out_dir: the run's output folder (what `c4il_learner.training.core.train` writes).
    :param config: every training setting of the run, as `TrainConfig.to_dict` gives them
        (``out_dir``, ``reward_mode`` and ``seed`` included).
    """

    mode: str
    seed: int
    out_dir: Path
    config: dict[str, Any]

    @property
    def name(self) -> str:
        return f"{self.mode}_s{self.seed}"

    @property
    def log_path(self) -> Path:
        return self.out_dir / "train.log"


RunFn = Callable[[RunSpec], int]
"""Runs one `RunSpec` to the end (resuming what ``spec.out_dir`` holds); returns 0 on success."""


class SubprocessRunner:
    """Runs each `RunSpec` as ``python -m c4il_learner.cli train --config ...`` in its own process,
    output to ``spec.log_path``. `stop` terminates the processes still running."""

    name = "in-process"

    def __init__(self) -> None:
        self._procs: set[subprocess.Popen[bytes]] = set()
        self._lock = threading.Lock()
        self._stopped = False

    def __call__(self, spec: RunSpec) -> int:
        spec.out_dir.mkdir(parents=True, exist_ok=True)
        request = spec.out_dir / "requested_config.json"
        request.write_text(json.dumps(spec.config, indent=2) + "\n")
        cmd = [sys.executable, "-m", "c4il_learner.cli", "train", "--config", str(request)]
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        with spec.log_path.open("ab") as log:
            log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(cmd[1:])}\n".encode())
            log.flush()
            with self._lock:
                if self._stopped:
                    return 130
                proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
                self._procs.add(proc)
            try:
                return proc.wait()
            finally:
                with self._lock:
                    self._procs.discard(proc)

    def stop(self) -> None:
        """Terminate every running process (each resumes from its checkpoint next time)."""
        with self._lock:
            self._stopped = True
            procs = list(self._procs)
        for proc in procs:
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@dataclass
class ExperimentSettings:
    """What `run_experiment` runs.

    :param out_dir: the experiment folder.
    :param modes: reward modes, each trained with every seed.
    :param seeds: the seeds.
    :param base_config: `TrainConfig` fields shared by every run (``reward_mode``, ``seed`` and
        ``out_dir`` are set per run).
    :param workers: runs at a time.
    :param progress_interval_s: seconds between progress lines.
    :param experiment: the `ExperimentKind` name (how the report reads the runs).
    """

    out_dir: Path
    modes: tuple[str, ...] = REWARD_MODES
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    base_config: dict[str, Any] = field(default_factory=dict)
    workers: int = 2
    progress_interval_s: float = 30.0
    experiment: str = "ip2idp"

    def specs(self) -> list[RunSpec]:
        """One `RunSpec` per (mode, seed), seeds outermost: an experiment cut short still has
        every mode on the same seeds."""
        specs = []
        for seed in self.seeds:
            for mode in self.modes:
                out = self.out_dir / "runs" / f"{mode}_s{seed}"
                config = TrainConfig.from_dict(
                    {**self.base_config, "reward_mode": mode, "seed": seed, "out_dir": str(out)}
                )
                config.validate()
                specs.append(RunSpec(mode=mode, seed=seed, out_dir=out, config=config.to_dict()))
        return specs


def _experiment_dir(spec: RunSpec) -> Path:
    return spec.out_dir.parent.parent  # <experiment>/runs/<mode>_s<seed>


def _summary_done(summary: Path, spec: RunSpec) -> bool:
    try:
        data = json.loads(summary.read_text())
    except (OSError, ValueError):
        return False
    return int(data.get("num_timesteps", 0)) >= int(spec.config["total_timesteps"])


def is_finished(spec: RunSpec) -> bool:
    """True when ``spec.out_dir``, or the run's kept record in the experiment's ``finished/``,
    holds a finished run with at least the requested budget."""
    kept = _experiment_dir(spec) / FINISHED_DIR / spec.name / "summary.json"
    return _summary_done(spec.out_dir / "summary.json", spec) or _summary_done(kept, spec)


def keep_finished(spec: RunSpec) -> None:
    """Keep the small files of a run that finished in its folder (no-op for one kept already)."""
    if _summary_done(spec.out_dir / "summary.json", spec):
        keep_run_record(_experiment_dir(spec), spec.name)


def _last_progress(spec: RunSpec) -> str:
    """The run's latest step count, from the last progress line of its log."""
    try:
        with spec.log_path.open("rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 4096))
            lines = f.read().decode(errors="replace").splitlines()
    except OSError:
        return "starting"
    for raw in reversed(lines):
        line = raw.split("]: ", 1)[-1]  # learner_node's lines carry a ROS log prefix
        if line.startswith("[train] step") or line.startswith("[eval]"):
            parts = line.split()
            return f"step {parts[2]}"
    return "starting"


def run_experiment(
    settings: ExperimentSettings,
    runner: RunFn | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run every (mode, seed) not finished yet, then write ``results.json``, ``results.md`` and the
    plots. Returns the results (what ``results.json`` holds).

    :param runner: runs one run (default: `SubprocessRunner`, one ``c4il train`` process each).
    :raises ExperimentError: some runs failed (the others and the report are still written).
    """
    if settings.workers < 1:
        raise ConfigError(f"workers must be >= 1; got {settings.workers}")
    specs = settings.specs()
    settings.out_dir.mkdir(parents=True, exist_ok=True)
    (settings.out_dir / "experiment.json").write_text(
        json.dumps(
            {
                "experiment": settings.experiment,
                "modes": list(settings.modes),
                "seeds": list(settings.seeds),
                "base_config": settings.base_config,
                "workers": settings.workers,
            },
            indent=2,
        )
        + "\n"
    )
    run_one = runner or SubprocessRunner()
    runner_name = str(getattr(run_one, "name", type(run_one).__name__))
    for spec in specs:
        keep_finished(spec)  # runs finished by an earlier part that was cut before keeping them
    pending = [s for s in specs if not is_finished(s)]
    done_before = len(specs) - len(pending)
    log(
        f"[experiment] {len(specs)} runs ({len(settings.modes)} modes x {len(settings.seeds)} seeds), "
        f"{done_before} finished already, {len(pending)} to run, {settings.workers} at a time; "
        f"results in {settings.out_dir}"
    )
    status: dict[str, str] = {}
    failures: list[str] = []
    lock = threading.Lock()
    started = time.perf_counter()

    cancelled = threading.Event()

    def work(spec: RunSpec) -> None:
        if cancelled.is_set():
            return
        with lock:
            status[spec.name] = "running"
        log(f"[experiment] start {spec.name} (log: {spec.log_path})")
        t0 = time.perf_counter()
        try:
            rc = run_one(spec)
        except Exception as exc:  # a runner bug must not take the other runs down
            log(f"[experiment] {spec.name}: runner error: {exc!r}")
            rc = 1
        if cancelled.is_set():
            log(f"[experiment] stopped {spec.name}")
            return
        if rc == 0:
            keep_finished(spec)
        with lock:
            status[spec.name] = "done" if rc == 0 else f"failed ({rc})"
            if rc != 0:
                failures.append(f"{spec.name} (exit {rc}, log {spec.log_path})")
            n_done = sum(1 for v in status.values() if v == "done")
        log(
            f"[experiment] {'finished' if rc == 0 else 'FAILED'} {spec.name} in "
            f"{time.perf_counter() - t0:.0f} s ({done_before + n_done}/{len(specs)} done)"
        )

    stop = threading.Event()

    def report_progress() -> None:
        while not stop.wait(settings.progress_interval_s):
            with lock:
                running = [n for n, v in status.items() if v == "running"]
            by_name = {s.name: s for s in specs}
            parts = [f"{n} {_last_progress(by_name[n])}" for n in running]
            log(f"[experiment] {time.perf_counter() - started:.0f} s: running " + ", ".join(parts))

    ticker = threading.Thread(target=report_progress, daemon=True)
    ticker.start()
    pool = ThreadPoolExecutor(max_workers=settings.workers)
    try:
        for future in [pool.submit(work, spec) for spec in pending]:
            future.result()
    except KeyboardInterrupt:
        log("[experiment] interrupted: stopping the runs (they resume from their checkpoints next time)")
        cancelled.set()
        stopper = getattr(run_one, "stop", None)
        if callable(stopper):
            stopper()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        stop.set()
    results = write_report(settings.out_dir, settings.modes, settings.seeds, runner=runner_name, log=log)
    if failures:
        raise ExperimentError("runs failed: " + "; ".join(failures))
    return results
