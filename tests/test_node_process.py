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

from ros_procs import NodeProcess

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
