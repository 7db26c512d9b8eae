"""The recorder's core (c4il_sim.demonstrations.recorder): checks, joint order, episode boundaries,
the bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from c4il_sim.demonstrations.bags import BagError, read_demonstration
from c4il_sim.demonstrations.recorder import JointStateBuffer


def test_refuses_bad_joint_states_and_reorders_good_ones() -> None:
    buf = JointStateBuffer()
    buf.add_joint_state(10, ["a", "b"], [1.0, 2.0], [0.1, 0.2])
    buf.add_joint_state(20, ["b", "a"], [4.0, 3.0], [0.4, 0.3])
    bad = [
        (30, ["a", "c"], [1.0, 2.0], [], "differ from the recording's"),
        (30, ["a", "b"], [1.0], [], "1 position values for 2 joints"),
        (30, ["a", "b"], [1.0, float("nan")], [], "non-finite position"),
        (30, ["a", "b"], [1.0, 2.0], [0.0, float("inf")], "non-finite velocity"),
        (5, ["a", "b"], [1.0, 2.0], [], "earlier than the previous"),
    ]
    for stamp, names, pos, vel, message in bad:
        with pytest.raises(BagError, match=message):
            buf.add_joint_state(stamp, names, pos, vel)
    assert len(buf) == 2 and buf.joint_names == ("a", "b")
    with pytest.raises(BagError, match="non-empty and unique"):
        JointStateBuffer().add_joint_state(0, ["a", "a"], [1.0, 2.0])


def test_episodes_from_step_results_else_tags_else_one(tmp_path: Path) -> None:
    by_steps = JointStateBuffer()
    for i in range(6):
        by_steps.add_joint_state(i, ["j"], [float(i)], frame_id="")
    for stamp, episode in [(0, 1), (1, 1), (3, 2), (4, 2), (5, 3)]:  # stamp 2 has no StepResult
        by_steps.add_step(stamp, episode)
    assert by_steps.episode_slices() == ("step_result", [(0, 3), (3, 2), (5, 1)])

    by_tags = JointStateBuffer()
    for i, tag in enumerate(["episode_2", "episode_2", "episode_3", "episode_2"]):
        by_tags.add_joint_state(i, ["j"], [float(i)], frame_id=tag)
    assert by_tags.episode_slices() == ("frame_id", [(0, 2), (2, 1), (3, 1)])

    untagged = JointStateBuffer()
    for i in range(3):
        untagged.add_joint_state(i, ["j"], [float(i)], frame_id="base")
    assert untagged.episode_slices() == ("single", [(0, 3)])

    out = by_steps.write(tmp_path / "rec", "/robot/joint_states", "sqlite3")
    demo = read_demonstration(out)
    assert demo.topic == "/robot/joint_states"
    assert [len(e) for e in demo.episodes] == [3, 2, 1]
    np.testing.assert_array_equal(np.concatenate([e.positions[:, 0] for e in demo.episodes]), np.arange(6.0))
    assert demo.custom_data["c4il.episode_boundaries_from"] == "step_result"


def test_nothing_recorded_writes_nothing(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="nothing was recorded"):
        JointStateBuffer().write(tmp_path / "rec", "/js")
    assert list(tmp_path.iterdir()) == []
