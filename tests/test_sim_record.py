"""`c4il record` as users run it: a separate process writing a real bag, killed or not."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from c4il_learner import cli
from c4il_sim.demonstrations.bags import PARTIAL_MARKER, BagError, partial_path, read_demonstration
from c4il_sim.env.core import SimCore
from c4il_sim.env.policy import load_policy

REPO = Path(__file__).resolve().parents[1]
POLICY = REPO / "bags" / "inverted_pendulum_expert.zip"
C4IL = str(Path(sys.executable).parent / "c4il")
ENV = "InvertedPendulum-v5"
LONG = ("--max-steps", "100", "--out")  # short episodes: progress shows early


def _record(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """`c4il record ...` in this process, through the `c4il` dispatcher: (status, stdout, stderr)."""
    status = cli.main(["record", "--env", ENV, "--policy", str(POLICY), *args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_record_writes_what_the_expert_does(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    args = ["--episodes", "2", "--max-steps", "30", "--seed", "5", "--storage", "sqlite3", "--out", str(out)]
    status, stdout, stderr = _record(capsys, *args)
    assert status == 0, stderr
    assert "episode 2/2 (seed 6): 30 steps" in stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]

    demo = read_demonstration(out)
    assert "storage_identifier: sqlite3" in (out / "metadata.yaml").read_text()
    assert [len(e) for e in demo.episodes] == [31, 31]  # reset sample + 30 steps
    assert [e.seed for e in demo.episodes] == [5, 6]
    assert demo.info.env_id == ENV and demo.info.seed == 5 and demo.info.deterministic is True
    assert demo.info.policy == str(POLICY)

    # The same rollouts in-process: the bag holds exactly the expert's joint states.
    policy = load_policy(POLICY)
    with SimCore(ENV, max_episode_steps=30) as core:
        for episode in demo.episodes:
            obs = core.reset(seed=episode.seed)
            positions, velocities, total = [core.joint_positions()], [core.joint_velocities()], 0.0
            while True:
                outcome = core.step(policy(obs))
                obs, total = outcome.observation, total + outcome.reward
                positions.append(core.joint_positions())
                velocities.append(core.joint_velocities())
                if outcome.done:
                    break
            np.testing.assert_array_equal(episode.positions, np.array(positions))
            assert episode.velocities is not None
            np.testing.assert_array_equal(episode.velocities, np.array(velocities))
            assert episode.total_return == pytest.approx(total)
            assert episode.truncated is True and episode.terminated is False


def test_record_refuses_an_existing_out_and_bad_arguments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    status, _stdout, stderr = _record(capsys, "--episodes", "1", "--out", str(out))
    assert status == 2
    assert f"--out {out} exists already" in stderr
    assert [p.name for p in out.iterdir()] == ["keep.txt"]

    status = cli.main(
        ["record", "--env", ENV, "--policy", str(tmp_path / "no.zip"), "--out", str(tmp_path / "d")]
    )
    assert status == 2 and "is not a file (expected an SB3 zip)" in capsys.readouterr().err
    status, _stdout, stderr = _record(capsys, "--env", "Nope-v0", "--out", str(tmp_path / "d2"))
    assert status == 1 and "unknown env_id 'Nope-v0'" in stderr
    assert not (tmp_path / "d").exists() and not (tmp_path / "d2").exists()


def _start_long_recording(out: Path, log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as f:
        proc = subprocess.Popen(
            [C4IL, "record", "--env", ENV, "--policy", str(POLICY), "--episodes", "1000", *LONG, str(out)],
            stdout=f,
            stderr=subprocess.STDOUT,
        )
    # Wait until it is well into the recording: two whole episodes written.
    deadline = time.monotonic() + 60
    while "episode 2/1000" not in log.read_text():
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline, "recording did not progress"
        time.sleep(0.05)
    return proc


def test_killed_recording_leaves_no_complete_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    proc = _start_long_recording(out, tmp_path / "log.txt")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)

    assert not out.exists()
    tmp = partial_path(out)
    assert (tmp / PARTIAL_MARKER).is_file()  # the half-written one is there, and marked
    with pytest.raises(BagError, match="does not exist"):
        read_demonstration(out)
    for path in (tmp, tmp / out.name):
        with pytest.raises(BagError, match="half-written"):
            read_demonstration(path)

    # Recording again to the same --out clears the stale temporary and succeeds.
    status, _stdout, stderr = _record(capsys, "--episodes", "1", "--max-steps", "5", "--out", str(out))
    assert status == 0, stderr
    assert not tmp.exists()
    assert [len(e) for e in read_demonstration(out).episodes] == [6]


def test_terminated_recording_cleans_up(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = _start_long_recording(out, tmp_path / "log.txt")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) != 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.txt"]


def test_a_policy_for_another_body_is_refused_before_a_bag_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The pendulum's policy (4 observations) on the double pendulum (9): the error names both
    lengths, and nothing is left at --out."""
    out = tmp_path / "demo"
    status = cli.main(
        [
            "record",
            "--env",
            "InvertedDoublePendulum-v5",
            "--policy",
            str(POLICY),
            "--episodes",
            "1",
            "--out",
            str(out),
        ]
    )
    stderr = capsys.readouterr().err
    assert status != 0
    assert "takes observations of length 4, the environment gives 9" in stderr
    assert not out.exists() and not partial_path(out).exists()
