"""Start and stop the C4IL node graph as separate processes, the way a launch file would.

ROS 2's ``launch`` is not on PyPI, so `c4il demo` and `c4il experiment --graph` use this small
launcher: each node runs as its own process (its own process group, output to a log file), the
launcher watches them, and on exit, however it exits, stops every process it started (SIGINT,
then SIGKILL after a grace period). A launcher killed outright (SIGKILL, the OOM killer) cannot
stop anything: on Linux each node then gets SIGTERM from the kernel, so that none lives on
talking to whatever starts next in the same ROS domain.
"""

from __future__ import annotations

import ctypes
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from c4il_learner.errors import LearnerError


class GraphError(LearnerError):
    """A node of the graph could not start or died; the message names it and its log."""


def executable(name: str) -> str:
    """A console script of this venv (beside this interpreter), else one on PATH."""
    beside = Path(sys.executable).parent / name
    if beside.exists():
        return str(beside)
    found = shutil.which(name)
    if found is None:
        raise GraphError(f"executable {name!r} not found beside {sys.executable} nor on PATH")
    return found


def ros_args(
    namespace: str | None = None, params: Mapping[str, Any] | None = None, name: str | None = None
) -> list[str]:
    """``--ros-args [-r __ns:=...] [-r __node:=...] [-p name:=value ...]``, values in ROS' YAML syntax."""
    args = ["--ros-args"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    if name:
        args += ["-r", f"__node:={name}"]
    for name, value in (params or {}).items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, float):
            text = repr(value)
        elif isinstance(value, list | tuple):
            text = "[" + ",".join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + "]"
        else:
            text = str(value)
        args += ["-p", f"{name}:={text}"]
    return args


def isolated_ros_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment for a graph of our own: a random ROS_DOMAIN_ID unless one is set, DDS
    discovery on this host only unless set otherwise, one BLAS/OpenMP thread per process."""
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


@dataclass
class NodeProcess:
    """One started node: its name, command, process and log file."""

    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen[bytes]
    _log: IO[bytes] = field(repr=False)

    def alive(self) -> bool:
        return self.process.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        self._log.flush()
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def signal(self, sig: int) -> None:
        with suppress(ProcessLookupError):
            os.killpg(self.process.pid, sig)


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _stopped_with_launcher() -> Callable[[], None] | None:
    """For Popen's preexec_fn: the child gets SIGTERM when the launcher dies (Linux); None elsewhere."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up before the fork
    except (OSError, AttributeError):
        return None
    launcher = os.getpid()

    def in_child() -> None:
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != launcher:  # the launcher died before prctl took
            os.kill(os.getpid(), signal.SIGTERM)

    return in_child


class Graph:
    """The processes of one graph; use `launched` to get one that always cleans up."""

    def __init__(self, log_dir: Path, env: Mapping[str, str]) -> None:
        self.log_dir = log_dir
        self.env = dict(env)
        self.nodes: list[NodeProcess] = []
        log_dir.mkdir(parents=True, exist_ok=True)

    def start(self, name: str, argv: Sequence[str], log_path: Path | None = None) -> NodeProcess:
        """Start ``argv`` in its own process group; output to ``log_path`` (default logs/<name>.log)."""
        log_path = log_path or self.log_dir / f"{name}.log"
        log = log_path.open("ab")
        process = subprocess.Popen(
            list(argv),
            stdout=log,
            stderr=subprocess.STDOUT,
            env=self.env,
            start_new_session=True,
            preexec_fn=_stopped_with_launcher(),
        )
        node = NodeProcess(name, list(argv), log_path, process, log)
        self.nodes.append(node)
        return node

    def check_alive(self, *, except_for: Sequence[str] = ()) -> None:
        """Raise `GraphError` naming the first node (not in ``except_for``) that has exited."""
        for node in self.nodes:
            if node.name not in except_for and not node.alive():
                raise GraphError(
                    f"{node.name} exited with status {node.process.returncode}; "
                    f"last lines of {node.log_path}:\n{node.log_tail()}"
                )

    def stop(self, grace: float = 10.0) -> None:
        """SIGINT every live node, wait up to ``grace`` s, SIGKILL what is left; close the logs."""
        for node in self.nodes:
            if node.alive():
                node.signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for node in self.nodes:
            with suppress(subprocess.TimeoutExpired):
                node.process.wait(timeout=max(0.0, deadline - time.monotonic()))
        for node in self.nodes:
            # Also kill what a node left in its group (a node's own children).
            node.signal(signal.SIGKILL)
            if node.process.poll() is None:
                node.process.wait(timeout=5)
            node._log.close()

    def pids(self) -> list[int]:
        return [node.process.pid for node in self.nodes]


@contextmanager
def launched(log_dir: Path, env: Mapping[str, str]) -> Iterator[Graph]:
    """A `Graph` whose processes are all stopped when the block exits (also on an exception).

    SIGINT and SIGTERM (Ctrl-C, a CI runner, `kill`) raise KeyboardInterrupt in the block. One that
    lands while rclpy's bindings call into Python comes out as their own error instead (a
    RuntimeError "Unable to convert call argument"): after a signal, any error leaves the block
    as the KeyboardInterrupt it was.
    """
    graph = Graph(log_dir, env)
    signals: list[int] = []

    def interrupt(signum: int, _frame: Any) -> None:
        signals.append(signum)
        raise KeyboardInterrupt(f"signal {signum}")

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield graph
    except Exception as error:
        if not signals:
            raise
        raise KeyboardInterrupt(f"signal {signals[0]}") from error
    finally:
        graph.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
