"""`c4il_learner.graph.launch.launched`: the graph's processes stop however the block ends, and a
signal stays an interrupt even when rclpy's bindings turn it into another error."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from c4il_learner.graph.launch import launched
from ros_procs import is_live

SLEEPER = [sys.executable, "-c", "import time; time.sleep(60)"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_turned_into_a_bindings_error_leaves_as_an_interrupt(tmp_path: Path, sig: int) -> None:
    before = signal.getsignal(sig)
    with pytest.raises(KeyboardInterrupt), launched(tmp_path, os.environ) as graph:
        node = graph.start("sleeper", SLEEPER)
        try:
            os.kill(os.getpid(), sig)
            time.sleep(5)  # the handler raises here
        except KeyboardInterrupt:
            # What pybind11 does when the interrupt lands while it converts a callback's argument
            # (seen in `c4il soak` stopped by SIGINT): its own error, the interrupt gone.
            raise RuntimeError("Unable to convert call argument '0' to Python object") from None
    assert node.process.returncode is not None, "the graph's process was left running"
    assert signal.getsignal(sig) is before


def test_an_error_without_a_signal_is_left_as_it_is(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="not a signal"), launched(tmp_path, os.environ) as graph:
        node = graph.start("sleeper", SLEEPER)
        raise RuntimeError("not a signal")
    assert node.process.returncode is not None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_a_node_does_not_outlive_a_launcher_killed_outright(tmp_path: Path) -> None:
    # SIGKILL leaves the launcher no time to stop its graph, and each node has a session of its own:
    # without the kernel's parent-death signal the node would run on.
    script = (
        "import os, sys, time\n"
        "from pathlib import Path\n"
        "from c4il_learner.graph.launch import launched\n"
        f"with launched(Path({str(tmp_path)!r}), os.environ) as graph:\n"
        f"    node = graph.start('sleeper', {SLEEPER!r})\n"
        "    print(node.process.pid, flush=True)\n"
        "    time.sleep(60)\n"
    )
    launcher = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert launcher.stdout is not None
    node_pid = int(launcher.stdout.readline())
    assert is_live(node_pid)
    launcher.kill()
    launcher.wait(timeout=10)
    deadline = time.monotonic() + 10.0
    while is_live(node_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = is_live(node_pid)
    if alive:
        os.kill(node_pid, signal.SIGKILL)
    assert not alive, "the node outlived its launcher by 10 s"
