"""Helpers for tests that start real ROS 2 node processes and talk to them over DDS.

Small on purpose::

    from ros_procs import ros_client, start_node, wait_for

    with start_node("sim_node", ns="/t1", params={"env_id": "InvertedPendulum-v5"}) as proc, \\
            ros_client("probe") as client:
        sub = client.node.create_subscription(StepResult, "/t1/step_result", got.append, 10)
        client.wait_matched(sub, what="sim_node's step_result", proc=proc)
        ...
    # here the process group is stopped (SIGINT, then SIGKILL); proc.returncode, proc.output()

- :func:`start_node`: a context manager that starts a console script of this venv (or any
  executable) in its own process group with ``--ros-args``, and always stops the whole group.
- :func:`wait_for`: polls a predicate (spinning an executor if given) until true; raises an
  ``AssertionError`` naming what it waited for, and fails fast with the node's output if the node
  process died.
- :func:`ros_client`: an rclpy node with its own context and executor, for the test side.

Discovery takes about a second: wait for matched endpoints (:meth:`RosClient.wait_matched`) or a
service (:meth:`RosClient.call`), never sleep a guessed time. Child processes inherit the
environment, so the random ``ROS_DOMAIN_ID`` of tests/conftest.py applies to them too.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import rclpy
import rclpy.context
import rclpy.executors
import rclpy.node

__all__ = ["NodeProcess", "RosClient", "descendants", "ros_client", "start_node", "wait_for"]


def _resolve(executable: str) -> str:
    """A console script of this interpreter's environment, else a path, else a PATH lookup."""
    if os.sep in executable:
        return executable
    beside = Path(sys.executable).parent / executable
    if beside.exists():
        return str(beside)
    found = shutil.which(executable)
    if found is None:
        raise FileNotFoundError(f"executable {executable!r} not found beside {sys.executable} nor on PATH")
    return found


def _param_arg(value: Any) -> str:
    """A parameter value as ``-p name:=VALUE`` expects it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str) and value == "":
        return "''"
    return str(value)


# Run before the command, in the same process (exec): SIGINT and SIGTERM at their defaults and
# unblocked, whatever the test process that starts it has done with them. An ignored signal stays
# ignored across exec, and a Python command then never sees its KeyboardInterrupt: a test that
# stops it with SIGINT waits, kills it, and its children live on.
_DEFAULT_SIGNALS = (
    "import os, signal, sys\n"
    "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})\n"
    "signal.signal(signal.SIGINT, signal.SIG_DFL)\n"
    "signal.signal(signal.SIGTERM, signal.SIG_DFL)\n"
    "os.execvp(sys.argv[1], sys.argv[1:])\n"
)


def _stat_fields(pid: int | str) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (state first), None if there is
    no such process. The name is cut at its last ')': it may itself hold spaces and brackets."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def is_live(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie is not: an orphan's reaper may be slow to wait)."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] != "Z"


def _start_time(pid: int) -> int | None:
    """When the process started (clock ticks since boot), None if there is none with this pid."""
    fields = _stat_fields(pid)
    try:
        return int(fields[19]) if fields is not None else None
    except (IndexError, ValueError):
        return None


def descendants(pid: int) -> dict[int, int]:
    """Every live descendant of ``pid`` (children, their children, ...) with its start time."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        fields = _stat_fields(entry.name) if entry.name.isdigit() else None
        try:
            ppid = int(fields[1]) if fields is not None else None
        except (IndexError, ValueError):
            ppid = None
        if ppid is not None:
            children.setdefault(ppid, []).append(int(entry.name))
    found: dict[int, int] = {}
    todo = list(children.get(pid, []))
    while todo:
        child = todo.pop()
        started = _start_time(child)
        if started is not None and child not in found:
            found[child] = started
            todo += children.get(child, [])
    return found


class NodeProcess:
    """A started node process (its own process group, its signals at their defaults); stdout and
    stderr go to one temporary file."""

    def __init__(self, argv: list[str], env: Mapping[str, str]) -> None:
        self.argv = argv
        fd, name = tempfile.mkstemp(prefix="c4il_node_", suffix=".log")
        self._log_path = Path(name)
        self._log = os.fdopen(fd, "wb")
        self._final_output: str | None = None
        self.popen = subprocess.Popen(
            [sys.executable, "-c", _DEFAULT_SIGNALS, *argv],
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=dict(env),
            start_new_session=True,
        )  # fmt: skip

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        """The exit status, None while running."""
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        """Everything the process printed so far (stdout and stderr interleaved)."""
        if self._final_output is not None:
            return self._final_output
        self._log.flush()
        return self._log_path.read_text(errors="replace")

    def wait(self, timeout: float) -> int:
        """Wait for the process to exit by itself; on timeout kill it and raise AssertionError."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(
                f"{self.argv[0]} did not exit within {timeout}s; output:\n{self.output()}"
            ) from None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig`` to the process group, wait up to ``timeout`` s, then SIGKILL the group.

        Every descendant goes too, also one in a session of its own (a launcher's nodes): one left
        alive would talk to the next test's nodes in the same ROS domain. A process that has not
        stopped after ``timeout`` s is asked for its Python stack first (SIGUSR1: the c4il command
        and every node dump it), which :meth:`output` then holds.
        Returns the exit status. Idempotent; afterwards :meth:`output` still works.
        """
        family = descendants(self.popen.pid)
        if self.popen.poll() is None:
            self._signal_group(sig)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                family |= descendants(self.popen.pid)
                with suppress(ProcessLookupError):
                    os.kill(self.popen.pid, signal.SIGUSR1)
                time.sleep(1.0)
                self._signal_group(signal.SIGKILL)
                self.popen.wait(timeout=timeout)
        # Stray children of the group (if any) go too; the group id is the leader's pid.
        self._signal_group(signal.SIGKILL)
        for pid, started in family.items():
            if _start_time(pid) == started:  # the same process, not a new one with its pid
                with suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
        if self._final_output is None:
            self._log.close()
            self._final_output = self._log_path.read_text(errors="replace")
            self._log_path.unlink(missing_ok=True)
        return self.popen.returncode

    def _signal_group(self, sig: int) -> None:
        with suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, sig)


@contextmanager
def start_node(
    executable: str,
    *ros_args: str,
    ns: str | None = None,
    params: Mapping[str, Any] | None = None,
    args: Sequence[str] = (),
    env: Mapping[str, str] | None = None,
) -> Iterator[NodeProcess]:
    """Start ``executable [args] --ros-args [-r __ns:=ns] [-p k:=v ...] [ros_args]``.

    :param executable: a console script of this venv (``"sim_node"``) or a path.
    :param ros_args: extra arguments after ``--ros-args`` (``"-r", "action:=/other"``).
    :param ns: the node's namespace (``"/t1"``).
    :param params: parameters, formatted for ``-p`` (bools as true/false, floats with a point).
    :param args: arguments before ``--ros-args``.
    :param env: extra environment variables on top of this process's environment.
    The process group is stopped (SIGINT, then SIGKILL) when the block exits, however it exits.
    """
    argv = [_resolve(executable), *args, "--ros-args"]
    if ns is not None:
        argv += ["-r", f"__ns:={ns}"]
    for name, value in (params or {}).items():
        argv += ["-p", f"{name}:={_param_arg(value)}"]
    argv += list(ros_args)
    child_env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0", **(env or {})}
    proc = NodeProcess(argv, child_env)
    try:
        yield proc
    finally:
        proc.stop()


def wait_for(
    predicate: Callable[[], bool],
    timeout: float,
    what: str,
    *,
    executor: rclpy.executors.Executor | None = None,
    proc: NodeProcess | None = None,
    interval: float = 0.01,
) -> None:
    """Poll ``predicate`` until it is true, spinning ``executor`` (if given) between polls.

    :raises AssertionError: after ``timeout`` s ("timed out after 10 s waiting for <what>"), or as
        soon as ``proc`` has exited, with its exit status and output.
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc is not None and not proc.alive():
            raise AssertionError(
                f"{Path(proc.argv[0]).name} exited with {proc.returncode} while waiting for {what}; "
                f"output:\n{proc.output()}"
            )
        if time.monotonic() > deadline:
            extra = f"; node output:\n{proc.output()}" if proc is not None else ""
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}{extra}")
        if executor is not None:
            executor.spin_once(timeout_sec=interval)
        else:
            time.sleep(interval)


class RosClient:
    """The test side: ``node`` and ``executor`` in a context of their own."""

    def __init__(self, node: rclpy.node.Node, executor: rclpy.executors.SingleThreadedExecutor) -> None:
        self.node = node
        self.executor = executor

    def spin_until(
        self, predicate: Callable[[], bool], timeout: float, what: str, proc: NodeProcess | None = None
    ) -> None:
        """:func:`wait_for` spinning this client's executor."""
        wait_for(predicate, timeout, what, executor=self.executor, proc=proc)

    def wait_matched(
        self, endpoint: Any, what: str, timeout: float = 20.0, proc: NodeProcess | None = None, count: int = 1
    ) -> None:
        """Wait until a subscription sees ``count`` publishers, or a publisher ``count`` subscriptions."""
        counter = getattr(endpoint, "get_publisher_count", None) or endpoint.get_subscription_count
        self.spin_until(lambda: counter() >= count, timeout, f"discovery of {what}", proc)

    def call(
        self,
        client: Any,
        request: Any,
        timeout: float = 20.0,
        proc: NodeProcess | None = None,
        retry_after: float = 3.0,
    ) -> Any:
        """Call a service (waiting for it to appear first) and return its response.

        Right after discovery a server can see the request before it has matched the client's
        response reader, and Fast DDS then drops the response ("failed to send response"). So an
        unanswered request is sent again every ``retry_after`` s until ``timeout``: use it for
        services where a repeated request is harmless (a reset starts one more episode).
        """
        self.spin_until(client.service_is_ready, timeout, f"service {client.srv_name}", proc)
        deadline = time.monotonic() + timeout
        future = client.call_async(request)
        while True:
            left = deadline - time.monotonic()
            try:
                self.spin_until(
                    future.done, max(0.1, min(retry_after, left)), f"response of {client.srv_name}", proc
                )
                return future.result()
            except AssertionError:
                if time.monotonic() >= deadline or (proc is not None and not proc.alive()):
                    raise
                future = client.call_async(request)


@contextmanager
def ros_client(name: str = "c4il_test_client") -> Iterator[RosClient]:
    """An rclpy node with its own context and single-threaded executor, shut down on exit."""
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield RosClient(node, executor)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
