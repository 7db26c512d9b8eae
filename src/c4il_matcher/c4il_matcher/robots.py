"""The robot descriptions shipped with the package, and one loader for every kind of robot spec.

Built-in robots (URDF files in ``robots/``):

* ``inverted_pendulum``, ``inverted_double_pendulum``: joint names and geometry identical to
  Gymnasium's InvertedPendulum-v5 and InvertedDoublePendulum-v5, plus a fixed ``tip`` frame;
* ``cartpole``: a cart-pole like Gymnasium's CartPole-v1 (1 m pole on top of the cart);
* ``half_cheetah``, ``ant``: Gymnasium's HalfCheetah-v5 and Ant-v5 (joint names identical), with
  fixed frames at the head and feet;
* ``human``, ``dolphin``: simple skeletons for the thesis' figure 4.4.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

from c4il_matcher.errors import RobotDescriptionError
from c4il_matcher.graph import EmbodimentGraph

BUILTIN_ROBOTS: tuple[str, ...] = (
    "inverted_pendulum",
    "inverted_double_pendulum",
    "cartpole",
    "half_cheetah",
    "ant",
    "human",
    "dolphin",
)


def robot_path(name: str) -> Path:
    """Path of a built-in robot's URDF file."""
    if name not in BUILTIN_ROBOTS:
        raise RobotDescriptionError(
            f"unknown built-in robot {name!r}; expected one of {list(BUILTIN_ROBOTS)}"
        )
    return Path(str(resources.files("c4il_matcher") / "robots" / f"{name}.urdf"))


def robot_description(name: str) -> str:
    """The URDF text of a built-in robot (what a ``robot_description`` topic would carry)."""
    return robot_path(name).read_text(encoding="utf-8")


def _sniff(path: Path) -> str:
    """'urdf' or 'mjcf' from the file's root element."""
    try:
        for _event, elem in ET.iterparse(path, events=("start",)):
            tag = elem.tag
            break
        else:
            tag = ""
    except ET.ParseError as exc:
        raise RobotDescriptionError(
            f"{path}: malformed XML ({exc}); expected a URDF or MJCF document"
        ) from exc
    if tag == "robot":
        return "urdf"
    if tag == "mujoco":
        return "mjcf"
    raise RobotDescriptionError(f"{path}: root element <{tag}> is neither <robot> (URDF) nor <mujoco> (MJCF)")


def load_robot(spec: str | os.PathLike[str]) -> EmbodimentGraph:
    """Load a robot's embodiment graph.

    :param spec: a built-in name (see :data:`BUILTIN_ROBOTS`), a URDF path or an MJCF path
        (the format is read from the root element, ``<robot>`` or ``<mujoco>``).
    :raises RobotDescriptionError: unknown name, missing file, malformed or invalid description.
    """
    if isinstance(spec, str) and spec in BUILTIN_ROBOTS:
        return EmbodimentGraph.from_urdf(robot_path(spec))
    path = Path(spec)
    if not path.exists():
        if isinstance(spec, str) and os.sep not in spec and "." not in spec:
            raise RobotDescriptionError(
                f"robot {spec!r} is neither a built-in robot {list(BUILTIN_ROBOTS)} nor an existing file"
            )
        raise RobotDescriptionError(f"robot description file {str(path)!r} not found")
    if not path.is_file():
        raise RobotDescriptionError(f"{path} is not a file; expected a URDF or MJCF file")
    if _sniff(path) == "urdf":
        return EmbodimentGraph.from_urdf(path)
    return EmbodimentGraph.from_mjcf(path)


def load_robot_from_urdf_string(xml: str, source: str = "robot_description") -> EmbodimentGraph:
    """Load a robot's embodiment graph from URDF text (for example a ``robot_description`` topic)."""
    return EmbodimentGraph.from_urdf_string(xml, source=source)
