"""The test harness's node processes (tests/ros_procs.py) start with SIGINT at its default.

A fault injected on purpose: the starting process ignores SIGINT (as a test process can end up
doing), and a Python command started from it must still stop on SIGINT, with its
KeyboardInterrupt, instead of being killed after the stop's timeout.
"""

from __future__ import annotations

import os
import signal
import sys
import time

from ros_procs import NodeProcess, descendants, is_live

WAITS_FOR_SIGINT = (
    "import sys, time\n"
    "try:\n"
    "    print('up', flush=True)\n"  # inside the try: a SIGINT right after 'up' is still caught
    "    time.sleep(120)\n"
    "except KeyboardInterrupt:\n"
    "    print('interrupted', flush=True)\n"
    "    sys.exit(130)\n"
)


def test_a_command_stops_on_sigint_even_when_its_starter_ignores_it() -> None:
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc = NodeProcess([sys.executable, "-c", WAITS_FOR_SIGINT], dict(os.environ))
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 60.0
    while "up" not in proc.output() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.stop(signal.SIGINT, timeout=30.0) == 130, proc.output()
    assert "interrupted" in proc.output()


# Ignores SIGINT (a command stuck where no signal reaches it), starts a child in a session of its
# own (as a launcher starts its nodes), and dumps its stack on SIGUSR1 (as every c4il command does).
STUCK_WITH_A_CHILD = (
    "import faulthandler, signal, subprocess, sys, time\n"
    "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "faulthandler.register(signal.SIGUSR1)\n"
    "sleeper = [sys.executable, '-c', 'import time; time.sleep(120)']\n"
    "child = subprocess.Popen(sleeper, start_new_session=True)\n"
    "print('up', child.pid, flush=True)\n"
    "def stuck_here():\n"
    "    time.sleep(120)\n"
    "stuck_here()\n"
)


def test_a_command_that_never_stops_is_killed_with_its_stack_and_every_descendant() -> None:
    proc = NodeProcess([sys.executable, "-c", STUCK_WITH_A_CHILD], dict(os.environ))
    deadline = time.monotonic() + 60.0
    while "up" not in proc.output() and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(proc.output().split()[1])
    assert child in descendants(proc.pid)
    assert proc.stop(signal.SIGINT, timeout=2.0) == -signal.SIGKILL
    assert "in stuck_here" in proc.output(), proc.output()  # the stack, printed before the kill
    deadline = time.monotonic() + 10.0
    while is_live(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not is_live(child), "the child in its own session outlived the stop"
