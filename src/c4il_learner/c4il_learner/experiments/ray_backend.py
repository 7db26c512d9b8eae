"""Experiments on Ray: each (mode, seed) run is a Ray task (``c4il experiment ... --backend ray``).

`RayRunner` is a `c4il_learner.experiments.runner.RunFn`, so `run_experiment` skips, keeps and reports
the runs exactly as with its process pool; only where a run executes changes. Each task trains in
its own worker process (``max_calls=1``: a fresh process per run, as ``c4il train`` is), the same
``c4il train --config`` a `SubprocessRunner` starts, its output appended to the run's
``train.log``. A task whose worker dies (killed, its machine lost) is started again by Ray, up to
``max_retries`` times, and resumes from the run's last checkpoint, as any interrupted run does.

- Local by default: ``ray.init()`` starts a Ray on this machine. ``address`` joins a cluster
  (``ray start --head`` on one machine, ``ray start --address ...`` on the others, each with this
  project installed).
- A run's folder is written where its task runs. The task returns the run's small record files
  (`c4il_learner.experiments.results.RECORD_FILES`), and the runner writes them into the run folder
  here, so that the experiment's ``finished/`` and its report are complete on the machine that
  started it. A retried task resumes from its checkpoint where the run folder is on a disk its new
  worker sees (this machine, or a shared file system); elsewhere it starts that run again.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from c4il_learner.errors import ConfigError
from c4il_learner.experiments.results import RECORD_FILES
from c4il_learner.experiments.runner import RunSpec

# The same single-threaded numerics as SubprocessRunner's processes (set before numpy loads).
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
WORKER_FILE = "worker.json"  # which host and process run (or last ran) the run


def train_on_worker(config: dict[str, Any], out_dir: str) -> dict[str, Any]:
    """The Ray task: ``c4il train --config`` on ``config`` into ``out_dir``, in this worker process.

    :return: ``rc`` (the command's status), ``host`` and ``record`` (the run's small files by
        relative path, when it finished).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    request = out / "requested_config.json"
    request.write_text(json.dumps(config, indent=2) + "\n")
    host = socket.gethostname()
    (out / WORKER_FILE).write_text(json.dumps({"host": host, "pid": os.getpid()}) + "\n")
    # The worker is this run's alone (max_calls=1): its output goes to the run's log, as a
    # SubprocessRunner's process's does.
    log_fd = os.open(out / "train.log", os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    header = f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} ray task on {host} (pid {os.getpid()}): "
    os.write(log_fd, (header + f"train --config {request}\n").encode())
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(log_fd, 1)
    os.dup2(log_fd, 2)
    from c4il_learner.cli import main

    rc = main(["train", "--config", str(request)])
    sys.stdout.flush()
    sys.stderr.flush()
    record = {}
    if rc == 0:
        record = {rel: (out / rel).read_bytes() for rel in RECORD_FILES if (out / rel).is_file()}
    return {"rc": rc, "host": host, "record": record}


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Refuse at once a ``host:port`` (or ``ray://host:port``) nobody listens on: ``ray.init``
    would retry for minutes before saying so."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" and the like: Ray resolves them
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ConfigError(
            f"could not join the Ray cluster at {address}: nothing answers there ({exc}); "
            "start one with `ray start --head` on that machine, or leave --ray-address out for a local Ray"
        ) from exc


@contextlib.contextmanager
def _interrupts_held(ray: Any) -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM while Ray starts or stops, and raise KeyboardInterrupt after.

    Measured here, without this: Ctrl-C inside ``ray.init`` left Ray's agent processes running,
    or crashed the interpreter at exit (SIGSEGV); SIGTERM met the handler ``ray.init`` installs
    (``sys.exit(15)``), with the same orphans. So meanwhile a signal only sets a flag, Ray's handler
    is kept out (``ray.init`` looks ``set_sigterm_handler`` up at the call), the caller's handlers
    are put back, and the interrupt comes once Ray can be shut down whole.
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers belong to the main thread; another thread gets no signals
        return
    received: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        received.append(signum)

    held = (signal.SIGINT, signal.SIGTERM)
    previous = {signum: signal.signal(signum, hold) for signum in held}
    utils: Any = getattr(getattr(ray, "_private", None), "utils", None)
    rays_setter = getattr(utils, "set_sigterm_handler", None)
    if rays_setter is not None:
        utils.set_sigterm_handler = lambda _handler: None
    try:
        yield
    finally:
        if rays_setter is not None:
            utils.set_sigterm_handler = rays_setter
        # Also takes SIGTERM back from the handler Ray's core installs in C++.
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if received:
        raise KeyboardInterrupt


class RayRunner:
    """Runs each `RunSpec` as a Ray task (see the module doc); `stop` cancels the tasks running.

    :param address: a Ray cluster to join (``ray.init(address=...)``); None starts a local Ray.
    :param max_retries: times Ray starts a run's task again after its worker died.
    :param num_cpus: CPUs of a local Ray (None: all of this machine's); ignored with ``address``.
    """

    name = "in-process on ray"

    def __init__(
        self, address: str | None = None, *, max_retries: int = 3, num_cpus: int | None = None
    ) -> None:
        if max_retries < 0:
            raise ConfigError(f"max_retries must be >= 0; got {max_retries}")
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - ray is a pinned requirement
            raise ConfigError(f"--backend ray needs the ray package ({exc})") from exc
        self._ray = ray
        if not ray.is_initialized():
            if address is not None:
                _check_reachable(address)
            if address is None:
                # A local Ray's workers run at niceness 15 by default, behind any other process
                # here; a run is the work itself, and trains at the priority c4il train has.
                os.environ.setdefault("RAY_worker_niceness", "0")
            try:
                with _interrupts_held(ray):
                    try:
                        ray.init(
                            address=address,
                            num_cpus=None if address else num_cpus,
                            include_dashboard=False,
                            log_to_driver=False,
                            logging_level=logging.WARNING,
                            runtime_env={"env_vars": _WORKER_ENV},
                        )
                    except BaseException:
                        ray.shutdown()  # whatever part of a local Ray had started
                        raise
            except KeyboardInterrupt:
                self._shutdown()
                raise
            except (ConnectionError, ValueError, RuntimeError) as exc:
                where = f"the Ray cluster at {address}" if address else "a local Ray"
                raise ConfigError(f"could not start or join {where}: {exc}") from exc
        self._task = ray.remote(num_cpus=1, max_calls=1, max_retries=max_retries)(train_on_worker)
        self._running: set[Any] = set()
        self._lock = threading.Lock()
        self._stopped = False

    def __call__(self, spec: RunSpec) -> int:
        ray = self._ray
        with self._lock:
            if self._stopped:
                return 130
            ref = self._task.remote(spec.config, str(spec.out_dir))
            self._running.add(ref)
        try:
            result = ray.get(ref)
        except ray.exceptions.RayError as exc:  # retries used up, or cancelled
            spec.out_dir.mkdir(parents=True, exist_ok=True)
            with spec.log_path.open("a") as log:
                log.write(f"\n# ray: the run's task failed: {type(exc).__name__}: {exc}\n")
            return 130 if isinstance(exc, ray.exceptions.TaskCancelledError) else 1
        finally:
            with self._lock:
                self._running.discard(ref)
        for rel, data in result["record"].items():  # from another machine: bring the record here
            path = spec.out_dir / rel
            if not path.is_file() or path.read_bytes() != data:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
        return int(result["rc"])

    def stop(self) -> None:
        """Cancel every running task (each run resumes from its checkpoint next time)."""
        with self._lock:
            self._stopped = True
            running = list(self._running)
        for ref in running:
            self._ray.cancel(ref, force=True)

    def close(self) -> None:
        """Leave Ray (a local Ray stops); an interrupt meanwhile waits until it has."""
        self._shutdown()

    def _shutdown(self) -> None:
        if self._ray.is_initialized():
            with _interrupts_held(self._ray):
                self._ray.shutdown()
