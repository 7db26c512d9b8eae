"""The URDF transforms of c4il_matcher.body.robot_variants keep the robot's body: checked by forward
kinematics.

The link poses come from yourdfpy (a URDF library independent of the matcher's own kinematics), for
random configurations, and the node positions from the matcher's embodiment graph.
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from c4il_matcher.body import robot_variants as rv
from c4il_matcher.body.robots import load_robot_from_urdf_string, robot_description
from c4il_matcher.errors import RobotDescriptionError

ROBOTS_DIR = Path(__file__).parent / "data" / "robots"


def _text(name: str) -> str:
    path = ROBOTS_DIR / f"{name}.urdf"
    return path.read_text(encoding="utf-8") if path.exists() else robot_description(name)


def _urdf(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=True, load_meshes=False)


def _random_cfg(model: yourdfpy.URDF, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    return {j: float(rng.uniform(-1.0, 1.0)) for j in model.actuated_joint_names}


def _link_poses(model: yourdfpy.URDF, cfg: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link's pose in the base link's frame, at ``cfg`` (yourdfpy's forward kinematics)."""
    model.update_cfg(cfg)
    return {name: np.asarray(model.get_transform(name, model.base_link)) for name in model.link_map}


def _visual_poses(model: yourdfpy.URDF, poses: dict[str, np.ndarray]) -> dict[str, list[np.ndarray]]:
    """Where each link's visual elements sit in the base frame: the body, not the frames."""
    out: dict[str, list[np.ndarray]] = {}
    for name, link in model.link_map.items():
        out[name] = [poses[name] @ (np.eye(4) if v.origin is None else v.origin) for v in link.visuals]
    return out


def _homogeneous(rot: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    return t


@pytest.mark.parametrize("name", ["panda", "solo12", "talos_reduced", "ur5", "go1"])
def test_rename_keeps_kinematics_and_every_reference(name: str) -> None:
    text = _text(name)
    renamed = rv.random_rename(text, seed=3)
    inverse = renamed.inverse()
    assert all(new != old for old, new in renamed.joints.items())
    assert set(renamed.joints) == {j.get("name") for j in ET.fromstring(text).findall("joint")}
    before, after = _urdf(text), _urdf(renamed.text)
    cfg = _random_cfg(before, seed=1)
    poses = _link_poses(before, cfg)
    new_poses = _link_poses(after, {renamed.joints[j]: v for j, v in cfg.items()})
    assert {inverse[n] for n in new_poses} == set(poses)
    for new_name, pose in new_poses.items():
        np.testing.assert_allclose(pose, poses[inverse[new_name]], atol=1e-12)
    # transmissions and gazebo references follow the joints and links they name
    root = ET.fromstring(renamed.text)
    known = set(renamed.joints.values()) | set(renamed.links.values())
    assert all(el.get("name") in known for el in root.findall("transmission/joint"))
    assert all(el.get("reference") in known for el in root.findall("gazebo") if el.get("reference"))


def test_rename_by_mapping_and_collisions() -> None:
    text = _text("inverted_pendulum")
    renamed = rv.rename(text, {"hinge": "pivot"})
    assert renamed.joints == {"slider": "slider", "hinge": "pivot", "tip": "tip"}
    graph = load_robot_from_urdf_string(renamed.text)
    assert "pivot" in graph.node_names and "hinge" not in graph.node_names
    with pytest.raises(RobotDescriptionError, match="same name"):
        rv.rename(text, {"hinge": "slider"})


@pytest.mark.parametrize("name", ["panda", "anymal_c", "human"])
def test_reorder_keeps_kinematics(name: str) -> None:
    text = _text(name)
    shuffled = rv.reorder(text, seed=5)

    def order(t: str) -> list[str]:
        return [f"{el.tag}:{el.get('name')}" for el in ET.fromstring(t) if el.tag in ("link", "joint")]

    assert order(shuffled) != order(text)
    assert sorted(order(shuffled)) == sorted(order(text))
    before, after = _urdf(text), _urdf(shuffled)
    cfg = _random_cfg(before, seed=2)
    poses, new_poses = _link_poses(before, cfg), _link_poses(after, cfg)
    assert set(new_poses) == set(poses)
    for link, pose in poses.items():
        np.testing.assert_allclose(new_poses[link], pose, atol=1e-12)
    assert sorted(load_robot_from_urdf_string(shuffled).node_names) == sorted(
        load_robot_from_urdf_string(text).node_names
    )


@pytest.mark.parametrize(
    "name", ["panda", "talos_reduced", "erd_human", "cartpole", "inverted_double_pendulum"]
)
def test_rotating_joint_frames_about_their_axes_keeps_the_body(name: str) -> None:
    """Every movable joint turned (parents and children together): only the turned links' frames move."""
    text = _text(name)
    rng = np.random.default_rng(7)
    angles = {j: float(rng.uniform(-math.pi, math.pi)) for j in rv.movable_joints(text)}
    turned = rv.rotate_joint_frames(text, angles)
    before, after = _urdf(text), _urdf(turned)
    child_of = {j.name: j.child for j in before.robot.joints}
    axis_of = {
        j.name: np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis)
        for j in before.robot.joints
    }
    turned_links = {child_of[j]: rv.axis_angle_matrix(axis_of[j], a) for j, a in angles.items()}
    for seed in (0, 1):
        cfg = _random_cfg(before, seed)
        poses, new_poses = _link_poses(before, cfg), _link_poses(after, cfg)
        for link, pose in poses.items():
            expected = pose @ _homogeneous(turned_links[link]) if link in turned_links else pose
            np.testing.assert_allclose(new_poses[link], expected, atol=1e-9, err_msg=link)
        visuals, new_visuals = _visual_poses(before, poses), _visual_poses(after, new_poses)
        for link, placed in visuals.items():
            for a, b in zip(placed, new_visuals[link], strict=True):
                np.testing.assert_allclose(b, a, atol=1e-9, err_msg=f"visual of {link}")


def test_rotating_one_joint_matches_the_graph_kinematics() -> None:
    """The matcher's chain agrees: node positions unchanged, the turned node's frame turned by Rot(u, a)."""
    text = _text("ur5")
    turned = rv.rotate_joint_frame(text, "elbow_joint", 0.7)
    g0, g1 = load_robot_from_urdf_string(text), load_robot_from_urdf_string(turned)
    q = np.random.default_rng(3).uniform(-1, 1, g0.chain.n_joints)
    p0, p1 = g0.poses(q), g1.poses(q)
    np.testing.assert_allclose(p1[:, :3, 3], p0[:, :3, 3], atol=1e-12)
    k = g0.node_names.index("elbow_joint")
    axis = g0.chain.axis_of(k)
    np.testing.assert_allclose(p1[k, :3, :3], p0[k, :3, :3] @ rv.axis_angle_matrix(axis, 0.7), atol=1e-12)
    others = [i for i in range(g0.n_nodes) if i != k]
    np.testing.assert_allclose(p1[others], p0[others], atol=1e-12)


def test_rotating_a_fixed_or_unknown_joint_is_an_error() -> None:
    text = _text("inverted_pendulum")
    with pytest.raises(RobotDescriptionError, match="turn about an axis"):
        rv.rotate_joint_frame(text, "tip", 0.3)
    with pytest.raises(RobotDescriptionError, match="no joint"):
        rv.rotate_joint_frame(text, "nope", 0.3)


@pytest.mark.parametrize(("name", "factor"), [("panda", 0.5), ("cartpole", 2.0), ("g1", 1.37)])
def test_scaled_positions_are_exactly_s_times(name: str, factor: float) -> None:
    text = _text(name)
    scaled = rv.scale(text, factor)
    before, after = _urdf(text), _urdf(scaled)
    prismatic = {j.name for j in before.robot.joints if j.type == "prismatic"}
    cfg = _random_cfg(before, seed=4)
    poses = _link_poses(before, cfg)
    new_poses = _link_poses(after, {j: v * factor if j in prismatic else v for j, v in cfg.items()})
    for link, pose in poses.items():
        np.testing.assert_allclose(new_poses[link][:3, 3], factor * pose[:3, 3], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(new_poses[link][:3, :3], pose[:3, :3], atol=1e-14)
    for j in after.robot.joints:
        if j.type == "prismatic" and j.limit is not None and j.limit.upper is not None:
            original = before.joint_map[j.name].limit
            assert j.limit.upper == pytest.approx(original.upper * factor, rel=1e-15)
    g0, g1 = load_robot_from_urdf_string(text), load_robot_from_urdf_string(scaled)
    np.testing.assert_allclose(
        g1.reference_poses[:, :3, 3], factor * g0.reference_poses[:, :3, 3], atol=1e-14
    )


def test_bad_scale_factor() -> None:
    with pytest.raises(RobotDescriptionError, match="scale factor"):
        rv.scale(_text("inverted_pendulum"), 0.0)


def test_sensor_frames_are_massless_fixed_leaves() -> None:
    text = _text("solo12")
    augmented, added = rv.add_sensor_frames(text, 4, seed=9)
    root = ET.fromstring(augmented)
    original_links = {el.get("name") for el in ET.fromstring(text).findall("link")}
    new_joints = [j for j in root.findall("joint") if j.get("name") in added]
    new_links = [el for el in root.findall("link") if el.get("name") in added]
    assert len(new_joints) == len(new_links) == 4 and len(added) == 8
    assert all(j.get("type") == "fixed" for j in new_joints)
    assert all(el.find("inertial") is None for el in new_links)
    parents = {j.find("parent").get("link") for j in new_joints}  # type: ignore[union-attr]
    assert parents <= original_links
    assert all(any(k in n for k in rv.SENSOR_KINDS) for n in added)
    before, after = _urdf(text), _urdf(augmented)
    cfg = _random_cfg(before, seed=0)
    poses, new_poses = _link_poses(before, cfg), _link_poses(after, cfg)
    for link, pose in poses.items():
        np.testing.assert_allclose(new_poses[link], pose, atol=1e-12)
    graph = load_robot_from_urdf_string(augmented)
    assert {j.get("name") for j in new_joints} <= set(graph.node_names)
    assert graph.joint_names == load_robot_from_urdf_string(text).joint_names
    assert rv.add_sensor_frames(text, 4, seed=9)[0] == augmented  # seeded


def test_rpy_round_trip() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        rpy = rng.uniform(-math.pi, math.pi, 3) * np.array([1.0, 0.5, 1.0])
        np.testing.assert_allclose(
            rv.rpy_matrix(rv.matrix_rpy(rv.rpy_matrix(rpy))), rv.rpy_matrix(rpy), atol=1e-12
        )
    lock = rv.rpy_matrix([0.3, math.pi / 2, -0.4])
    np.testing.assert_allclose(rv.rpy_matrix(rv.matrix_rpy(lock)), lock, atol=1e-12)


@pytest.mark.parametrize("name", ["go1", "talos", "inverted_double_pendulum", "human"])
def test_described_differently_is_the_same_robot(name: str) -> None:
    """All transforms at once: every original node is found again, s times as far out, at any q."""
    text = _text(name)
    variant = rv.describe_differently(text, seed=11)
    assert 0.5 <= variant.scale <= 2.0
    g0, g1 = load_robot_from_urdf_string(text), load_robot_from_urdf_string(variant.text)
    traced = {n: variant.original_name(n) for n in g1.node_names}
    assert {n for n, old in traced.items() if old is None} <= set(variant.sensors)
    assert set(g0.node_names) <= {old for old in traced.values() if old is not None}
    assert sorted(variant.original_name(j) or "" for j in g1.joint_names) == sorted(g0.joint_names)
    assert variant.renamed.joints != {j: j for j in variant.renamed.joints}
    q0 = np.random.default_rng(5).uniform(-1, 1, g0.chain.n_joints)
    prismatic = {s.name for s in g0.joints if s.type == "prismatic"}
    by_name = dict(zip(g0.joint_names, q0, strict=True))
    q1 = np.array(
        [
            by_name[o] * (variant.scale if o in prismatic else 1.0)
            for o in (variant.original_name(j) or "" for j in g1.joint_names)
        ]
    )
    p0, p1 = g0.poses(q0), g1.poses(q1)
    for k, n in enumerate(g1.node_names):
        old = traced[n]
        if old is not None and old in g0.node_names:
            i = g0.node_names.index(old)
            np.testing.assert_allclose(p1[k, :3, 3], variant.scale * p0[i, :3, 3], atol=1e-9, err_msg=n)
