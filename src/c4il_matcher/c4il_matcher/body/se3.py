"""The metric on SE(3) of the thesis (Eq. 3.2) and a numerically stable SO(3) logarithm.

    d_R(T1, T2) = ||p1 - p2|| + w_rot * ||Log(R1^T R2)||

Poses are homogeneous 4x4 matrices; every function takes leading batch dimensions (``...``) and
broadcasts them. The rotation angle is computed as ``atan2(sin, cos)`` from the skew and trace
parts of ``R1^T R2``: unlike ``arccos((tr - 1) / 2)`` it keeps full precision near 0 (where arccos
loses half the digits) and near pi.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# Below this angle the Log map uses its Taylor series (theta / sin(theta) -> 1 + theta^2 / 6).
_SMALL_ANGLE = 1e-6
# Within this distance of pi the axis comes from the symmetric part of R (the skew part vanishes).
_NEAR_PI = 1e-3


def _vee_skew(r: FloatArray) -> FloatArray:
    """(R - R^T)^vee for rotation matrices ``r`` of shape (..., 3, 3) -> (..., 3)."""
    return np.stack(
        (r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]),
        axis=-1,
    )


def rotation_angle(r: ArrayLike) -> FloatArray:
    """Rotation angle ||Log(R)|| in [0, pi] of rotation matrices of shape (..., 3, 3) -> (...)."""
    r = np.asarray(r, dtype=np.float64)
    cos = 0.5 * (r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2] - 1.0)
    sin = 0.5 * np.linalg.norm(_vee_skew(r), axis=-1)
    return np.arctan2(sin, cos)


def relative_angle(r1: ArrayLike, r2: ArrayLike) -> FloatArray:
    """||Log(R1^T R2)|| for rotation matrices of shape (..., 3, 3) -> (...), in [0, pi]."""
    r1 = np.asarray(r1, dtype=np.float64)
    r2 = np.asarray(r2, dtype=np.float64)
    return rotation_angle(np.swapaxes(r1, -1, -2) @ r2)


def log_so3(r: ArrayLike) -> FloatArray:
    """The SO(3) logarithm as a rotation vector (axis * angle): (..., 3, 3) -> (..., 3).

    Three regimes, so that every angle in [0, pi] keeps full precision:
    near 0 the series theta / (2 sin theta) ~ 1/2 + theta^2 / 12; in the middle the closed form;
    near pi the axis from the symmetric part (R + R^T) / 2 - cos(theta) I = (1 - cos theta) a a^T,
    with its sign taken from the (small but reliable) skew part.
    """
    r = np.asarray(r, dtype=np.float64)
    batch = r.shape[:-2]
    flat = r.reshape(-1, 3, 3)
    skew = _vee_skew(flat)
    cos = 0.5 * (np.trace(flat, axis1=-2, axis2=-1) - 1.0)
    sin = 0.5 * np.linalg.norm(skew, axis=-1)
    theta = np.arctan2(sin, cos)
    out = np.empty((flat.shape[0], 3))

    small = theta < _SMALL_ANGLE
    out[small] = skew[small] * (0.5 + theta[small] ** 2 / 12.0)[:, None]

    near_pi = theta > np.pi - _NEAR_PI
    middle = ~small & ~near_pi
    out[middle] = skew[middle] * (theta[middle] / (2.0 * sin[middle]))[:, None]

    if np.any(near_pi):
        sym = 0.5 * (flat[near_pi] + np.swapaxes(flat[near_pi], -1, -2))
        c = cos[near_pi]
        aat = (sym - c[:, None, None] * np.eye(3)) / (1.0 - c)[:, None, None]
        # The column with the largest diagonal entry is the best-conditioned multiple of the axis.
        k = np.argmax(np.diagonal(aat, axis1=-2, axis2=-1), axis=-1)
        axis = aat[np.arange(aat.shape[0]), :, k]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.sign(np.einsum("bi,bi->b", axis, skew[near_pi]))
        sign[sign == 0] = 1.0  # exactly pi: both signs are the same rotation
        out[near_pi] = axis * (sign * theta[near_pi])[:, None]
    return out.reshape((*batch, 3))


def exp_so3(omega: ArrayLike) -> FloatArray:
    """Rotation matrices from rotation vectors (Rodrigues): (..., 3) -> (..., 3, 3)."""
    omega = np.asarray(omega, dtype=np.float64)
    theta = np.linalg.norm(omega, axis=-1)
    k = np.zeros((*omega.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2] = -omega[..., 2], omega[..., 1]
    k[..., 1, 0], k[..., 1, 2] = omega[..., 2], -omega[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -omega[..., 1], omega[..., 0]
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)


def d_r(t1: ArrayLike, t2: ArrayLike, w_rot: float = 1.0) -> FloatArray:
    """The SE(3) distance of Eq. 3.2 between poses of shape (..., 4, 4) -> (...).

    :param t1: homogeneous poses, shape (..., 4, 4).
    :param t2: homogeneous poses, broadcastable against ``t1``.
    :param w_rot: weight of the rotation term in metres per radian (0: positions only).
    """
    t1 = np.asarray(t1, dtype=np.float64)
    t2 = np.asarray(t2, dtype=np.float64)
    dist = np.linalg.norm(t1[..., :3, 3] - t2[..., :3, 3], axis=-1)
    if w_rot != 0.0:
        dist = dist + w_rot * relative_angle(t1[..., :3, :3], t2[..., :3, :3])
    return dist


def pairwise_d_r(t1: ArrayLike, t2: ArrayLike, w_rot: float = 1.0) -> FloatArray:
    """All-pairs distance matrix: poses (n1, 4, 4) and (n2, 4, 4) -> (n1, n2).

    :func:`d_r` for every pair, with the rotation angle of R1^T R2 read from its trace and its skew
    part written out as sums of products of (n1, n2) outer products: n1 n2 stacked 3 x 3 matrix
    products take about 1.5 times as long, and elementwise arithmetic rounds the same on every CPU.
    """
    t1 = np.asarray(t1, dtype=np.float64)
    t2 = np.asarray(t2, dtype=np.float64)
    diff = t1[:, None, :3, 3] - t2[None, :, :3, 3]
    dist = np.sqrt((diff * diff).sum(axis=-1))
    if w_rot == 0.0:
        return dist
    r1 = [[t1[:, k, j][:, None] for j in range(3)] for k in range(3)]  # R1[k][j]: (n1, 1)
    r2 = [[t2[:, k, j][None, :] for j in range(3)] for k in range(3)]  # R2[k][j]: (1, n2)
    # (R1^T R2)_jl = sum_k R1_kj R2_kl: its trace and the three components of its skew part.
    trace = sum(r1[k][j] * r2[k][j] for k in range(3) for j in range(3))
    sx = sum(r1[k][2] * r2[k][1] - r1[k][1] * r2[k][2] for k in range(3))
    sy = sum(r1[k][0] * r2[k][2] - r1[k][2] * r2[k][0] for k in range(3))
    sz = sum(r1[k][1] * r2[k][0] - r1[k][0] * r2[k][1] for k in range(3))
    cos = 0.5 * (np.asarray(trace) - 1.0)
    sin = 0.5 * np.sqrt(sx * sx + sy * sy + sz * sz)
    return np.asarray(dist + w_rot * np.arctan2(sin, cos), dtype=np.float64)
