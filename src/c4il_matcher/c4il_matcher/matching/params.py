"""The parameters of the correspondence and of the reward (:class:`MatchParams`), validated.

Their defaults are the ``body`` preset (:mod:`c4il_matcher.matching.presets`); ``axes_rotation`` reads the
``*_axes`` parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.kinematics import Configuration
from c4il_matcher.errors import ParameterError
from c4il_matcher.matching.solvers import SOLVERS

FloatArray = NDArray[np.float64]

#: Fraction of the typical link length used as the affinity length scale (see :class:`MatchParams`).
SIGMA_LENGTH_FRACTION = 0.5

#: Node rules, rotation modes.
GRAPH_RULES = ("joint", "body")
ROTATION_MODES = ("absolute", "relative")
#: How the motion reward's terms make r (``MatchParams.combine``): weighted mean or geometric mean.
COMBINE_RULES = ("sum", "product")
#: The shape of each term's kernel (``MatchParams.kernel``): exp(-e / tau), or max(0, 1 - e / tau).
KERNELS = ("exp", "linear")
#: The frame the base's velocity is compared in (``MatchParams.base_velocity_frame``).
VELOCITY_FRAMES = ("heading", "world")
_AXES = {"x": 0, "y": 1, "z": 2}
#: The ``*_axes`` value that finds the body's own frame instead of naming the file's axes.
FOUND_AXES = "found"


@dataclass(frozen=True)
class MatchParams:
    """Parameters of the correspondence and of the reward. The defaults are the ``body`` preset
    (:mod:`c4il_matcher.matching.presets`); the thesis' setting is the ``thesis`` preset.

    :param graph: node rule of both graphs, ``body`` (a node per bend and end point, helper frames
        dropped, co-located joints merged) or ``joint`` (the thesis' node per frame); see
        :mod:`c4il_matcher.body.graph`.
    :param w_rot: weight of the rotation term of d_R, length per radian (thesis: 1 m/rad; under
        ``scale_by_reach`` the length is the robot's reach; 0 = positions only).
    :param rotation: ``relative`` compares each node's rotation away from its reference posture,
        R(q) R(q_ref)^T (conventions of joint frames cancel); ``absolute`` compares the frames
        themselves (the thesis).
    :param type_mask: pair nodes of the same kind only (root with root, joint with joint, end point
        with end point) while the other graph has a node of that kind.
    :param directed_edges: edges run parent -> child: the K of the K-based solvers scores an edge
        only against edges of the same orientation
        (:class:`~c4il_matcher.matching.affinity.DirectedAffinity`);
        False: Eq. 3.4's undirected K, as in the thesis (and its preset).
    :param sigma_e: edge-affinity width of K^e, in m^2 (length^2 when ``scale_by_reach``). None: chosen
        from the robots' scale as ``(0.5 * l)^2``, l the mean non-zero edge length of both graphs at
        the reference pose. A length mismatch of half a typical link then weighs e^-1, so affinities
        grade smoothly over the robot's own scale. The thesis' reference code used 0.001 (a 3 cm scale):
        for 0.6 m pendulum links that makes every affinity nearly 0 or 1.
    :param sigma_v: node-affinity width of K^v, same unit and same default rule as ``sigma_e``
        (a node half a link away, or 0.5 rad off with ``w_rot`` 1, weighs e^-1 at 0.6 m links).
    :param sigma_s: width of the structural term of K^v on (degree, depth); a difference of one
        in either weighs exp(-1 / sigma_s). None disables the structural term.
    :param tau: reward temperature, r = exp(-d_C / tau) (thesis: 1).
    :param normalise: divide d_C by the number of pairs (a mean, so r does not vanish with size).
    :param base_offset: (x, y, z) added to every expert position: where the expert's base sits in
        the learner's base frame (both for matching and reward; in units of reach when
        ``scale_by_reach``).
    :param scale_by_reach: divide each robot's positions by its reach (largest node distance from
        its root at the reference pose), so robots of different size compare by shape.
    :param from_root: measure positions from each robot's root node (where a description puts its
        base frame, at the feet or at the pelvis, is a convention too); False: from the base frame
        as the description has it (the thesis).
    :param learner_axes: ``"found"`` (the default): the body's own forward, left and up, found from
        its limbs in the reference pose (:mod:`c4il_matcher.body.body_frame`), whatever axes its
        description gives its base. Or the learner's forward and up axes in its base frame named by
        hand, as ``"x,z"`` (REP 103; the thesis preset), ``"-y,z"``, ``"x,y"`` ...: its poses are
        turned so that these become x and z.
    :param expert_axes: the same for the expert.
    :param learner_reference: reference configuration of the learner (Mapping or array); None = zeros.
    :param expert_reference: reference configuration of the expert; None = zeros.
    :param expert_held: expert joints held at their reference value in every comparison: motion the
        learner's joint states cannot show, such as HalfCheetah's ``rootx``, its unbounded forward
        travel (an ant's travel is its free base, not a joint); empty: none.
    :param solver: name of the matching solver (see :data:`c4il_matcher.matching.solvers.SOLVERS`).
    :param fgw_alpha: weight of the structure term (intra-graph path lengths) of the ``fgw`` and
        ``srfgw`` solvers against their node costs, in [0, 1].
    :param shape_weight: weight, in the fgw node cost, of how differently two nodes sit in their
        trees (subtree size and height below, as fractions of the graph's): a head (a short
        branch) then does not take the place of a shoulder (the root of an arm) beside it.
    :param chain_order_weight: weight, in the fgw node cost, of chain order where both robots are
        fixed-base serial chains (arms): how many joints from the base two nodes sit, the difference
        as a fraction of the longer chain. A path's tree distances read the same from either end and
        a zero pose may be folded, so without it a wrist can take an elbow's place.
    :param max_iter: most solver iterations.
    :param tol: solver convergence tolerance.
    :param separate_base: compare the base base to base: a planar base's slides and hinge are held
        out of both graphs (:meth:`~c4il_matcher.body.graph.EmbodimentGraph.without_base`), so they are
        never paired with a limb, and poses are seen from each robot's torso. False: the base's
        joints are graph nodes like any other (``body`` and ``thesis``).
    :param w_pose: weight of the pose term (today's d over the matched pairs, scale ``tau``) in the
        reward r = sum_k w_k exp(-e_k / tau_k) / sum_k w_k (:mod:`c4il_matcher.reward.motion`). Every
        weight lies in [0, 1]; with the motion weights at 0, r is the pose reward exactly.
    :param w_base_velocity: weight of the base's velocity in its heading frame (forward, sideways,
        up, yaw rate), in Froude units (velocities over sqrt(g * reach)).
    :param base_velocity_frame: where that velocity is seen from. ``heading``: the base's own
        heading frame, which turns with a free base's yaw. ``world``: the world's axes, so a free
        base pays for travel along the expert's line whichever way its torso faces. A body with no
        front of its own (the ant: four legs 90 degrees apart) runs diagonally to the x axis its
        description gives it, and its heading frame reads a third of that speed as sideways; it
        also turns, at no cost in its own frame. The two frames agree for a planar or fixed base.
    :param w_base_pose: weight of the base's height above its rest height (in units of reach) and
        of its tilt (its up axis in the heading frame).
    :param w_end: weight of the matched end points relative to the base, in the heading frame.
    :param w_node_velocity: weight of the matched nodes' velocities relative to the base (Froude).
    :param w_heading: weight of where the base faces in the world (cos and sin of its yaw): a free
        base that turns off the expert's line of travel pays for it. 0 leaves every other reward
        as it was, to the last bit.
    :param tau_base_velocity: scale of the base velocity term (Froude units).
    :param tau_base_pose: scale of the height and tilt term.
    :param tau_end: scale of the end point term (units of reach).
    :param tau_node_velocity: scale of the node velocity term (Froude units).
    :param tau_heading: scale of the heading term: the distance between the two (cos yaw, sin yaw),
        2 sin(|yaw difference| / 2) (0.5 is about 29 degrees off).
    :param gravity: g of the Froude units, m/s^2.
    :param combine: how the weighted terms make r. ``sum``: DeepMimic's weighted mean of the
        kernels, sum_k w_k exp(-e_k / tau_k) / sum_k w_k. ``product``: their weighted geometric
        mean, exp(-sum_k w_k e_k / tau_k / sum_k w_k). Both give r = 1 where every e_k = 0 and the
        same r when one term is weighted; under ``product`` a term far from its target still moves r
        by the same factor per unit of error (log r is linear in each e_k), where a sum's kernel has
        gone flat.
    :param kernel: the shape of each term's kernel under ``combine="sum"``. ``exp``: DeepMimic's
        exp(-e_k / tau_k). ``linear``: max(0, 1 - e_k / tau_k), which pays the same for each unit of
        error from tau_k (nothing) down to 0 (one), as Gymnasium's locomotion rewards pay forward
        speed: set tau_k to the error range that should pay (``tau_base_velocity`` the scaled
        expert speed, in Froude units, makes a walker that stands earn nothing for speed).
    """

    graph: str = "body"
    w_rot: float = 0.1
    rotation: str = "relative"
    type_mask: bool = True
    directed_edges: bool = True
    sigma_e: float | None = None
    sigma_v: float | None = None
    sigma_s: float | None = None
    tau: float = 0.5
    normalise: bool = True
    base_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale_by_reach: bool = True
    from_root: bool = True
    learner_axes: str = "found"
    expert_axes: str = "found"
    learner_reference: Configuration | None = None
    expert_reference: Configuration | None = None
    expert_held: tuple[str, ...] = ()
    solver: str = "srfgw"
    fgw_alpha: float = 0.85
    shape_weight: float = 0.3
    chain_order_weight: float = 5.0
    max_iter: int = 1000
    tol: float = 1e-8
    separate_base: bool = False
    w_pose: float = 1.0
    w_base_velocity: float = 0.0
    w_base_pose: float = 0.0
    w_end: float = 0.0
    w_node_velocity: float = 0.0
    w_heading: float = 0.0
    tau_base_velocity: float = 0.25
    tau_base_pose: float = 0.25
    tau_end: float = 0.25
    tau_node_velocity: float = 0.5
    tau_heading: float = 0.5
    gravity: float = 9.81
    combine: str = "sum"
    kernel: str = "exp"
    base_velocity_frame: str = "heading"

    @property
    def term_weights(self) -> dict[str, float]:
        """The reward's terms (:data:`~c4il_matcher.reward.motion.MOTION_TERMS` order) and their weights."""
        return {
            "pose": self.w_pose,
            "base_velocity": self.w_base_velocity,
            "base_pose": self.w_base_pose,
            "end": self.w_end,
            "node_velocity": self.w_node_velocity,
            "heading": self.w_heading,
        }

    @property
    def uses_motion(self) -> bool:
        """True when a term beyond the pose is weighted: the reward then needs velocities or the
        base (:mod:`c4il_matcher.reward.motion`), not joint positions alone."""
        return any(w > 0 for name, w in self.term_weights.items() if name != "pose")

    def validate(self) -> MatchParams:
        """Check every field; returns self. Raises :class:`ParameterError` naming the bad one."""

        def positive(name: str, value: float | None, allow_none: bool) -> None:
            if value is None and allow_none:
                return
            if (
                not isinstance(value, int | float)
                or isinstance(value, bool)
                or not math.isfinite(value)
                or value <= 0
            ):
                raise ParameterError(
                    f"{name} must be a finite number > 0{' or None' if allow_none else ''}; got {value!r}"
                )

        if self.graph not in GRAPH_RULES:
            raise ParameterError(f"graph must be one of {list(GRAPH_RULES)}; got {self.graph!r}")
        if self.rotation not in ROTATION_MODES:
            raise ParameterError(f"rotation must be one of {list(ROTATION_MODES)}; got {self.rotation!r}")
        positive("sigma_e", self.sigma_e, True)
        positive("sigma_v", self.sigma_v, True)
        positive("sigma_s", self.sigma_s, True)
        positive("tau", self.tau, False)
        positive("tol", self.tol, False)
        if not isinstance(self.w_rot, int | float) or not math.isfinite(self.w_rot) or self.w_rot < 0:
            raise ParameterError(f"w_rot must be a finite number >= 0; got {self.w_rot!r}")
        if not isinstance(self.fgw_alpha, int | float) or not 0.0 <= self.fgw_alpha <= 1.0:
            raise ParameterError(f"fgw_alpha must be a number in [0, 1]; got {self.fgw_alpha!r}")
        if not isinstance(self.shape_weight, int | float) or not 0.0 <= self.shape_weight < math.inf:
            raise ParameterError(f"shape_weight must be a finite number >= 0; got {self.shape_weight!r}")
        weight = self.chain_order_weight
        if not isinstance(weight, int | float) or not 0.0 <= weight < math.inf:
            raise ParameterError(f"chain_order_weight must be a finite number >= 0; got {weight!r}")
        try:
            offset = [float(v) for v in self.base_offset]
        except (TypeError, ValueError):
            raise ParameterError(
                f"base_offset must be three numbers (x, y, z); got {self.base_offset!r}"
            ) from None
        if len(offset) != 3 or not all(math.isfinite(v) for v in offset):
            raise ParameterError(
                f"base_offset must be three finite numbers (x, y, z); got {self.base_offset!r}"
            )
        for name in ("learner_axes", "expert_axes"):
            if getattr(self, name) != FOUND_AXES:
                axes_rotation(getattr(self, name), name)
        if self.solver not in SOLVERS:
            raise ParameterError(f"unknown solver {self.solver!r}; expected one of {sorted(SOLVERS)}")
        if isinstance(self.expert_held, str) or not all(isinstance(n, str) for n in self.expert_held):
            raise ParameterError(f"expert_held must be a list of joint names; got {self.expert_held!r}")
        if not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise ParameterError(f"max_iter must be an integer >= 1; got {self.max_iter!r}")
        if not isinstance(self.separate_base, bool):
            raise ParameterError(f"separate_base must be true or false; got {self.separate_base!r}")
        for term, w in self.term_weights.items():
            if isinstance(w, bool) or not isinstance(w, int | float) or not 0.0 <= w <= 1.0:
                raise ParameterError(f"w_{term} (the {term} term's weight) must be in [0, 1]; got {w!r}")
        if sum(self.term_weights.values()) <= 0:
            raise ParameterError(
                "the reward's term weights (w_pose, w_base_velocity, ...) are all 0; weight one of them"
            )
        taus = ("tau_base_velocity", "tau_base_pose", "tau_end", "tau_node_velocity", "tau_heading")
        for name in (*taus, "gravity"):
            positive(name, getattr(self, name), False)
        if self.combine not in COMBINE_RULES:
            raise ParameterError(
                f"combine (how the reward's terms make r) must be one of {list(COMBINE_RULES)}; "
                f"got {self.combine!r}"
            )
        if self.kernel not in KERNELS:
            raise ParameterError(
                f"kernel (the shape of each term's reward) must be one of {list(KERNELS)}; "
                f"got {self.kernel!r}"
            )
        if self.base_velocity_frame not in VELOCITY_FRAMES:
            raise ParameterError(
                "base_velocity_frame (where the base's velocity is seen from) must be one of "
                f"{list(VELOCITY_FRAMES)}; got {self.base_velocity_frame!r}"
            )
        if self.kernel == "linear" and self.combine != "sum":
            raise ParameterError(
                "kernel 'linear' needs combine 'sum': a linear kernel reaches 0, and a product with a 0 "
                f"in it is 0 whatever the other terms do; got combine {self.combine!r}"
            )
        return self


def axes_rotation(spec: str, where: str = "axes") -> FloatArray:
    """The rotation A (3, 3) that turns a base frame with forward and up axes ``spec`` ("x,z",
    "-y,z", ...) into x-forward, z-up: A @ forward = e_x, A @ up = e_z."""
    try:
        parts = [t.strip() for t in spec.split(",")]
        vecs = []
        for t in parts:
            sign = -1.0 if t.startswith("-") else 1.0
            v = np.zeros(3)
            v[_AXES[t.lstrip("+-")]] = sign
            vecs.append(v)
        forward, up = vecs
    except (AttributeError, KeyError, ValueError):
        raise ParameterError(
            f"{where} must name the forward and the up axis, like 'x,z' or '-y,z', or be "
            f"{FOUND_AXES!r}; got {spec!r}"
        ) from None
    if abs(float(forward @ up)) > 0.5:
        raise ParameterError(f"{where}: the forward and up axes must differ; got {spec!r}")
    return np.stack([forward, np.cross(up, forward), up])
