"""The robot descriptions shipped with the package, and one loader for every kind of robot spec.

Built-in robots (URDF files in ``robots/``):

* ``inverted_pendulum``, ``inverted_double_pendulum``: joint names and geometry identical to
  Gymnasium's InvertedPendulum-v5 and InvertedDoublePendulum-v5, plus a fixed ``tip`` frame;
* ``cartpole``: a cart-pole like Gymnasium's CartPole-v1 (1 m pole on top of the cart);
* ``half_cheetah``, ``ant``: Gymnasium's HalfCheetah-v5 and Ant-v5 (joint names identical), with
  fixed frames at the head and feet;
* ``walker2d``: Gymnasium's Walker2d-v5 (joint names identical), with fixed frames at the top of
  the torso and at both toes;
* ``human``, ``dolphin``: simple skeletons for the thesis' figure 4.4.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.errors import RobotDescriptionError

BUILTIN_ROBOTS: tuple[str, ...] = (
    "inverted_pendulum",
    "inverted_double_pendulum",
    "cartpole",
    "half_cheetah",
    "ant",
    "walker2d",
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
        tag = ET.parse(path).getroot().tag  # the whole file: a well-formed start is not enough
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


def random_robot(
    n_nodes: int, seed: int = 0, chain: bool = False, name: str | None = None
) -> EmbodimentGraph:
    """A random kinematic tree (or chain) with random geometry: for tests and benchmarks.

    Joint origins are random translations (0.1 - 0.5 m) and rotations; joints are revolute about
    random axes, with a prismatic root and fixed leaves now and then.

    :param n_nodes: number of nodes (>= 1).
    :param seed: random seed (the same seed gives the same robot).
    :param chain: a serial chain instead of a random tree.
    """
    import numpy as np

    from c4il_matcher.body.kinematics import JointSpec
    from c4il_matcher.body.se3 import exp_so3

    if n_nodes < 1:
        raise RobotDescriptionError(f"a random robot needs at least one node; got {n_nodes}")
    rng = np.random.default_rng(seed)
    specs: list[JointSpec] = []
    n_children = [0] * n_nodes
    for k in range(n_nodes):
        parent = -1 if k == 0 else (k - 1 if chain else int(rng.integers(0, k)))
        origin = np.eye(4)
        if k > 0:
            direction = rng.normal(size=3)
            origin[:3, 3] = direction / np.linalg.norm(direction) * rng.uniform(0.1, 0.5)
            origin[:3, :3] = exp_so3(rng.normal(scale=0.5, size=3))
            n_children[parent] += 1
        axis = rng.normal(size=3)
        kind = "prismatic" if k == 0 else "revolute"
        specs.append(JointSpec(f"j{k}", kind, parent, origin, axis / np.linalg.norm(axis)))
    # leaves become fixed end points, as tips are in real descriptions
    specs = [
        JointSpec(s.name, "fixed", s.parent, s.origin, s.axis) if k > 0 and n_children[k] == 0 else s
        for k, s in enumerate(specs)
    ]
    return EmbodimentGraph(name or f"random_{'chain' if chain else 'tree'}_{n_nodes}_{seed}", specs)
