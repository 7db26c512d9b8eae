"""The observation layouts against Gymnasium's own observations: built from SimCore's joint states
by name (and the external parts from MuJoCo's data), every supported environment's observation
comes out as the environment computes it, on random states."""

from __future__ import annotations

import numpy as np
import pytest

from c4il_sim.env.core import SimCore
from c4il_sim.env.ids import SUPPORTED_ENVS
from c4il_sim.env.observation_layout import (
    ObservationError,
    build_observation,
    external_parts,
    layout_size,
    observation_layout,
)

CASES = [(env, True) for env in SUPPORTED_ENVS] + [("Ant-v5", False)]


def _external(core: SimCore, env_id: str, contact_forces: bool) -> dict[str, np.ndarray]:
    data = core.env.unwrapped.data
    parts = external_parts(observation_layout(env_id, contact_forces))
    if env_id == "InvertedDoublePendulum-v5":
        return {parts[0].what: np.asarray(data.qfrc_constraint[:1])}
    if env_id == "Ant-v5" and contact_forces:
        return {parts[0].what: np.asarray(core.env.unwrapped.contact_forces[1:]).ravel()}
    assert not parts
    return {}


@pytest.mark.parametrize(("env_id", "contact_forces"), CASES)
def test_the_observation_built_from_joint_states_is_the_environments(
    env_id: str, contact_forces: bool
) -> None:
    kwargs = {"contact_forces": contact_forces} if env_id == "Ant-v5" else {}
    core = SimCore(env_id, seed=3, **kwargs)
    layout = observation_layout(env_id, contact_forces)
    assert layout_size(layout) == core.observation_dim
    rng = np.random.default_rng(0)
    low, high = core.action_space.low, core.action_space.high
    checked = 0
    obs = core.reset()
    for _ in range(60):
        names = core.joint_names
        positions = dict(zip(names, core.joint_positions(), strict=True))
        velocities = dict(zip(names, core.joint_velocities(), strict=True))
        built = build_observation(layout, positions, velocities, _external(core, env_id, contact_forces))
        expected = np.asarray(obs, dtype=np.float64)
        if env_id == "Ant-v5":
            # The layout gives a unit quaternion with w >= 0 (its doc). Gymnasium's reset noise
            # leaves the first one of an episode off unit length; MuJoCo's first step makes it one.
            expected[1:5] *= np.sign(expected[1]) / np.linalg.norm(expected[1:5])
        np.testing.assert_allclose(built, expected, rtol=0, atol=1e-9)
        checked += 1
        outcome = core.step(rng.uniform(low, high))
        obs = core.reset() if outcome.terminated or outcome.truncated else outcome.observation
    core.close()
    assert checked == 60


def test_a_missing_joint_and_a_missing_external_part_are_named() -> None:
    layout = observation_layout("InvertedDoublePendulum-v5")
    positions = {"slider": 0.0, "hinge": 0.1}
    velocities = {"slider": 0.0, "hinge": 0.0, "hinge2": 0.0}
    with pytest.raises(ObservationError, match=r"missing: hinge2.*constraint force"):
        build_observation(layout, positions, velocities)


def test_a_non_finite_joint_state_is_refused() -> None:
    layout = observation_layout("InvertedPendulum-v5")
    with pytest.raises(ObservationError, match="not finite"):
        build_observation(layout, {"slider": float("nan"), "hinge": 0.0}, {"slider": 0.0, "hinge": 0.0})


def test_an_unsupported_environment_is_refused_with_the_list() -> None:
    with pytest.raises(ObservationError, match=r"Hopper-v5.*supported: InvertedPendulum-v5"):
        observation_layout("Hopper-v5")
