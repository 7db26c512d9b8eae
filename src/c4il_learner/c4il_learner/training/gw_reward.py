"""GWIL's reward: the Gromov-Wasserstein coupling between an expert's and a learner's trajectory.

ROS-free (numpy, scipy and POT). The baseline of the ``gw`` and ``gw_combined`` reward modes:
Fickinger, Cohen, Russell and Amos, "Cross-Domain Imitation Learning via Optimal Transport"
(GWIL, ICLR 2022). Neither trajectory is mapped into the other's space; each is compared only with
itself, so the two bodies need no correspondence at all. Written from the paper's definitions
(the GW distance between the two agents' occupancy measures, and the pseudo-reward it builds from
the optimal coupling); the paper's measures may pair states with actions, here each trajectory's
states stand for them (one learner state per step, the state the step reached):

- Each trajectory is a uniform distribution over its states, mu = sum_i p_i delta(x_i) with
  p_i = 1/n for the expert's states x_1..x_n, nu = sum_j q_j delta(y_j), q_j = 1/m for the
  learner's states y_1..y_m.
- Each has its own distance, d_X on the expert's state space and d_Y on the learner's. Here both are
  Euclidean, each divided by its largest value within its own trajectory (so that the two spaces'
  units and sizes do not matter):
  C1[i, i'] = d_X(x_i, x_i') / max d_X,  C2[j, j'] = d_Y(y_j, y_j') / max d_Y.
- The Gromov-Wasserstein distance and its optimal coupling pi*:

      GW(mu, nu) = min over couplings pi in Pi(p, q) of
                   sum_{i, i', j, j'} |C1[i, i'] - C2[j, j']|^2 pi[i, j] pi[i', j']

- The pseudo-reward of learner state y_j, the share of GW that state j carries:

      r(y_j) = -(1 / q_j) sum_i pi*[i, j] sum_{i', j'} |C1[i, i'] - C2[j, j']|^2 pi*[i', j']

  so that sum_j q_j r(y_j) = -GW. With C1, C2 in [0, 1] each reward lies in [-1, 0]; 0 (its
  maximum) for every state when the two trajectories are equal up to an isometry.

The coupling is POT's: ``exact`` (the default) is ``ot.gromov.gromov_wasserstein``, conditional
gradient with exact transport steps; ``entropic`` is ``ot.gromov.entropic_gromov_wasserstein``
(epsilon-regularised, blurrier: it does not reach GW = 0 for isometric trajectories).
``[L (x) pi]`` above is POT's ``tensor_product`` of ``init_matrix``'s square-loss terms.

Cost. The exact solver on 1,000 x 1,000 states takes seconds; ``max_states`` (default 200) keeps
each trajectory to at most that many evenly spaced states, and every learner state takes the reward
of the kept state of its stretch (about 10 ms per coupling here; 0 keeps every state, as GWIL does).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.distance import cdist

FloatArray = NDArray[np.float64]

GW_SOLVERS: Final[tuple[str, ...]] = ("exact", "entropic")
DEFAULT_MAX_STATES: Final = 200
DEFAULT_EPSILON: Final = 5e-3


def normalised_distances(states: ArrayLike) -> FloatArray:
    """Euclidean distances between every two states of one trajectory, divided by the largest
    (a trajectory whose states all coincide gives zeros).

    :param states: (n_states, state_dim), finite.
    :raises ValueError: not a finite 2-D array with at least one state.
    """
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"a trajectory is an array (n_states >= 1, state_dim); got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError("a trajectory's states must be finite; got NaN or infinity")
    d = cdist(x, x)
    top = float(d.max())
    return d / top if top > 0 else d


def _kept(n: int, max_states: int) -> NDArray[np.intp]:
    """Indices of at most ``max_states`` evenly spaced states of ``n`` (all when max_states is 0)."""
    if max_states <= 0 or n <= max_states:
        return np.arange(n, dtype=np.intp)
    return np.unique(np.round(np.linspace(0, n - 1, max_states)).astype(np.intp))


@dataclass(frozen=True)
class GWResult:
    """GWIL's reward for one learner trajectory.

    :param rewards: r(y_j) of each learner state, shape (m,), in [-1, 0].
    :param distance: GW(mu, nu) of the (kept) states, >= 0.
    :param coupling: pi*, shape (n_kept, m_kept).
    :param seconds: wall time of the coupling and the rewards.
    """

    rewards: FloatArray
    distance: float
    coupling: FloatArray
    seconds: float


def gw_rewards(
    expert_states: ArrayLike,
    learner_states: ArrayLike,
    *,
    solver: str = "exact",
    max_states: int = DEFAULT_MAX_STATES,
    epsilon: float = DEFAULT_EPSILON,
) -> GWResult:
    """The pseudo-reward of every learner state against one expert trajectory (module docstring).

    :param expert_states: (n, d_X) expert states, in order.
    :param learner_states: (m, d_Y) learner states, in order.
    :param solver: ``exact`` or ``entropic``.
    :param max_states: most states of each trajectory the coupling uses (0: all).
    :param epsilon: the entropic solver's regularisation (ignored by ``exact``).
    :raises ValueError: an unknown solver, or a trajectory that is empty or not finite.
    """
    import ot

    if solver not in GW_SOLVERS:
        raise ValueError(f"GW solver {solver!r} is not one of {list(GW_SOLVERS)}")
    started = time.perf_counter()
    x = np.asarray(expert_states, dtype=np.float64)
    y = np.asarray(learner_states, dtype=np.float64)
    for name, a in (("expert", x), ("learner", y)):
        if a.ndim != 2 or a.shape[0] < 1:
            raise ValueError(f"the {name} trajectory must be (n_states >= 1, state_dim); got shape {a.shape}")
    keep_x, keep_y = _kept(len(x), max_states), _kept(len(y), max_states)
    c1, c2 = normalised_distances(x[keep_x]), normalised_distances(y[keep_y])
    p, q = ot.unif(len(keep_x)), ot.unif(len(keep_y))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # POT warns when Sinkhorn stops at its iteration limit
        if solver == "exact":
            pi = ot.gromov.gromov_wasserstein(c1, c2, p, q, loss_fun="square_loss")
        else:
            pi = ot.gromov.entropic_gromov_wasserstein(c1, c2, p, q, loss_fun="square_loss", epsilon=epsilon)
    pi = np.asarray(pi, dtype=np.float64)
    const_c, h_c1, h_c2 = ot.gromov.init_matrix(c1, c2, p, q, loss_fun="square_loss")
    cost = np.asarray(ot.gromov.tensor_product(const_c, h_c1, h_c2, pi), dtype=np.float64)
    # r_j = -(1/q_j) sum_i pi_ij [L (x) pi]_ij; rounding can leave tiny positive values.
    kept_rewards = np.minimum(-(cost * pi).sum(axis=0) / q, 0.0)
    # Each learner state takes the reward of the kept state of its stretch.
    owner = np.searchsorted(keep_y, np.arange(len(y)), side="right") - 1
    rewards = kept_rewards[np.clip(owner, 0, len(keep_y) - 1)]
    distance = max(float((cost * pi).sum()), 0.0)
    return GWResult(rewards, distance, pi, time.perf_counter() - started)
