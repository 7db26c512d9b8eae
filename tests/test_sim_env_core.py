"""Contract tests of c4il_sim.env.core.SimCore over every supported environment (real MuJoCo)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np
import pytest

from c4il_sim.env.core import SUPPORTED_ENVS, SimCore, SimError, StepOutcome, observes_contact_forces
from c4il_sim.errors import ActionError, UnknownEnvError


@pytest.fixture(params=SUPPORTED_ENVS)
def core(request: pytest.FixtureRequest) -> Iterator[SimCore]:
    c = SimCore(request.param, seed=3)
    yield c
    c.close()


def _expected_names(model: mujoco.MjModel) -> list[str]:
    """The documented expansion of the model's joints, computed straight from the MuJoCo model."""
    names: list[str] = []
    for j in range(model.njnt):
        joint = model.joint(j)
        if int(joint.type[0]) == mujoco.mjtJoint.mjJNT_FREE:
            names += [joint.name + s for s in ("_x", "_y", "_z", "_rx", "_ry", "_rz")]
        elif int(joint.type[0]) == mujoco.mjtJoint.mjJNT_BALL:
            names += [joint.name + s for s in ("_rx", "_ry", "_rz")]
        else:
            names.append(joint.name)
    return names


def test_joint_names_match_the_model(core: SimCore) -> None:
    model = core.env.unwrapped.model
    assert core.joint_names == _expected_names(model)
    assert len(set(core.joint_names)) == len(core.joint_names)
    assert core.action_dim == model.nu
    core.reset()
    pos, vel = core.joint_positions(), core.joint_velocities()
    assert pos.shape == vel.shape == (len(core.joint_names),)
    assert pos.dtype == vel.dtype == np.float64
    data = core.env.unwrapped.data
    # A scalar joint's entry is exactly its qpos/qvel in the model (name-keyed access).
    for j in range(model.njnt):
        joint = model.joint(j)
        if joint.name in core.joint_names:
            i = core.joint_names.index(joint.name)
            assert pos[i] == data.joint(joint.name).qpos[0]
            assert vel[i] == data.joint(joint.name).qvel[0]


def test_observations_and_positions_stay_finite(core: SimCore) -> None:
    obs = core.reset()
    assert obs.shape == (core.observation_dim,)
    assert core.episode_id == 1 and core.step_id == 0
    rng = np.random.default_rng(0)
    space = core.action_space
    in_episode = 0
    for _ in range(150):
        out = core.step(rng.uniform(space.low, space.high))
        in_episode += 1
        assert core.step_id == in_episode
        assert isinstance(out, StepOutcome)
        assert out.observation.shape == (core.observation_dim,)
        assert np.isfinite(out.observation).all() and np.isfinite(out.reward)
        assert np.isfinite(core.joint_positions()).all() and np.isfinite(core.joint_velocities()).all()
        assert not out.diverged
        if out.done:
            core.reset()
            in_episode = 0
    assert core.dt > 0


def _trajectory(env_id: str, seed: int, steps: int) -> list[np.ndarray]:
    with SimCore(env_id, seed=seed) as c:
        rows = [np.concatenate([c.reset(), c.joint_positions(), c.joint_velocities()])]
        rng = np.random.default_rng(42)
        for _ in range(steps):
            out = c.step(rng.uniform(-1.0, 1.0, c.action_dim))
            rows.append(np.concatenate([out.observation, c.joint_positions(), c.joint_velocities()]))
            if out.done:
                break
        return rows


@pytest.mark.parametrize("env_id", SUPPORTED_ENVS)
def test_same_seed_same_trajectory(env_id: str) -> None:
    a, b = _trajectory(env_id, 11, 40), _trajectory(env_id, 11, 40)
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra, rb)
    other = _trajectory(env_id, 12, 0)
    assert not np.array_equal(a[0], other[0]), "a different seed must give a different start"


def test_seed_of_constructor_and_of_reset() -> None:
    with SimCore("InvertedPendulum-v5", seed=5) as c1, SimCore("InvertedPendulum-v5") as c2:
        first = c1.reset()
        np.testing.assert_array_equal(c2.reset(seed=5), first)
        assert not np.array_equal(c1.reset(), first), "a reset without seed continues the stream"
        np.testing.assert_array_equal(c1.reset(seed=5), first)


def test_reset_increments_episode_ids(core: SimCore) -> None:
    assert core.episode_id == 0 and core.done
    for expected in (1, 2, 3):
        core.reset()
        assert core.episode_id == expected and core.step_id == 0 and not core.done
        core.step(np.zeros(core.action_dim))
        core.step(np.zeros(core.action_dim))
        assert core.step_id == 2


@pytest.mark.parametrize(
    "bad",
    [np.zeros(0), np.zeros(9), np.zeros((1, 1)), [float("nan")], [float("inf")], ["x"]],
    ids=["empty", "too-long", "2d", "nan", "inf", "text"],
)
def test_bad_action_rejected_and_nothing_changes(bad: object) -> None:
    with SimCore("InvertedPendulum-v5", seed=0) as c:
        c.reset()
        c.step([0.1])
        qpos = c.joint_positions()
        with pytest.raises(ActionError) as err:
            c.step(bad)  # type: ignore[arg-type]
        assert isinstance(err.value, SimError)
        assert c.step_id == 1 and c.episode_id == 1
        np.testing.assert_array_equal(c.joint_positions(), qpos)


def test_wrong_length_message_names_the_expected_length() -> None:
    with SimCore("HalfCheetah-v5") as c:
        c.reset()
        with pytest.raises(ActionError, match="must have 6 component"):
            c.step(np.zeros(2))


def test_step_needs_a_running_episode() -> None:
    with SimCore("InvertedPendulum-v5", max_episode_steps=3) as c:
        with pytest.raises(ActionError, match="reset"):
            c.step([0.0])
        c.reset(seed=0)
        outs = [c.step([0.0]) for _ in range(3)]
        assert [o.truncated for o in outs] == [False, False, True]
        assert c.done
        with pytest.raises(ActionError, match="over"):
            c.step([0.0])


def test_unknown_env_id_names_the_supported_ones() -> None:
    with pytest.raises(UnknownEnvError) as err:
        SimCore("Humanoid-v9")
    for env_id in SUPPORTED_ENVS:
        assert env_id in str(err.value)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"seed": -1},
        {"max_episode_steps": 0},
        {"seed": True},
        {"early_termination": False},
        {"start_speed": 1.0},
        {"contact_forces": False},
    ],
)
def test_bad_constructor_arguments(kwargs: dict[str, Any]) -> None:
    # A pendulum's task ends its episode when it falls: there is no fixed-length variant to ask for.
    with pytest.raises(SimError):
        SimCore("InvertedPendulum-v5", **kwargs)


@pytest.mark.parametrize("speed", [-0.5, np.nan, np.inf, "2"])
def test_a_start_speed_must_be_a_finite_speed(speed: Any) -> None:
    with pytest.raises(SimError, match="start_speed must be a finite speed"):
        SimCore("Walker2d-v5", start_speed=speed)


@pytest.mark.parametrize("env_id", ["Walker2d-v5", "Ant-v5", "HalfCheetah-v5"])
def test_episodes_start_moving_forward_at_a_drawn_speed_the_seed_repeats(env_id: str) -> None:
    def forward_speeds(start_speed: float) -> list[float]:
        with SimCore(env_id, start_speed=start_speed) as core:
            speeds = []
            for episode in range(6):
                core.reset(seed=7 if episode == 0 else None)
                speeds.append(float(core.joint_velocities()[0]))  # rootx, or the free joint's x
            return speeds

    at_rest, moving = np.array(forward_speeds(0.0)), np.array(forward_speeds(2.0))
    assert np.abs(at_rest).max() < 0.5  # Gymnasium's reset noise only
    # The seeded reset draws the same noise, then the speed (which moves the stream on).
    assert 0.0 <= moving[0] - at_rest[0] <= 2.0
    assert (np.abs(moving - 1.0) < 1.5).all() and moving.mean() > at_rest.mean() + 0.3, moving
    assert np.ptp(moving) > 0.2, moving
    assert forward_speeds(2.0) == moving.tolist()


def test_no_early_termination_runs_a_fallen_walker_to_the_time_limit() -> None:
    lengths = {}
    for early in (True, False):
        with SimCore("Walker2d-v5", seed=0, max_episode_steps=300, early_termination=early) as core:
            core.reset(seed=0)
            steps = 0
            while not core.done:
                core.step(np.zeros(core.action_dim))  # no torque: the walker falls over
                steps += 1
            lengths[early] = steps
    assert lengths[True] < 300
    assert lengths[False] == 300


@pytest.mark.parametrize("absurd", [1e30, np.inf, np.nan])
def test_divergence_truncates_with_finite_observation(core: SimCore, absurd: float) -> None:
    core.reset(seed=0)
    before = core.step(np.zeros(core.action_dim)).observation
    data = core.env.unwrapped.data
    data.qvel[:] = absurd  # inject divergence into the real MuJoCo state
    out = core.step(np.zeros(core.action_dim))
    assert out.diverged and out.truncated and not out.terminated
    assert "diverged" in out.info
    assert np.isfinite(out.observation).all() and out.reward == 0.0
    np.testing.assert_array_equal(out.observation, before)
    assert core.done
    with pytest.raises(ActionError):
        core.step(np.zeros(core.action_dim))
    obs = core.reset()
    assert np.isfinite(obs).all() and core.episode_id == 2
    assert not core.step(np.zeros(core.action_dim)).diverged


def test_free_joint_rotation_vector() -> None:
    with SimCore("Ant-v5", seed=0) as c:
        c.reset()
        data = c.env.unwrapped.data
        half = np.pi / 4  # 90 degrees about z
        data.qpos[:7] = [1.0, 2.0, 0.5, np.cos(half), 0.0, 0.0, np.sin(half)]
        pos = c.joint_positions()
        np.testing.assert_allclose(pos[:6], [1.0, 2.0, 0.5, 0.0, 0.0, np.pi / 2], atol=1e-12)
        data.qpos[3:7] = [-np.cos(half), 0.0, 0.0, -np.sin(half)]  # the same rotation, other sign
        np.testing.assert_allclose(c.joint_positions()[3:6], [0.0, 0.0, np.pi / 2], atol=1e-12)
        data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        np.testing.assert_array_equal(c.joint_positions()[3:6], [0.0, 0.0, 0.0])
        np.testing.assert_array_equal(c.joint_velocities(), data.qvel)


@pytest.mark.parametrize("env_id", ["InvertedDoublePendulum-v5", "HalfCheetah-v5"])
def test_a_restored_simulator_goes_on_exactly_as_the_one_it_replaces(env_id: str) -> None:
    """What a restarted sim_node does for the learner: the state a StepResult carries, restored in
    another simulator (another seed, another process's stream), gives the very same next steps."""
    rng = np.random.default_rng(1)
    with SimCore(env_id, seed=3) as first, SimCore(env_id, seed=99) as second:
        first.reset(3)
        actions = [0.05 * rng.uniform(-1, 1, first.action_dim) for _ in range(12)]
        for a in actions[:4]:
            first.step(a)
        obs = second.restore(first.state(), first.episode_id, first.step_id, first.episode_index)
        np.testing.assert_array_equal(obs, first.observation)
        assert (second.episode_id, second.step_id, second.episode_index) == (
            first.episode_id,
            first.step_id,
            first.episode_index,
        )
        for a in actions[4:]:
            one, two = first.step(a), second.step(a)
            np.testing.assert_array_equal(one.observation, two.observation)
            assert (one.reward, one.terminated, one.truncated) == (two.reward, two.terminated, two.truncated)
            if one.terminated:
                break
        second.reset()
        assert second.episode_id == first.episode_id + 1  # the ids go on from the restored episode


def test_restore_refuses_a_state_that_is_not_one() -> None:
    with SimCore("InvertedPendulum-v5") as core:
        n = core.state().size
        with pytest.raises(SimError, match="2 positions, 2 velocities and 2 warm-start"):
            core.restore(np.zeros(n - 1), 1, 0, 0)
        with pytest.raises(SimError, match="all finite"):
            core.restore(np.full(n, np.nan), 1, 0, 0)
        with pytest.raises(SimError, match="episode_id >= 1"):
            core.restore(np.zeros(n), 0, 0, 0)
        with pytest.raises(SimError, match="past InvertedPendulum-v5's time limit"):
            core.restore(np.zeros(n), 1, 1000, 0)


def test_ant_without_its_contact_forces_observes_the_first_27_numbers_and_pays_the_same() -> None:
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, size=(40, 8))
    runs = {}
    for forces in (True, False):
        with SimCore("Ant-v5", contact_forces=forces) as core:
            obs = [core.reset(seed=5)]
            rewards = []
            for a in actions:
                out = core.step(a)
                obs.append(out.observation)
                rewards.append(out.reward)
            runs[forces] = (np.array(obs), np.array(rewards), core.observation_dim)
    (with_obs, with_r, with_dim), (without_obs, without_r, without_dim) = runs[True], runs[False]
    assert (with_dim, without_dim) == (105, 27)
    np.testing.assert_array_equal(without_obs, with_obs[:, :27])  # the body moves alike
    assert np.abs(with_obs[1:, 27:]).max() > 0  # what is left out: forces, not zeros
    np.testing.assert_array_equal(without_r, with_r)  # the reward still charges them


def test_a_policys_observation_length_says_whether_it_saw_the_contact_forces() -> None:
    assert observes_contact_forces("Ant-v5", 105) is True
    assert observes_contact_forces("Ant-v5", 27) is False
    assert observes_contact_forces("HalfCheetah-v5", 17) is True
