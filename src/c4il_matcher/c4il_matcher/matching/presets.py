"""Named settings of the correspondence: one name for the graph rule, the matching and the reward.

* ``thesis``: the thesis' setting, exactly as the reproduction ran it: a node per joint of the
  description (fixed ones included), rotations of the joint frames compared as they are, d_C a sum
  over pairs in metres and radians, tau = 1, spectral matching on the undirected K of Eq. 3.4.
* ``body`` (the default, :data:`DEFAULT_PRESET`): the graph stands for the body (a node per bend
  and end point, helper frames dropped, co-located joints merged), nodes pair with nodes of their
  kind, directed edges in K, positions in units of each robot's reach with base axes turned to
  each body's own forward, left and up (found from its limbs: :mod:`c4il_matcher.body.body_frame`),
  rotations relative to each robot's reference posture, d the mean over pairs,
  tau = 0.5, semi-relaxed fused Gromov-Wasserstein matching. It is what
  ``c4il bench-correspondence`` measures best (docs/correspondence.md).
* ``motion``: ``body``'s graphs and matching with each base compared base to base
  (``separate_base``: a planar base is never paired with a limb), and a reward that carries motion
  (:mod:`c4il_matcher.reward.motion`): DeepMimic's terms, pose relative to the base, the base's velocity
  in its heading frame, its height and tilt, end points and node velocities, in Froude units so
  that bodies of different size compare by dynamic similarity. It needs joint velocities and the
  base's state (a free base's six components, a planar base's three joints) in every sample.

The matcher node (``preset`` parameter), ``c4il match``, ``c4il train`` and ``c4il experiment``
(``--preset``) take these names; single fields can still be overridden on top of a preset.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from c4il_matcher.errors import ParameterError
from c4il_matcher.matching.params import MatchParams

PRESETS: dict[str, MatchParams] = {
    "thesis": MatchParams(
        graph="joint",
        w_rot=1.0,
        rotation="absolute",
        type_mask=False,
        directed_edges=False,
        sigma_s=2.0,
        tau=1.0,
        normalise=False,
        scale_by_reach=False,
        from_root=False,
        learner_axes="x,z",
        expert_axes="x,z",
        solver="spectral",
        shape_weight=0.0,
        chain_order_weight=0.0,
    ),
    "body": MatchParams(),
    "motion": MatchParams(
        separate_base=True,
        w_pose=0.3,
        w_base_velocity=0.3,
        w_base_pose=0.1,
        w_end=0.15,
        w_node_velocity=0.15,
    ),
}

#: The preset every entry point uses unless told otherwise.
DEFAULT_PRESET = "body"


def preset_params(name: str, **overrides: Any) -> MatchParams:
    """The :class:`MatchParams` of preset ``name``, with ``overrides`` (field=value) on top, validated.

    :raises ParameterError: unknown preset or field, or an invalid value.
    """
    try:
        base = PRESETS[name]
    except KeyError:
        raise ParameterError(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}") from None
    fields = {f.name for f in dataclasses.fields(MatchParams)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ParameterError(f"unknown matching parameters {unknown}; expected some of {sorted(fields)}")
    return dataclasses.replace(base, **overrides).validate()
