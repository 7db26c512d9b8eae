"""The `c4il` command line: one entry point, a subcommand per job.

Each subcommand lives in the package that owns it and is imported only when it runs, so that
`c4il --help` stays fast. A subcommand module provides `configure(parser)` and `run(args) -> int`.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from typing import Any

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "match": ("c4il_matcher.cli_match", "match two robots' embodiment graphs, print the correspondence"),
    "bench": (
        "c4il_matcher.bench.timings",
        "benchmark the correspondence core (kinematics, matching, reward)",
    ),
    "bench-correspondence": ("c4il_matcher.bench.correspondence", "correspondence accuracy on real robots"),
    "bench-node": ("c4il_matcher.bench.over_dds", "benchmark matcher_node over DDS: rewards/s and latency"),
    "bench-graph": (
        "c4il_learner.commands.bench_graph",
        "benchmark training steps/s through the graph vs in process",
    ),
    "record": ("c4il_sim.record", "record an expert policy's joint states to a rosbag2 bag"),
    "export-dataset": ("c4il_sim.dataset_cli", "write a demonstration bag as a LeRobot dataset (v3.0)"),
    "train": ("c4il_learner.commands.train", "train PPO in one process (no ROS transport)"),
    "demo": (
        "c4il_learner.commands.demo",
        "run the whole node graph: the double pendulum learns from the single",
    ),
    "experiment": (
        "c4il_learner.commands.experiment",
        "reproduce the thesis' experiment (three rewards, six seeds)",
    ),
    "score-reward": (
        "c4il_learner.commands.score_reward",
        "score saved policies under variants of a run's correspondence reward (what it pays for)",
    ),
    "export-policy": (
        "c4il_learner.deployment.policy_export",
        "export a trained policy to ONNX (normalisation inside)",
    ),
    "soak": (
        "c4il_learner.commands.soak",
        "a long run of the node graph: every process' memory and every reward",
    ),
}
# C extensions a command imports lazily, deep in its work: imported up front with the command, with
# SIGINT held (an interrupt inside onnxruntime's initialisation turned into "ImportError:
# initialization failed" and exit 1, once in CI). By command, and by an option that needs them.
LAZY_EXTENSIONS = {
    "export-policy": ("onnx", "onnxruntime"),
    "export-dataset": ("pyarrow.parquet",),
    "--expert-dataset": ("pyarrow.parquet",),  # a LeRobot dataset, read with pyarrow
}


def _lazy_extensions(argv: Sequence[str]) -> list[str]:
    """The lazy C extensions the command line ``argv`` will import (see LAZY_EXTENSIONS)."""
    words = {a.split("=", 1)[0] for a in argv}
    return [e for key, extensions in LAZY_EXTENSIONS.items() if key in words for e in extensions]


# Set by the SIGINT handler that `watch_interrupts` installs. A KeyboardInterrupt can be lost on
# its way: one raised while a finaliser or a library's catch-all runs is swallowed there, and the
# command went on training (seen once in ~150 interrupts of `c4il train`). Long loops check this.
_INTERRUPTED = threading.Event()


def _interrupt(_signum: int, _frame: Any) -> None:
    _INTERRUPTED.set()
    raise KeyboardInterrupt


def watch_interrupts() -> None:
    """From here on SIGINT raises KeyboardInterrupt as Python's own handler does, and is remembered
    for `interrupted` (only the main thread can set a handler: elsewhere nothing changes)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _interrupt)


def interrupted() -> bool:
    """Whether this process was sent SIGINT after `watch_interrupts`, even if the KeyboardInterrupt
    it raised was caught somewhere."""
    return _INTERRUPTED.is_set()


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    parser = argparse.ArgumentParser(
        prog="c4il",
        description="C4IL: structured-graph correspondence for imitation learning across robot bodies.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parsers = {}
    for name, (_module, text) in COMMANDS.items():
        parsers[name] = sub.add_parser(name, help=text, description=text)
    return parser, parsers


def main(argv: Sequence[str] | None = None) -> int:
    # Ctrl-C while a command's module is still importing (seconds, for torch) is an interrupt too:
    # status 130, not Python's death by SIGINT.
    # `kill -USR1 PID` prints where a command is (every thread's stack) and lets it go on.
    with suppress(OSError, ValueError):
        faulthandler.register(signal.SIGUSR1, file=2, all_threads=True)  # fd 2: stderr as started
    if argv is None:  # run as the program: the process' signals are ours (not a test's or Ray's)
        watch_interrupts()
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except KeyboardInterrupt:
        print("c4il: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        # An interrupt that a library turned into its own error (an ImportError from an
        # extension's initialisation, say) is still the user's Ctrl-C, not a failure.
        if not (interrupted() or _caused_by_interrupt(exc)):
            raise
        print(f"c4il: interrupted ({type(exc).__name__}: {exc})", file=sys.stderr)
        return 130
    finally:
        if argv is None and threading.current_thread() is threading.main_thread():
            # Run as the program, its status is now decided: a Ctrl-C while the interpreter shuts
            # down (a second or more, with torch loaded) would turn it into death by SIGINT (-2).
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among the causes or contexts of ``exc``."""
    seen: set[int] = set()
    pending: list[BaseException | None] = [exc]
    while pending:
        link = pending.pop()
        if link is None or id(link) in seen:
            continue
        seen.add(id(link))
        if isinstance(link, KeyboardInterrupt):
            return True
        pending += [link.__cause__, link.__context__]
    return False


@contextmanager
def _interrupt_after_imports() -> Iterator[None]:
    """Hold SIGINT until the block is done, then raise it as KeyboardInterrupt.

    An interrupt inside a C extension's initialisation breaks the extension instead of stopping the
    import: mujoco then fails with "ImportError: initialization failed" or the process crashes.
    """
    if threading.current_thread() is not threading.main_thread():  # only there can signals be set
        yield
        return
    held: list[int] = []

    def hold(signum: int, _frame: Any) -> None:
        held.append(signum)

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held:
        if previous is _interrupt:  # as if it had come a moment later, to the watching handler
            _INTERRUPTED.set()
        raise KeyboardInterrupt


def _main(argv: list[str]) -> int:
    parser, parsers = build_parser()
    # Configure only the chosen subcommand: importing every module would cost seconds.
    chosen = next((a for a in argv if not a.startswith("-")), None)
    if chosen in parsers:
        with _interrupt_after_imports():
            module = importlib.import_module(COMMANDS[chosen][0])
            # Most commands simulate, some only deep inside (a lazy import): import it here, held.
            importlib.import_module("mujoco")
            for extension in _lazy_extensions(argv):
                importlib.import_module(extension)
        module.configure(parsers[chosen])
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(COMMANDS[args.command][0])
    return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
