"""The tie rule: how the correspondence chooses between equally good pairs, the same on every machine.

Symmetric bodies give equal scores: a humanoid's left and right legs against a dolphin's one tail,
a quadruped's left and right legs against another's, the ant's four legs against the cheetah's
two. In exact arithmetic the choices tie; in floating point the last bits of forward kinematics,
``exp`` and BLAS decide, and those differ between CPUs (an AVX-512 machine and an AVX2 one paired
the human's arms with the dolphin differently). So ties are decided by a stated rule instead:

1. **Scores are compared at a tolerance.** Before any decision they are rounded: to a grid of
   2^-24 (about 6e-8) of the largest for the Hungarian step (:func:`assignment_key`), to 24
   significant bits for a node's best partner (:func:`best_index`, which must still tell 1e-20
   from 1e-22). Rounding works on the binary exponent and mantissa (``frexp``/``ldexp``), so it is
   exact and the same on every machine. The noise it absorbs: about 1e-16 between CPUs, and at most
   6e-10 of the largest score when both reference poses move by 1e-12 rad (talos against
   talos_reduced under thesis/spectral, which converges slowly; below 1e-10 for every other preset,
   solver and vendored pair): a hundredth of a grid step, so it almost never straddles a grid
   line. Differences below the step do not matter to the reward: they are differences of 1e-7 in
   an affinity.
2. **Among equal scores, node order decides.** The preferred pairs are those whose places in the
   two graphs' node orders agree: :func:`order_preference` is 0 where learner node i and expert
   node a sit at the same fraction of their graphs' orders and grows with the square of the
   difference. Squared, so that of two crossed pairs the uncrossed ones always win: with left
   before right in both descriptions, left pairs with left. The Hungarian step maximises the
   rounded total first and the preference only after it (the preference of a whole assignment is
   worth less than one grid step); a node's best partner is the preferred one of those rounding to
   the best score.
3. **Solvers that amplify asymmetry see the same preference as a bias.** IPFP's inner assignments
   follow rules 1 and 2. RRWM's reweighting jumps and the conditional gradient of the
   Gromov-Wasserstein solvers leave a symmetric start along whatever asymmetry there is; they see
   :data:`SOLVER_BIAS` times the preference, far above the noise and far below any difference of
   shape, so the direction they leave along is node order's too.

Why node order for a true symmetry: where the geometry cannot tell two limbs apart, either choice
gives the learner the same reward up to that symmetry of its own body, so any fixed choice teaches
the same skill. What the reward needs is that the choice is fixed: the same on every machine and
every run, so an experiment repeats. Node order is the description's own (URDFs list limbs in a
consistent order, left before right, front before back), so it is one a user can read and change.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Bits a score keeps before decisions: scores closer than about 2^-TIE_BITS (of the largest, for
#: the Hungarian step; of themselves, for a best partner) are equal.
TIE_BITS = 24
#: Weight of the order preference as a bias inside solvers that amplify asymmetries (rrwm, fgw,
#: srfgw), relative to the scale of what it is added to.
SOLVER_BIAS = 1e-6


def order_preference(n1: int, n2: int) -> FloatArray:
    """(n1, n2) in [0, 1]: (i / (n1 - 1) - a / (n2 - 1))^2, how far apart learner node i and expert
    node a sit in their graphs' node orders (0: the same place). Lower is preferred."""
    u = np.arange(n1, dtype=np.float64) / max(n1 - 1, 1)
    v = np.arange(n2, dtype=np.float64) / max(n2 - 1, 1)
    return (u[:, None] - v[None, :]) ** 2


def rounded(values: FloatArray) -> FloatArray:
    """``values`` rounded to :data:`TIE_BITS` significant bits (exact, machine-independent)."""
    mantissa, exponent = np.frexp(np.asarray(values, dtype=np.float64))
    return np.ldexp(np.round(np.ldexp(mantissa, TIE_BITS)), exponent - TIE_BITS)


def assignment_key(scores: FloatArray) -> FloatArray:
    """What the Hungarian step maximises, from (n1, n2) ``scores`` of any scale.

    The scores on a grid of 2^-TIE_BITS of the largest |score| (rounded up to a power of two, so
    the scaling is exact), in grid steps, less the order preference divided by min(n1, n2) + 1. A
    whole assignment's preference is then worth less than one grid step: it decides only between
    assignments whose rounded totals are equal.
    """
    s = np.asarray(scores, dtype=np.float64)
    _, top = np.frexp(float(np.abs(s).max(initial=0.0)) or 1.0)
    steps = np.round(np.ldexp(s, TIE_BITS - int(top)))
    return steps - order_preference(*s.shape) / (min(s.shape) + 1)


def best_index(values: FloatArray, preference: FloatArray) -> int:
    """Index of the largest of ``values`` at :data:`TIE_BITS` significant bits; of equal ones, the
    one with the lowest ``preference`` (then the first)."""
    return int(best_indices(np.atleast_2d(values), np.atleast_2d(preference))[0])


def best_indices(scores: FloatArray, preference: FloatArray) -> NDArray[np.intp]:
    """:func:`best_index` of each row of (k, n) ``scores``, with the (k, n) ``preference``."""
    r = rounded(scores)
    equal_best = r == r.max(axis=1, keepdims=True)
    return np.argmin(np.where(equal_best, preference, np.inf), axis=1).astype(np.intp)


def strictly_better(new: float, old: float) -> bool:
    """``new`` beats ``old`` at :data:`TIE_BITS` significant bits (so of two equal, the first stays)."""
    r = rounded(np.array([new, old], dtype=np.float64))
    return bool(r[0] > r[1])
