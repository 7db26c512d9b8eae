"""The Gymnasium environments the simulator supports, and how each one ends its episodes.

Light (no MuJoCo import), so that command-line help can list them without loading the simulator;
`c4il_sim.env.core.SimCore` refuses any other id with the same list.
"""

from __future__ import annotations

from typing import Final

SUPPORTED_ENVS: Final[tuple[str, ...]] = (
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "HalfCheetah-v5",
    "Ant-v5",
    "Walker2d-v5",
)

#: Environments that end an episode when the body falls, and take Gymnasium's
#: ``terminate_when_unhealthy`` to turn that off (fixed-length episodes, GWIL's setting).
FALL_TERMINATED_ENVS: Final[tuple[str, ...]] = ("Ant-v5", "Walker2d-v5")
#: Environments that never end an episode before the time limit.
NEVER_TERMINATED_ENVS: Final[tuple[str, ...]] = ("HalfCheetah-v5",)
#: Environments whose observation ends with the external contact forces of their bodies
#: (Gymnasium's ``include_cfrc_ext_in_observation``), which ``contact_forces=False`` leaves out.
CONTACT_FORCE_ENVS: Final[tuple[str, ...]] = ("Ant-v5",)


def contact_force_kwargs(env_id: str, contact_forces: bool) -> dict[str, bool]:
    """Gymnasium's ``make`` keyword that keeps or leaves out ``env_id``'s contact forces (none for
    an environment that observes none: the caller refuses ``contact_forces=False`` there)."""
    return {"include_cfrc_ext_in_observation": bool(contact_forces)} if env_id in CONTACT_FORCE_ENVS else {}
