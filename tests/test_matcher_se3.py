"""The SE(3) metric d_R (Eq. 3.2) and the SO(3) Log map: metric properties and stability near 0 and pi."""

from __future__ import annotations

import numpy as np
import pytest

from c4il_matcher.body.se3 import d_r, exp_so3, log_so3, pairwise_d_r, relative_angle, rotation_angle


def _random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    t = np.tile(np.eye(4), (n, 1, 1))
    t[:, :3, :3] = exp_so3(rng.normal(size=(n, 3)) * 2.0)
    t[:, :3, 3] = rng.normal(size=(n, 3))
    return t


def test_d_r_is_zero_on_identical_poses_and_positive_otherwise() -> None:
    rng = np.random.default_rng(0)
    t = _random_poses(rng, 20)
    assert np.allclose(d_r(t, t), 0.0, atol=1e-7)
    other = _random_poses(rng, 20)
    assert np.all(d_r(t, other) > 0)


def test_d_r_symmetry_and_triangle_inequality_on_random_poses() -> None:
    rng = np.random.default_rng(1)
    a, b, c = (_random_poses(rng, 500) for _ in range(3))
    for w in (0.0, 1.0, 2.5):
        ab, ba = d_r(a, b, w), d_r(b, a, w)
        assert np.allclose(ab, ba, atol=1e-12)
        assert np.all(d_r(a, c, w) <= ab + d_r(b, c, w) + 1e-9)


def test_d_r_splits_into_position_and_weighted_angle() -> None:
    t1, t2 = np.eye(4), np.eye(4)
    t2[:3, :3] = exp_so3([0.0, 0.0, 0.7])
    t2[:3, 3] = [3.0, 4.0, 0.0]
    assert d_r(t1, t2, 0.0) == pytest.approx(5.0)
    assert d_r(t1, t2, 2.0) == pytest.approx(5.0 + 2.0 * 0.7)


@pytest.mark.parametrize(
    "angle", [0.0, 1e-12, 1e-9, 1e-7, 1e-4, 0.5, 2.0, np.pi - 1e-3, np.pi - 1e-6, np.pi - 1e-9, np.pi]
)
def test_angle_and_log_are_accurate_near_zero_and_pi(angle: float) -> None:
    rng = np.random.default_rng(2)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    r = exp_so3(axis * angle)
    assert rotation_angle(r) == pytest.approx(angle, rel=1e-7, abs=1e-12)
    omega = log_so3(r)
    assert np.linalg.norm(omega) == pytest.approx(angle, rel=1e-7, abs=1e-12)
    # Log inverts Exp (up to the sign ambiguity at exactly pi, where both signs are the same rotation).
    assert np.allclose(exp_so3(omega), r, atol=1e-9)
    if 0 < angle < np.pi - 1e-6:
        assert np.allclose(omega, axis * angle, rtol=1e-6, atol=1e-12)


def test_arccos_would_lose_small_angles_but_atan2_does_not() -> None:
    r = exp_so3([1e-9, 0.0, 0.0])
    naive = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
    assert naive == 0.0  # the trace alone cannot see 1e-9 rad
    assert rotation_angle(r) == pytest.approx(1e-9, rel=1e-6)


def test_batched_shapes_and_pairwise_matrix() -> None:
    rng = np.random.default_rng(3)
    a = _random_poses(rng, 6).reshape(2, 3, 4, 4)
    b = _random_poses(rng, 6).reshape(2, 3, 4, 4)
    assert d_r(a, b).shape == (2, 3)
    assert relative_angle(a[..., :3, :3], b[..., :3, :3]).shape == (2, 3)
    assert log_so3(a[..., :3, :3]).shape == (2, 3, 3)
    m = pairwise_d_r(a[0], b[1])
    assert m.shape == (3, 3)
    assert m[1, 2] == pytest.approx(float(d_r(a[0, 1], b[1, 2])))


@pytest.mark.parametrize("w_rot", [0.0, 1.0, 0.3])
def test_pairwise_d_r_is_d_r_of_every_pair_near_zero_and_pi_too(w_rot: float) -> None:
    rng = np.random.default_rng(4)
    a = _random_poses(rng, 7)
    b = np.concatenate([_random_poses(rng, 5), a[:2], a[2:4]])
    b[7:, :3, :3] = a[2:4, :3, :3] @ exp_so3([[np.pi - 1e-7, 0.0, 0.0], [0.0, 1e-9, 0.0]])  # near pi, near 0
    m = pairwise_d_r(a, b, w_rot)
    assert m.shape == (7, 9)
    assert np.allclose(m, d_r(a[:, None], b[None, :], w_rot), rtol=0.0, atol=1e-12)
    assert np.all(m[[0, 1], [5, 6]] == 0.0)  # a pose against itself: exactly zero
    if w_rot:
        assert m[2, 7] == pytest.approx(
            w_rot * (np.pi - 1e-7) + float(np.linalg.norm(a[2, :3, 3] - b[7, :3, 3]))
        )
    assert pairwise_d_r(a[:0], b, w_rot).shape == (0, 9)
