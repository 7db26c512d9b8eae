"""`c4il train` as a user runs it (a separate process): clear errors; and a run killed with SIGKILL
after its first checkpoints, started again: it resumes (the step count continues, rows already
written stay, none appears twice) and finishes with every output file."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from c4il_learner import cli

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
TINY = ["--n-steps", "64", "--batch-size", "64", "--n-epochs", "2", "--eval-episodes", "1"]


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "c4il_learner.cli", "train", *args]


def _env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def _rows(path: Path) -> list[list[str]]:
    with path.open(newline="") as f:
        return list(csv.reader(f))


def test_train_cli_reports_bad_settings(tmp_path: Path) -> None:
    proc = subprocess.run(
        _cmd("--reward", "combined", "--out", str(tmp_path / "x")), capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2 and "needs an expert demonstration" in proc.stderr
    proc = subprocess.run(
        _cmd(
            "--reward",
            "combined",
            "--expert-bag",
            str(tmp_path / "missing"),
            "--timesteps",
            "64",
            "--out",
            str(tmp_path / "y"),
        ),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "cannot read the expert demonstration" in proc.stderr


def test_resume_after_sigkill(tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = [
        "--env", "InvertedDoublePendulum-v5", "--reward", "correspondence", "--expert-bag", str(BAG),
        "--timesteps", "3072", "--seed", "3", "--out", str(out), "--eval-every", "512",
        "--checkpoint-every", "256", "--progress-every", "512", *TINY,
    ]  # fmt: skip
    proc = subprocess.Popen(_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=_env())
    latest = out / "checkpoints" / "latest.json"
    deadline = time.monotonic() + 90
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if latest.exists() and json.loads(latest.read_text())["num_timesteps"] >= 512:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "training ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    state = json.loads(latest.read_text())
    before = _rows(out / "episodes.csv")
    evals_before = _rows(out / "evaluations.csv")
    assert not (out / "summary.json").exists()
    assert len(before) - 1 >= state["episodes_rows"] > 0

    again = subprocess.run(_cmd(*args), capture_output=True, text=True, timeout=120, env=_env())
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"resuming from the checkpoint at step {state['num_timesteps']}" in again.stdout
    assert "[train] step" in again.stdout and "[eval]" in again.stdout and f"results in {out}" in again.stdout

    # every output of a finished run
    for name in ("config.json", "episodes.csv", "evaluations.csv", "policy.zip", "policy_vecnormalize.pkl"):
        assert (out / name).is_file(), name
    assert any(p.name.startswith("events.out.tfevents") for p in (out / "tb").iterdir())
    final_ckpt = json.loads(latest.read_text())
    assert (out / "checkpoints" / final_ckpt["folder"] / "model.zip").is_file()
    assert (out / "checkpoints" / final_ckpt["folder"] / "vecnormalize.pkl").is_file()
    config = json.loads((out / "config.json").read_text())
    assert (config["reward_mode"], config["seed"], config["n_steps"]) == ("correspondence", 3, 64)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_timesteps"] >= 3072
    after = _rows(out / "episodes.csv")
    kept = state["episodes_rows"]
    assert after[: kept + 1] == before[: kept + 1]  # header and rows up to the checkpoint kept as they were
    body = after[1:]
    assert [int(r[0]) for r in body] == list(range(len(body)))  # episode numbers: no gap, no repeat
    steps = [int(r[1]) for r in body]
    assert steps == sorted(steps) and steps[-1] <= summary["num_timesteps"]
    assert int(body[kept][1]) > state["num_timesteps"]  # the first new row comes after the checkpoint
    evals = [int(r[0]) for r in _rows(out / "evaluations.csv")[1:]]
    assert evals == sorted(set(evals)) and evals[-1] == summary["num_timesteps"]
    assert [int(r[0]) for r in evals_before[1:] if int(r[0]) <= state["num_timesteps"]] == [
        s for s in evals if s <= state["num_timesteps"]
    ]
    # the wall clock continues too: the run's total covers both sessions
    assert summary["wall_time_s"] > float(body[kept - 1][-1])
    # correspondence mode trains on r_corr: the training return is the correspondence return
    header = after[0]
    for row in body:
        r = dict(zip(header, row, strict=True))
        assert float(r["train_return"]) == pytest.approx(float(r["corr_return"]), rel=1e-5)
        assert float(r["env_return"]) > float(r["corr_return"])  # r_env ~ 9 a step, r_corr <= 1
    assert summary["final_evaluation"]["episodes"] == 1


def _robot_bag(path: Path) -> None:
    """The shipped demonstration as a robot's recording might hold it: next to another JointState
    topic, with no joint names and all-zero header stamps."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from c4il_sim.demonstrations.bags import read_demonstration

    ts = get_typestore(Stores.ROS2_JAZZY)
    js, header, stamp = (
        ts.types[t]
        for t in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    episode = read_demonstration(BAG).episodes[0]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        robot = w.add_connection("/robot/joint_states", js.__msgtype__, typestore=ts)
        other = w.add_connection("/gripper/joint_states", js.__msgtype__, typestore=ts)
        for i, q in enumerate(episode.positions[:200]):
            empty = np.zeros(0)
            msg = js(
                header=header(stamp=stamp(sec=0, nanosec=0), frame_id=""),
                name=[],
                position=q,
                velocity=empty,
                effort=empty,
            )
            w.write(robot, 10**18 + i * 40_000_000, bytes(ts.serialize_cdr(msg, js.__msgtype__)))
            grip = js(
                header=header(stamp=stamp(sec=0, nanosec=0), frame_id=""),
                name=["finger"],
                position=np.zeros(1),
                velocity=empty,
                effort=empty,
            )
            w.write(other, 10**18 + i * 40_000_000 + 1, bytes(ts.serialize_cdr(grip, js.__msgtype__)))


def test_train_takes_the_demonstrations_topic_and_joint_names(tmp_path: Path) -> None:
    bag = tmp_path / "robot"
    _robot_bag(bag)
    base = [
        "--reward",
        "correspondence",
        "--expert-bag",
        str(bag),
        "--timesteps",
        "128",
        "--eval-every",
        "100000",
        *TINY,
    ]

    def train(*extra: str) -> subprocess.CompletedProcess[str]:
        out = str(tmp_path / f"run{len(extra)}")
        return subprocess.run(
            _cmd(*base, *extra, "--out", out), capture_output=True, text=True, timeout=120, env=_env()
        )

    several = train()
    assert several.returncode == 2 and "several sensor_msgs/msg/JointState topics" in several.stderr
    assert "--expert-topic" in several.stderr
    nameless = train("--expert-topic", "/robot/joint_states")
    assert nameless.returncode == 2 and "carry no joint names" in nameless.stderr
    assert "--expert-joint-names" in nameless.stderr
    ok = train("--expert-topic", "/robot/joint_states", "--expert-joint-names", "slider,hinge")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    config = json.loads((tmp_path / "run4" / "config.json").read_text())
    assert config["expert_topic"] == "/robot/joint_states" and config["expert_joint_names"] == [
        "slider",
        "hinge",
    ]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (("--reward", "gw"), "needs an expert demonstration"),
        (
            ("--reward", "gw", "--expert-bag", "bags/inverted_pendulum_expert", "--gw-solver", "sinkhorn"),
            "gw_solver",
        ),
        (("--reward", "gw", "--expert-bag", "bags/inverted_pendulum_expert", "--gw-max-states", "1"), ">= 2"),
        (("--match", '{"bogus": 1}'), "unknown matching parameters ['bogus']"),
        (("--match", "[1, 2]"), "expected a JSON object"),
        (
            (
                "--match",
                '{"expert_held": ["tail"]}',
                "--reward",
                "combined",
                "--expert-bag",
                "bags/inverted_pendulum_expert",
            ),
            "expert_held",
        ),
    ],
)
def test_gw_and_matching_options_are_checked(tmp_path: Path, flags: tuple[str, ...], message: str) -> None:
    proc = subprocess.run(
        _cmd(*flags, "--timesteps", "64", "--out", str(tmp_path / "run")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr[-2000:]
    assert not (tmp_path / "run" / "config.json").exists()  # nothing written for a run that cannot start


def test_an_interrupt_while_a_command_imports_is_status_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Ctrl-C (or a test's SIGINT) during the seconds a command's module takes to import: once it
    # escaped as a KeyboardInterrupt, and the process died by SIGINT (status -2, not 130).
    from c4il_learner import cli

    def interrupted(name: str) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.importlib, "import_module", interrupted)
    assert cli.main(["bench"]) == 130
    assert "c4il: interrupted" in capsys.readouterr().err


def test_an_error_a_library_made_of_an_interrupt_still_ends_as_one(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # In CI, SIGINT reached `c4il export-policy` inside onnxruntime's initialisation, which raised
    # "ImportError: initialization failed" from the KeyboardInterrupt: exit 1 for a Ctrl-C.
    from c4il_learner import cli

    def broken_by_an_interrupt(_argv: list[str]) -> int:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli, "_main", broken_by_an_interrupt)
    assert cli.main(["export-policy"]) == 130
    assert "interrupted (ImportError: initialization failed)" in capsys.readouterr().err

    def broken(_argv: list[str]) -> int:
        raise ImportError("initialization failed")

    monkeypatch.setattr(cli, "_main", broken)
    with pytest.raises(ImportError):  # no interrupt anywhere: the error is the command's own
        cli.main(["export-policy"])


def test_a_commands_lazy_extensions_are_imported_with_it_while_interrupts_are_held(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from c4il_learner import cli

    before = signal.getsignal(signal.SIGINT)
    handler_at_import: dict[str, object] = {}
    real_import = cli.importlib.import_module

    def recording(name: str) -> object:
        handler_at_import.setdefault(name, signal.getsignal(signal.SIGINT))
        return real_import(name)

    monkeypatch.setattr(cli.importlib, "import_module", recording)
    for argv, extensions in (
        (["export-policy", "--help"], ["onnx", "onnxruntime"]),
        (["train", "--expert-dataset=DIR", "--help"], ["pyarrow.parquet"]),
    ):
        handler_at_import.clear()
        with pytest.raises(SystemExit):  # argparse ends --help with exit 0
            cli.main(argv)
        for extension in extensions:
            assert extension in handler_at_import, f"{extension} is not imported with {argv}"
            assert handler_at_import[extension] is not before, f"{extension} is imported with SIGINT not held"
    handler_at_import.clear()
    with pytest.raises(SystemExit):
        cli.main(["train", "--help"])
    assert "pyarrow.parquet" not in handler_at_import  # only a dataset needs it: a second at start


def test_an_interrupt_during_the_imports_waits_for_them_then_stops_the_command() -> None:
    # Ctrl-C inside mujoco's initialisation breaks it ("ImportError: initialization failed"); the
    # command holds it until its imports are done and then stops with it.
    before, reached_the_end = signal.getsignal(signal.SIGINT), False
    with pytest.raises(KeyboardInterrupt), cli._interrupt_after_imports():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)  # a handler that raised would have raised here
        reached_the_end = True
    assert reached_the_end
    assert signal.getsignal(signal.SIGINT) is before
    # Called in process (a test, a Ray worker), the command leaves no mark that would stop the
    # next training in this process: only `c4il` run as the program watches its interrupts.
    assert not cli.interrupted()


def test_an_interrupt_after_the_command_is_done_leaves_its_status() -> None:
    # The README test stopped `c4il record` with SIGINT just as it finished: the interrupt landed
    # while the interpreter shut down, and a recording that had worked ended as death by SIGINT.
    script = (
        "import os, signal, sys, time\n"
        "from c4il_learner import cli\n"
        "sys.argv = ['c4il']\n"  # no command: prints the help, status 2
        "code = cli.main()\n"
        "os.kill(os.getpid(), signal.SIGINT)\n"
        "time.sleep(0.5)\n"
        "sys.exit(code)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=_env()
    )
    assert proc.returncode == 2, proc.stderr
