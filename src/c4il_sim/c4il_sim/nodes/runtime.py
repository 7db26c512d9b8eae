"""What every C4IL node shares with rclpy: QoS profiles (and endpoints a user may retune with
``qos_overrides``), parameter descriptors, the executor, the spin loop, and ``main()``.

Executors (``C4IL_EXECUTOR``): ``events`` (default), rclpy's C++ ``EventsExecutor``, spends about
half the CPU of the Python ``SingleThreadedExecutor`` per message (it does not rebuild a wait set
and Task objects on every wake-up); ``single`` is the Python one. Both are spun with a finite
timeout (`spin`): the EventsExecutor spun without one busy-loops and never serves a service, and
with one it also sees a shutdown (SIGINT, SIGTERM) within that timeout. A signal shuts the context
down only between spins (`_StopSignals`).

Exit codes of every node's ``main()`` (`run_node`): 0 after a clean stop (SIGINT, SIGTERM, or the
node's work finished), 2 when the node cannot start (bad ``--ros-args``, a bad parameter, a bad
robot description or bag; one line says what), 1 when it failed while running.
"""

from __future__ import annotations

import copy
import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from typing import Any, Final

import rclpy
import rclpy.logging
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.task import Future

#: Lock-step traffic (actions, step results, joint states, rewards): nothing may be lost, and a
#: burst of several simulators must fit. A reliable publisher also serves best-effort readers.
STEP_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: A real-time stream (like ``ros2 bag play``): shallow, so that a slow reader is not fed old data.
STREAM_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: The last value for late joiners (status, correspondence, robot_description).
LATCHED_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

EXECUTORS: Final = ("events", "single")
EXECUTOR_ENV: Final = "C4IL_EXECUTOR"
#: The longest a spin waits before it looks at the context (and a stop condition) again.
SPIN_PERIOD_S: Final = 0.1

# Raised by a node's constructor when it cannot start (each package's error base class).
StartErrors = tuple[type[BaseException], ...]


class StartError(Exception):
    """A node cannot start; the message says what was wrong and what was expected."""


def descriptor(
    description: str,
    *,
    read_only: bool = True,
    constraints: str = "",
    floats: tuple[float, float] | None = None,
    ints: tuple[int, int] | None = None,
    step: int = 0,
) -> ParameterDescriptor:
    """A parameter's descriptor: read-only unless said (a node reads its parameters once, at start).

    :param floats: the range of a double parameter, ``(from, to)``; rclpy enforces it.
    :param ints: the range of an integer parameter, ``(from, to)`` with ``step``; rclpy enforces it.
    """
    out = ParameterDescriptor(
        description=description, read_only=read_only, additional_constraints=constraints
    )
    if floats is not None:
        out.floating_point_range = [FloatingPointRange(from_value=floats[0], to_value=floats[1])]
    if ints is not None:
        out.integer_range = [IntegerRange(from_value=ints[0], to_value=ints[1], step=step)]
    return out


def declare_all(
    node: Node, declared: Sequence[tuple[str, Any, ParameterDescriptor]], error: type[Exception]
) -> Callable[[str], Any]:
    """Declare each ``(name, default, descriptor)`` on ``node``; a value given that rclpy refuses
    (a wrong type, out of its range) raises ``error`` naming it. Returns a getter of the values."""
    try:
        for name, default, desc in declared:
            node.declare_parameter(name, default, desc)
    except ParameterException as exc:
        raise error(f"bad parameter: {exc}") from None
    return lambda name: node.get_parameter(name).value


#: The policies a user may override on a retunable endpoint: history, depth, reliability.
_RETUNABLE: Final = QoSOverridingOptions.with_default_policies()


@contextmanager
def _overrides_checked(node: Node, kind: str, topic: str) -> Iterator[None]:
    """Turn what rclpy raises for a bad ``qos_overrides`` value into a StartError naming the topic.

    rclpy raises a ParameterException for a value of the wrong type, a RuntimeError for an unknown
    policy name and an RCLError (a RuntimeError too) for a profile the middleware refuses.
    """
    try:
        yield
    except (ParameterException, RuntimeError) as exc:
        if not node.context.ok():
            raise  # a signal shut the context down during start-up: not a bad override
        raise StartError(
            f"cannot create the {kind} of {topic} (check its qos_overrides parameters): {exc}"
        ) from None


def retunable_publisher(node: Node, msg_type: Any, topic: str, qos: QoSProfile, **kwargs: Any) -> Publisher:
    """``node.create_publisher`` whose history, depth and reliability a user may override the ROS
    way (``-p qos_overrides./<topic>.publisher.reliability:=best_effort``; rclpy declares these
    read-only parameters, their defaults from ``qos``). For streams a user may want to match to a
    reader of their own (joint states); protocol topics keep their fixed profile. ``kwargs`` go to
    ``create_publisher`` (e.g. ``event_callbacks``).

    :raises StartError: an override rclpy refuses (a wrong type, an unknown policy value).
    """
    # rclpy writes the overrides into the profile it is given: a copy, so that the shared one stays.
    with _overrides_checked(node, "publisher", topic):
        return node.create_publisher(
            msg_type, topic, copy.copy(qos), qos_overriding_options=_RETUNABLE, **kwargs
        )


def retunable_subscription(
    node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: QoSProfile, **kwargs: Any
) -> Subscription:
    """``node.create_subscription`` with overridable history, depth and reliability, as
    `retunable_publisher` (``qos_overrides./<topic>.subscription.<policy>``)."""
    with _overrides_checked(node, "subscription", topic):
        return node.create_subscription(
            msg_type, topic, callback, copy.copy(qos), qos_overriding_options=_RETUNABLE, **kwargs
        )


def executor_kind() -> str:
    """The executor chosen by ``C4IL_EXECUTOR`` (default ``events``)."""
    kind = os.environ.get(EXECUTOR_ENV, "events") or "events"
    if kind not in EXECUTORS:
        raise StartError(f"{EXECUTOR_ENV} must be one of {', '.join(EXECUTORS)}; got {kind!r}")
    return kind


def make_executor(context: Context | None = None, kind: str | None = None) -> Executor:
    """A new executor of ``kind`` (default: `executor_kind`) on ``context``."""
    kind = kind or executor_kind()
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class _StopSignals:
    """SIGINT and SIGTERM as a shutdown of the default context that never lands inside a spin.

    rclpy's own handlers shut the context down from a thread of their own, at any moment: also
    while the EventsExecutor, inside a spin, registers a node's entities, which then fails halfway
    and leaves callbacks registered that nobody removes; the executor aborts the process when it is
    destroyed with them ("Destroying callback manager with callbacks remaining"). Here a signal
    sets a flag; the context is shut down at once when the main thread is not spinning, else as
    soon as that spin (`spin_once`) returns, which a finite timeout bounds.
    """

    def __init__(self) -> None:
        self.asked: int | None = None  # the signal that asked for a stop
        self.spinning = 0  # nesting depth of `spin_once` calls in progress
        self.installed = False

    def handle(self, signum: int, _frame: object) -> None:
        self.asked = signum
        if not self.spinning:
            self.shutdown_if_asked()

    def shutdown_if_asked(self) -> None:
        if self.installed and self.asked is not None:
            rclpy.try_shutdown()


_STOP_SIGNALS = _StopSignals()


def spin_once(executor: Executor, timeout_sec: float) -> None:
    """``executor.spin_once``, after which a stop signal that arrived during it takes effect."""
    _STOP_SIGNALS.spinning += 1
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    finally:
        _STOP_SIGNALS.spinning -= 1
        if not _STOP_SIGNALS.spinning:
            _STOP_SIGNALS.shutdown_if_asked()


def spin(executor: Executor, context: Context, until: Future | None = None) -> None:
    """Run callbacks until the context shuts down (a signal) or ``until`` is done."""
    while context.ok() and (until is None or not until.done()):
        spin_once(executor, SPIN_PERIOD_S)


def release(executor: Executor, nodes: Sequence[Node] = ()) -> None:
    """Take ``nodes`` (default: all) off ``executor`` and shut it down, before the nodes are destroyed.

    The EventsExecutor aborts the process if it is destroyed while a node's callbacks are still
    registered with it (a node destroyed first, a timer event still queued), so every executor is
    released explicitly, never left to the garbage collector.
    """
    for node in list(nodes) or list(executor.get_nodes()):
        with suppress(Exception):  # already removed, or the context already shut down
            executor.remove_node(node)
    if not nodes:
        with suppress(Exception):
            executor.shutdown()


def _close(node: Node) -> None:
    close = getattr(node, "close", None)
    if callable(close):
        close()
    else:
        node.destroy_node()


def run_node(
    name: str,
    build: Callable[[], Node],
    args: Sequence[str] | None,
    start_errors: StartErrors = (),
    work: Callable[[Node, Executor], int] | None = None,
) -> int:
    """The ``main()`` of a node: init, build, spin (or ``work``), and one exit-code policy.

    :param name: the executable's name (prefix of its one-line errors).
    :param build: makes the node (raises one of ``start_errors`` when it cannot start).
    :param args: the command line (None: ``sys.argv``).
    :param start_errors: exception types that mean "cannot start" (exit status 2).
    :param work: what to do with the node instead of spinning it (e.g. train); returns the exit
        status. By default the node is spun until a signal, or until its ``failure`` or its
        ``finished`` future (when it has one) is done; a failure holding an exception is raised as
        a start error, a finished node exits 0 (a bag player that played its bag once).
    """
    # Only the main thread may install signal handlers; elsewhere rclpy's own stay (see _StopSignals).
    if threading.current_thread() is not threading.main_thread():
        return _run(name, build, args, start_errors, work, SignalHandlerOptions.ALL)
    # `kill -USR1 PID` prints where the node is (every thread's stack) and lets it go on.
    with suppress(OSError, ValueError):
        faulthandler.register(signal.SIGUSR1, file=2, all_threads=True)  # fd 2: stderr as started
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {signum: signal.signal(signum, _STOP_SIGNALS.handle) for signum in stops}
    _STOP_SIGNALS.asked, _STOP_SIGNALS.installed = None, True
    try:
        return _run(name, build, args, start_errors, work, SignalHandlerOptions.NO)
    finally:
        _STOP_SIGNALS.installed = False
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _run(
    name: str,
    build: Callable[[], Node],
    args: Sequence[str] | None,
    start_errors: StartErrors,
    work: Callable[[Node, Executor], int] | None,
    signal_handlers: SignalHandlerOptions,
) -> int:
    try:
        rclpy.init(args=list(args) if args is not None else None, signal_handler_options=signal_handlers)
    except (RCLError, ValueError, RuntimeError) as exc:
        print(f"{name}: cannot start: bad command line ({exc}); expected --ros-args -p name:=value",
              file=sys.stderr)  # fmt: skip
        return 2
    _STOP_SIGNALS.shutdown_if_asked()  # a signal that came before the context existed
    cannot_start: tuple[type[BaseException], ...] = (*start_errors, StartError)
    node: Node | None = None
    executor: Executor | None = None
    code = 0
    try:
        executor = make_executor(kind=executor_kind())
        node = build()
        if work is not None:
            code = work(node, executor)
        else:
            executor.add_node(node)
            failure = getattr(node, "failure", None)
            finished = getattr(node, "finished", None)
            until = failure if isinstance(failure, Future) else finished
            spin(executor, node.context, until if isinstance(until, Future) else None)
            if isinstance(failure, Future) and failure.done() and isinstance(failure.result(), BaseException):
                raise failure.result()
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0 if work is None else 130
    except RCLError:
        # A signal shut the context down while a callback was publishing: a normal stop.
        if rclpy.ok():
            raise
        code = 0 if work is None else 130
    except cannot_start as exc:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {exc}")
        code = 2
    except Exception:
        # A signal shut the context down under a callback that was taking a message: rclpy then
        # raises what it meets (a RuntimeError from the bindings). A normal stop, too.
        if rclpy.ok():
            raise
        code = 0 if work is None else 130
    finally:
        if executor is not None:
            release(executor)
        if node is not None:
            _close(node)
        rclpy.try_shutdown()
    return code
