"""`c4il_learner.graph_launch.launched`: the graph's processes stop however the block ends, and a
signal stays an interrupt even when rclpy's bindings turn it into another error."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from c4il_learner.graph_launch import launched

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
