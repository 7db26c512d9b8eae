"""GWIL's reward (`c4il_learner.training.gw_reward`): known answers, the identity that ties the rewards to
the GW distance, and what the coupling's state budget does."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.stats import special_ortho_group

from c4il_learner.training.gw_reward import gw_rewards, normalised_distances


def _curve(n: int, seed: int = 0) -> np.ndarray:
    """A 3-D trajectory without symmetries (so its isometric copy has one best coupling)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 4.0 * np.pi, n)
    return np.c_[np.cos(t), np.sin(2.0 * t), 0.3 * t] + 0.05 * rng.normal(size=(n, 3))


def _isometric_copy(x: np.ndarray, dim: int, seed: int) -> np.ndarray:
    """``x`` embedded in ``dim`` dimensions, rotated, moved and scaled: the same shape elsewhere."""
    rotation = special_ortho_group.rvs(dim, random_state=seed)
    embedded = np.c_[x, np.zeros((len(x), dim - x.shape[1]))]
    return 2.5 * embedded @ rotation.T + np.arange(dim, dtype=float)


@pytest.mark.parametrize("shuffle", [False, True], ids=["same order", "shuffled"])
def test_trajectories_equal_up_to_an_isometry_get_the_maximum_reward(shuffle: bool) -> None:
    expert = _curve(120)
    learner = _isometric_copy(expert, dim=5, seed=2)
    if shuffle:  # GW does not know the order: only distances within each trajectory count
        learner = learner[np.random.default_rng(3).permutation(len(learner))]
    result = gw_rewards(expert, learner, max_states=0)
    assert result.distance == pytest.approx(0.0, abs=1e-9)
    assert result.rewards.shape == (120,)
    np.testing.assert_allclose(result.rewards, 0.0, atol=1e-9)  # 0 is the reward's maximum


def test_a_different_trajectory_gets_less_and_the_rewards_share_the_distance() -> None:
    expert = _curve(80)
    learner = np.random.default_rng(5).normal(size=(60, 7))
    result = gw_rewards(expert, learner, max_states=0)
    assert result.distance > 0.01
    assert np.all(result.rewards <= 0.0) and np.all(result.rewards >= -1.0)
    # sum_j q_j r_j = -GW with uniform q_j = 1/m
    assert float(result.rewards.mean()) == pytest.approx(-result.distance, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(result.coupling.sum(axis=0), 1.0 / 60, atol=1e-9)
    np.testing.assert_allclose(result.coupling.sum(axis=1), 1.0 / 80, atol=1e-9)


def test_a_closer_shape_gets_a_higher_reward() -> None:
    expert = _curve(100)
    rng = np.random.default_rng(7)
    near = _isometric_copy(expert, dim=4, seed=1) + 0.02 * rng.normal(size=(100, 4))
    far = _isometric_copy(expert, dim=4, seed=1) + 0.5 * rng.normal(size=(100, 4))
    assert gw_rewards(expert, near).rewards.mean() > gw_rewards(expert, far).rewards.mean()


def test_entropic_coupling_is_blurred_but_keeps_the_identity() -> None:
    expert = _curve(60)
    learner = _isometric_copy(expert, dim=3, seed=4)
    exact = gw_rewards(expert, learner, solver="exact", max_states=0)
    entropic = gw_rewards(expert, learner, solver="entropic", max_states=0)
    assert exact.distance < entropic.distance < 0.05
    assert float(entropic.rewards.mean()) == pytest.approx(-entropic.distance, rel=1e-6)


def test_a_state_budget_gives_each_state_the_reward_of_its_stretch() -> None:
    expert = _curve(300)
    learner = np.random.default_rng(1).normal(size=(50, 2)).cumsum(axis=0)
    result = gw_rewards(expert, learner, max_states=10)
    assert result.coupling.shape == (10, 10)
    assert result.rewards.shape == (50,)
    kept = np.unique(np.round(np.linspace(0, 49, 10)).astype(int))
    # constant from one kept state to the next
    for a, b in itertools.pairwise(kept):
        assert np.all(result.rewards[a:b] == result.rewards[a])
    assert len(np.unique(result.rewards)) <= 10


def test_single_state_and_still_trajectories_are_valid() -> None:
    assert np.all(normalised_distances(np.ones((4, 3))) == 0.0)
    result = gw_rewards(_curve(30), np.zeros((1, 5)))
    assert result.rewards.shape == (1,) and np.isfinite(result.rewards).all()


@pytest.mark.parametrize(
    ("expert", "learner", "kwargs", "message"),
    [
        (np.full((3, 2), np.nan), np.zeros((3, 2)), {}, "finite"),
        (np.zeros((0, 2)), np.zeros((3, 2)), {}, "n_states >= 1"),
        (np.zeros(4), np.zeros((3, 2)), {}, "n_states >= 1"),
        (np.zeros((3, 2)), np.zeros((3, 2)), {"solver": "sinkhorn"}, "not one of"),
    ],
)
def test_bad_trajectories_are_refused_with_what_was_expected(
    expert: np.ndarray, learner: np.ndarray, kwargs: dict[str, str], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        gw_rewards(expert, learner, **kwargs)  # type: ignore[arg-type]
