"""What each supported environment observes, part by part, and that observation built from joint
states by name: what a policy needs on a robot, where there is no Gymnasium environment.

ROS-free and light (no MuJoCo import). A layout is the environment's observation vector cut into
named parts. Each part reads joints by the names `SimCore.joint_names` gives (the names sim_node
publishes on ``joint_states``): positions, their sine or cosine, velocities, or a free joint's
orientation. A part that joint states cannot give (InvertedDoublePendulum's constraint force,
Ant's contact forces) is *external*: it must come from elsewhere, and `build_observation` refuses
to make one up.

`tests/test_observation_layout.py` checks every layout against Gymnasium's own observation on
random states.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from c4il_sim.env.ids import SUPPORTED_ENVS
from c4il_sim.errors import SimError

__all__ = ["ObservationError", "ObservationPart", "build_observation", "external_parts", "observation_layout"]

#: How a part reads its joints.
KINDS: Final = ("position", "sin", "cos", "velocity", "quaternion", "external")


class ObservationError(SimError):
    """An observation cannot be built: a joint is missing, a value is not finite, or a part that
    joint states do not carry was not given."""


@dataclass(frozen=True)
class ObservationPart:
    """A slice of an environment's observation.

    :param what: what it is, in words (shown to users).
    :param kind: one of `KINDS`. ``quaternion``: a free joint's orientation (w, x, y, z), from the
        rotation vector its joint states carry (``<joint>_rx``, ``_ry``, ``_rz``), with w >= 0.
    :param joints: the joint-state names it reads, in order (for ``quaternion``: the three
        rotation-vector names; for ``external``: none).
    :param size: how many numbers it adds.
    :param clip: Gymnasium clips the values to [-clip, clip] (None: not clipped).
    """

    what: str
    kind: str
    joints: tuple[str, ...]
    size: int
    clip: float | None = None


def _joints(kind: str, what: str, names: tuple[str, ...], clip: float | None = None) -> ObservationPart:
    return ObservationPart(what, kind, names, len(names), clip)


_IP = ("slider", "hinge")
_IDP = ("slider", "hinge", "hinge2")
_CHEETAH = ("rootx", "rootz", "rooty", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")
_WALKER = ("rootx", "rootz", "rooty", "thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint",
           "leg_left_joint", "foot_left_joint")  # fmt: skip
_ANT_LEGS = ("hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3", "hip_4", "ankle_4")
_ANT_ROOT = ("root_x", "root_y", "root_z", "root_rx", "root_ry", "root_rz")
# Gymnasium's Ant-v5 observes the external forces of its bodies but the world: 13 bodies x 6.
_ANT_CONTACT_SIZE: Final = 78


def observation_layout(env_id: str, contact_forces: bool = True) -> tuple[ObservationPart, ...]:
    """The parts of ``env_id``'s observation, in order (Gymnasium's v5 environments).

    :param contact_forces: Ant only: its observation ends with the contact forces (Gymnasium's
        default; ``c4il train`` can leave them out).
    :raises ObservationError: for an environment that is not supported.
    """
    if env_id == "InvertedPendulum-v5":
        return (_joints("position", "joint positions", _IP), _joints("velocity", "joint velocities", _IP))
    if env_id == "InvertedDoublePendulum-v5":
        return (
            _joints("position", "cart position", _IDP[:1]),
            _joints("sin", "sine of the pole angles", _IDP[1:]),
            _joints("cos", "cosine of the pole angles", _IDP[1:]),
            _joints("velocity", "joint velocities", _IDP, clip=10.0),
            ObservationPart(
                "constraint force on the cart (MuJoCo qfrc_constraint[0])", "external", (), 1, 10.0
            ),
        )
    if env_id == "HalfCheetah-v5":
        return (
            _joints("position", "joint positions but the forward one", _CHEETAH[1:]),
            _joints("velocity", "joint velocities", _CHEETAH),
        )
    if env_id == "Walker2d-v5":
        return (
            _joints("position", "joint positions but the forward one", _WALKER[1:]),
            _joints("velocity", "joint velocities", _WALKER, clip=10.0),
        )
    if env_id == "Ant-v5":
        parts: tuple[ObservationPart, ...] = (
            _joints("position", "torso height", ("root_z",)),
            ObservationPart("torso orientation (quaternion w, x, y, z)", "quaternion", _ANT_ROOT[3:], 4),
            _joints("position", "leg joint positions", _ANT_LEGS),
            _joints(
                "velocity", "torso velocity (linear, angular) and leg joint velocities", _ANT_ROOT + _ANT_LEGS
            ),
        )
        if contact_forces:
            parts += (
                ObservationPart(
                    "contact forces of the bodies (MuJoCo cfrc_ext)", "external", (), _ANT_CONTACT_SIZE
                ),
            )
        return parts
    raise ObservationError(f"no observation layout for {env_id!r}; supported: {', '.join(SUPPORTED_ENVS)}")


def external_parts(layout: tuple[ObservationPart, ...]) -> list[ObservationPart]:
    """The parts that joint states do not carry."""
    return [p for p in layout if p.kind == "external"]


def layout_size(layout: tuple[ObservationPart, ...]) -> int:
    return sum(p.size for p in layout)


def _quaternion(rotation_vector: NDArray[np.float64]) -> NDArray[np.float64]:
    angle = float(np.linalg.norm(rotation_vector))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * rotation_vector)])
    axis = rotation_vector / angle
    return np.array([math.cos(angle / 2.0), *(axis * math.sin(angle / 2.0))])


def build_observation(
    layout: tuple[ObservationPart, ...],
    positions: Mapping[str, float],
    velocities: Mapping[str, float],
    external: Mapping[str, NDArray[np.float64]] | None = None,
) -> NDArray[np.float64]:
    """The observation ``layout`` describes, float64, from joint positions and velocities by name.

    :param external: the values of the external parts, keyed by their ``what``.
    :raises ObservationError: naming every missing joint or external part, or a value that is not
        finite. Nothing is filled in.
    """
    given = external or {}

    def absent(part: ObservationPart) -> list[str]:
        known = velocities if part.kind == "velocity" else positions
        return [j for j in part.joints if j not in known]

    missing_joints = sorted({j for p in layout if p.kind != "external" for j in absent(p)})
    missing_parts = [p.what for p in layout if p.kind == "external" and p.what not in given]
    if missing_joints or missing_parts:
        said = []
        if missing_joints:
            said.append(f"joint state(s) missing: {', '.join(missing_joints)}")
        if missing_parts:
            said.append(f"not in joint states and not given: {'; '.join(missing_parts)}")
        raise ObservationError("cannot build the observation: " + "; ".join(said))
    out = []
    for part in layout:
        if part.kind == "external":
            values = np.asarray(given[part.what], dtype=np.float64).ravel()
            if values.size != part.size:
                raise ObservationError(f"{part.what}: {values.size} value(s), expected {part.size}")
        elif part.kind == "velocity":
            values = np.array([velocities[j] for j in part.joints], dtype=np.float64)
        else:
            values = np.array([positions[j] for j in part.joints], dtype=np.float64)
            if part.kind == "sin":
                values = np.sin(values)
            elif part.kind == "cos":
                values = np.cos(values)
            elif part.kind == "quaternion":
                values = _quaternion(values)
        if not np.isfinite(values).all():
            raise ObservationError(f"{part.what}: not finite ({values.tolist()})")
        if part.clip is not None:
            values = np.clip(values, -part.clip, part.clip)
        out.append(values)
    return np.concatenate(out) if out else np.zeros(0)
