"""Affinities of the Lawler QAP and the factorised product (thesis Eq. 3.4, 3.5; METHOD.md section 3).

    K^e_ij = exp(-(l_e1(i) - l_e2(j))^2 / sigma_e)                         (m1, m2)
    K^v_kl = exp(-d_R(T1_k, T2_l)^2 / sigma_v) * exp(-||s1_k - s2_l||^2 / sigma_s)   (n1, n2)
    L      = [[K^e, -K^e G2^T], [-G1 K^e, G1 K^e G2^T + K^v]]             (m1+n1, m2+n2)
    K      = (H2 (x) H1) diag(vec(L)) (H2 (x) H1)^T,   H_i = [G_i, I]       (n1 n2, n1 n2)
    K vec(X) = vec(H1 (L o (H1^T X H2)) H2^T)

vec is column-major throughout (index (i, a) = i + n1 * a), as in Zhou and De la Torre (CVPR 2012).
The structural term (l_s of the thesis: degree and depth by default) is what tells apart joints that
coincide in space at the reference pose, such as a pendulum's slider and hinge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.se3 import pairwise_d_r

FloatArray = NDArray[np.float64]


def edge_affinity(len1: FloatArray, len2: FloatArray, sigma_e: float) -> FloatArray:
    """K^e (m1, m2) from edge lengths (m1,) and (m2,)."""
    diff = np.asarray(len1, dtype=np.float64)[:, None] - np.asarray(len2, dtype=np.float64)[None, :]
    return np.exp(-(diff**2) / sigma_e)


def node_affinity(
    poses1: FloatArray,
    poses2: FloatArray,
    sigma_v: float,
    w_rot: float = 1.0,
    features1: FloatArray | None = None,
    features2: FloatArray | None = None,
    sigma_s: float | None = None,
) -> FloatArray:
    """K^v (n1, n2) from node poses (n, 4, 4) and optional structural features (n, f)."""
    d = pairwise_d_r(poses1, poses2, w_rot)
    kv = np.exp(-(d**2) / sigma_v)
    if sigma_s is not None and features1 is not None and features2 is not None:
        fd = np.sum((features1[:, None, :] - features2[None, :, :]) ** 2, axis=-1)
        kv = kv * np.exp(-fd / sigma_s)
    return kv


def assemble_l(ke: FloatArray, kv: FloatArray, g1: FloatArray, g2: FloatArray) -> FloatArray:
    """L of Eq. 3.4, shape (m1 + n1, m2 + n2).

    From K^e (m1, m2), K^v (n1, n2) and the incidences G1 (n1, m1), G2 (n2, m2).
    """
    ke_g2t = ke @ g2.T
    return np.block([[ke, -ke_g2t], [-g1 @ ke, g1 @ ke_g2t + kv]])


@dataclass(frozen=True)
class FactorisedAffinity:
    """The affinity K in factorised form: never stores the (n1 n2)^2 matrix.

    :param h1: H1 = [G1, I] (n1, m1 + n1).
    :param h2: H2 = [G2, I] (n2, m2 + n2).
    :param l: L (m1 + n1, m2 + n2).
    """

    h1: FloatArray
    h2: FloatArray
    l: FloatArray  # noqa: E741 (the thesis' name)

    @classmethod
    def build(cls, g1: FloatArray, g2: FloatArray, ke: FloatArray, kv: FloatArray) -> FactorisedAffinity:
        n1, n2 = g1.shape[0], g2.shape[0]
        h1 = np.hstack([g1, np.eye(n1)])
        h2 = np.hstack([g2, np.eye(n2)])
        return cls(h1=h1, h2=h2, l=assemble_l(ke, kv, g1, g2))

    @property
    def shape(self) -> tuple[int, int]:
        """(n1, n2): the shape of an assignment matrix X."""
        return self.h1.shape[0], self.h2.shape[0]

    def matmat(self, x: FloatArray) -> FloatArray:
        """K vec(X) reshaped to (n1, n2): H1 (L o (H1^T X H2)) H2^T, for X of shape (n1, n2)."""
        return self.h1 @ (self.l * (self.h1.T @ x @ self.h2)) @ self.h2.T

    def matvec(self, v: FloatArray) -> FloatArray:
        """K v for a column-major vec v of length n1 n2."""
        n1, n2 = self.shape
        return self.matmat(v.reshape((n1, n2), order="F")).reshape(-1, order="F")

    def dense(self) -> FloatArray:
        """The explicit K = (H2 (x) H1) diag(vec(L)) (H2 (x) H1)^T (n1 n2, n1 n2): tests, benchmarks."""
        h = np.kron(self.h2, self.h1)
        return (h * self.l.reshape(-1, order="F")[None, :]) @ h.T


def dense_affinity(
    edges1: NDArray[np.intp], edges2: NDArray[np.intp], ke: FloatArray, kv: FloatArray
) -> FloatArray:
    """The familiar pairwise affinity built entry by entry, (n1 n2, n1 n2).

    K[(i,a),(i,a)] = K^v_ia; K[(i,a),(j,b)] = K^e of edges (i,j) in G1 and (a,b) in G2, in either
    orientation; 0 otherwise. Index (i, a) = i + n1 * a. Independent of the factorisation, so the
    tests can check one against the other.
    """
    n1, n2 = kv.shape
    k = np.zeros((n1 * n2, n1 * n2))
    for i in range(n1):
        for a in range(n2):
            k[i + n1 * a, i + n1 * a] = kv[i, a]
    for e, (i, j) in enumerate(edges1):
        for f, (a, b) in enumerate(edges2):
            w = ke[e, f]
            for (u, v), (s, t) in (((i, j), (a, b)), ((i, j), (b, a))):
                k[u + n1 * s, v + n1 * t] = w
                k[v + n1 * t, u + n1 * s] = w
    return k
