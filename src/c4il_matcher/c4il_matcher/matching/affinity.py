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

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.se3 import pairwise_d_r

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
    distances: FloatArray | None = None,
) -> FloatArray:
    """K^v (n1, n2) from node poses (n, 4, 4) and optional structural features (n, f).

    :param distances: ``pairwise_d_r(poses1, poses2, w_rot)`` where the caller has it already.
    """
    d = pairwise_d_r(poses1, poses2, w_rot) if distances is None else distances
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


class FactorisedAffinity:
    """The affinity K in factorised form: never stores the (n1 n2)^2 matrix.

    :param g1: undirected incidence G1 (n1, m1).
    :param g2: undirected incidence G2 (n2, m2).
    :param ke: K^e (m1, m2).
    :param kv: K^v (n1, n2).
    :param mask: (n1, n2) 0/1 allowed assignments, or None: K restricted to them is
        D K D with D = diag(vec(mask)), so ``matmat`` masks its input and its output.
    """

    def __init__(
        self, g1: FloatArray, g2: FloatArray, ke: FloatArray, kv: FloatArray, mask: FloatArray | None = None
    ) -> None:
        n1, m1 = g1.shape
        n2, m2 = g2.shape
        if ke.shape != (m1, m2) or kv.shape != (n1, n2):
            raise ValueError(f"K^e {ke.shape} / K^v {kv.shape} do not fit incidences {g1.shape}, {g2.shape}")
        self.g1, self.g2, self.ke, self.kv = g1, g2, ke, kv
        if mask is not None and mask.shape != (n1, n2):
            raise ValueError(f"mask {mask.shape} does not fit ({n1}, {n2})")
        self.mask = mask
        # the constant blocks of L the product needs
        self._ke_g2t = ke @ g2.T
        self._g1_ke = g1 @ ke
        self._l22 = g1 @ ke @ g2.T + kv
        self._g1t = np.ascontiguousarray(g1.T)
        self._g2t = np.ascontiguousarray(g2.T)

    @classmethod
    def build(
        cls, g1: FloatArray, g2: FloatArray, ke: FloatArray, kv: FloatArray, mask: FloatArray | None = None
    ) -> FactorisedAffinity:
        """The factorised affinity of two graphs with incidences G1, G2 and affinities K^e, K^v."""
        return cls(g1, g2, ke, kv, mask)

    @property
    def shape(self) -> tuple[int, int]:
        """(n1, n2): the shape of an assignment matrix X."""
        return self.g1.shape[0], self.g2.shape[0]

    @property
    def h1(self) -> FloatArray:
        """H1 = [G1, I] (n1, m1 + n1)."""
        return np.hstack([self.g1, np.eye(self.g1.shape[0])])

    @property
    def h2(self) -> FloatArray:
        """H2 = [G2, I] (n2, m2 + n2)."""
        return np.hstack([self.g2, np.eye(self.g2.shape[0])])

    @property
    def l(self) -> FloatArray:  # noqa: E743 (the thesis' name)
        """L (m1 + n1, m2 + n2) of Eq. 3.4."""
        return assemble_l(self.ke, self.kv, self.g1, self.g2)

    def matmat(self, x: FloatArray) -> FloatArray:
        """K vec(X) reshaped to (n1, n2): H1 (L o (H1^T X H2)) H2^T, for X of shape (n1, n2).

        Evaluated block by block, H = [G, I] and L = [[L11, L12], [L21, L22]]:
        H1^T X H2 = [[G1^T X G2, G1^T X], [X G2, X]], and the result is
        G1 (L11 o (G1^T X G2) G2^T + L12 o (G1^T X)) + L21 o (X G2) G2^T + L22 o X,
        with L11 = K^e, L12 = -K^e G2^T, L21 = -G1 K^e, L22 = G1 K^e G2^T + K^v. Six products of
        n x m matrices, no (m + n)^2 intermediates.
        """
        if self.mask is not None:
            x = x * self.mask
        g1t, g2t = self._g1t, self._g2t
        xg = x @ self.g2  # (n1, m2)
        gx = g1t @ x  # (m1, n2)
        inner = (self.ke * (g1t @ xg)) @ g2t - self._ke_g2t * gx  # L11 o . G2^T + L12 o .
        out = self.g1 @ inner - (self._g1_ke * xg) @ g2t + self._l22 * x
        return out if self.mask is None else out * self.mask

    def matmat_h(self, x: FloatArray) -> FloatArray:
        """The same product written literally as H1 (L o (H1^T X H2)) H2^T (a cross-check for tests)."""
        h1, h2 = self.h1, self.h2
        return h1 @ (self.l * (h1.T @ x @ h2)) @ h2.T

    def matvec(self, v: FloatArray) -> FloatArray:
        """K v for a column-major vec v of length n1 n2."""
        n1, n2 = self.shape
        return self.matmat(v.reshape((n1, n2), order="F")).reshape(-1, order="F")

    def dense(self) -> FloatArray:
        """The explicit K = (H2 (x) H1) diag(vec(L)) (H2 (x) H1)^T (n1 n2, n1 n2): tests, benchmarks."""
        h = np.kron(self.h2, self.h1)
        k = (h * self.l.reshape(-1, order="F")[None, :]) @ h.T
        if self.mask is not None:
            d = self.mask.reshape(-1, order="F")
            k = d[:, None] * k * d[None, :]
        return k


class DirectedAffinity:
    """The affinity K of two directed graphs (edges parent joint -> child joint), factorised.

    K[(i,a),(j,b)] = K^e of edges i->j and a->b (the same orientation only), K[(i,a),(i,a)] = K^v_ia.
    With source incidences S (S[i, e] = 1 for e = i->j) and target incidences T:

        K = (S2 (x) S1) diag(vec K^e) (T2 (x) T1)^T + its transpose + diag(vec K^v)
        K vec(X) = vec(S1 (K^e o (T1^T X T2)) S2^T + T1 (K^e o (S1^T X S2)) T2^T + K^v o X)

    The undirected K of Eq. 3.4 (:class:`FactorisedAffinity`, the thesis' setting) also scores an edge
    against the other's reversed: a hip -> thigh link against a thigh -> hip one. On a kinematic
    tree that pairs children with parents, and lets the Perron vector pile up on the hub (the base):
    spectral matching of two Unitree quadrupeds got 0 of 12 leg joints right that way, 12 of 12
    with directed edges.

    :param edges1: (m1, 2) parent, child node indices of graph 1; ``edges2`` likewise.
    :param ke: K^e (m1, m2).
    :param kv: K^v (n1, n2).
    :param mask: (n1, n2) 0/1 allowed assignments, or None (see :class:`FactorisedAffinity`).
    """

    def __init__(
        self,
        edges1: NDArray[np.intp],
        edges2: NDArray[np.intp],
        ke: FloatArray,
        kv: FloatArray,
        mask: FloatArray | None = None,
    ) -> None:
        n1, n2 = kv.shape
        if ke.shape != (len(edges1), len(edges2)):
            raise ValueError(f"K^e {ke.shape} does not fit {len(edges1)} x {len(edges2)} edges")
        if mask is not None and mask.shape != (n1, n2):
            raise ValueError(f"mask {mask.shape} does not fit ({n1}, {n2})")
        self.ke, self.kv, self.mask = ke, kv, mask
        self.edges1, self.edges2 = edges1, edges2
        self.s1, self.t1 = _incidence(n1, edges1, 0), _incidence(n1, edges1, 1)
        self.s2, self.t2 = _incidence(n2, edges2, 0), _incidence(n2, edges2, 1)

    @property
    def shape(self) -> tuple[int, int]:
        """(n1, n2): the shape of an assignment matrix X."""
        n1, n2 = self.kv.shape
        return n1, n2

    def matmat(self, x: FloatArray) -> FloatArray:
        """K vec(X) reshaped to (n1, n2), for X of shape (n1, n2)."""
        if self.mask is not None:
            x = x * self.mask
        out = self.s1 @ (self.ke * (self.t1.T @ x @ self.t2)) @ self.s2.T
        out += self.t1 @ (self.ke * (self.s1.T @ x @ self.s2)) @ self.t2.T
        out += self.kv * x
        return out if self.mask is None else out * self.mask

    def matvec(self, v: FloatArray) -> FloatArray:
        """K v for a column-major vec v of length n1 n2."""
        n1, n2 = self.shape
        return self.matmat(v.reshape((n1, n2), order="F")).reshape(-1, order="F")

    def dense(self) -> FloatArray:
        """The explicit K (n1 n2, n1 n2), entry by entry (tests, benchmarks)."""
        n1 = self.shape[0]
        k = np.diag(self.kv.reshape(-1, order="F")).astype(np.float64)
        for e, (i, j) in enumerate(self.edges1):
            for f, (a, b) in enumerate(self.edges2):
                k[i + n1 * a, j + n1 * b] += self.ke[e, f]
                k[j + n1 * b, i + n1 * a] += self.ke[e, f]
        if self.mask is not None:
            d = self.mask.reshape(-1, order="F")
            k = d[:, None] * k * d[None, :]
        return k


def _incidence(n: int, edges: NDArray[np.intp], end: int) -> FloatArray:
    """(n, m) incidence of one end of each edge: 0 = source (parent), 1 = target (child)."""
    g = np.zeros((n, len(edges)))
    if len(edges):
        g[edges[:, end], np.arange(len(edges))] = 1.0
    return g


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
