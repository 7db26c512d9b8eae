"""The compiled kinematic chain: URDF against MuJoCo, batches, names, and bad configurations."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest

from c4il_matcher.body.kinematics import MujocoKinematics
from c4il_matcher.body.robots import load_robot, random_robot
from c4il_matcher.body.se3 import exp_so3
from c4il_matcher.errors import ConfigurationError

ASSETS = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets"


def _mujoco_node_poses(xml: Path, qpos: np.ndarray) -> dict[str, np.ndarray]:
    """Node poses straight from MuJoCo's mj_kinematics (our convention: the joint frame on its parent).

    MuJoCo's xanchor is computed before the joint's own displacement is applied, exactly our
    convention; the frame's orientation is the body's with the hinge's own rotation taken off
    (each of these bodies has one joint).
    """
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    out = {}
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        body = model.jnt_bodyid[j]
        rot = data.xmat[body].reshape(3, 3).copy()
        pos = data.xanchor[j].copy()
        q = data.qpos[model.jnt_qposadr[j]]
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            rot = rot @ exp_so3(-q * model.jnt_axis[j])
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = rot, pos
        out[name] = t
    for s in range(model.nsite):
        t = np.eye(4)
        t[:3, :3] = data.site_xmat[s].reshape(3, 3)
        t[:3, 3] = data.site_xpos[s]
        out[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s)] = t
    return out


@pytest.mark.parametrize("name", ["inverted_pendulum", "inverted_double_pendulum"])
def test_urdf_poses_equal_mujoco_poses_of_gymnasium_model(name: str) -> None:
    urdf = load_robot(name)
    mjcf = load_robot(ASSETS / f"{name}.xml")
    assert urdf.joint_names == mjcf.joint_names
    rng = np.random.default_rng(0)
    for q in [np.zeros(len(urdf.joint_names)), *rng.uniform(-1.5, 1.5, (20, len(urdf.joint_names)))]:
        ref = _mujoco_node_poses(ASSETS / f"{name}.xml", q)
        p_urdf = urdf.poses(q)
        p_mjcf = mjcf.poses(q)
        for k, node in enumerate(urdf.node_names):
            if node in ref:  # joints, and the double pendulum's site 'tip'
                assert np.allclose(p_urdf[k], ref[node], atol=1e-9), (node, q)
        # the MJCF graph (with its own end point) agrees node for node with the URDF one
        assert np.allclose(p_urdf, p_mjcf, atol=1e-9)


def test_half_cheetah_and_ant_joint_names_match_gymnasium() -> None:
    for name, xml in (("half_cheetah", "half_cheetah.xml"), ("ant", "ant.xml")):
        model = mujoco.MjModel.from_xml_path(str(ASSETS / xml))
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
        movable = [n for j, n in enumerate(names) if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
        g = load_robot(name)
        assert g.joint_names == movable
        gm = load_robot(ASSETS / xml)
        rng = np.random.default_rng(1)
        q = rng.uniform(-0.5, 0.5, len(movable))
        # every URDF joint node sits where the MuJoCo model's joint of the same name does
        pu, pm = g.poses(q), gm.poses(q)
        for node in movable:
            assert np.allclose(pu[g.node_names.index(node)], pm[gm.node_names.index(node)], atol=1e-9), node


def test_batch_mapping_and_array_agree() -> None:
    g = random_robot(12, seed=3)
    rng = np.random.default_rng(2)
    qb = rng.normal(size=(7, g.chain.n_joints))
    batch = g.poses(qb)
    assert batch.shape == (7, g.n_nodes, 4, 4)
    for i in range(7):
        assert np.allclose(batch[i], g.poses(qb[i]))
        assert np.allclose(batch[i], g.poses(dict(zip(g.joint_names, qb[i], strict=True))))
    # rigid transforms: orthonormal rotations
    r = batch[..., :3, :3]
    assert np.allclose(np.swapaxes(r, -1, -2) @ r, np.eye(3), atol=1e-9)


def test_mujoco_compiled_chain_matches_numpy_chain() -> None:
    g = random_robot(15, seed=4)
    mj = MujocoKinematics([(g.chain, 1.0, np.zeros(3))])
    q = np.random.default_rng(5).normal(size=g.chain.n_joints)
    mj.update(q)
    ids = mj.site_ids[0]
    poses = g.poses(q)
    assert np.allclose(mj.data.site_xpos[ids], poses[:, :3, 3], atol=1e-9)
    assert np.allclose(mj.data.site_xmat[ids].reshape(-1, 3, 3), poses[:, :3, :3], atol=1e-9)


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        ({"slider": 0.0}, r"missing joints \['hinge'\]"),
        ({"slider": 0.0, "hinge": 0.0, "elbow": 1.0}, r"unknown joints \['elbow'\]"),
        ([0.0, 0.0, 0.0], r"expected shape \(2,\)"),
        (np.zeros((3, 4)), r"got shape \(3, 4\)"),
        ([0.0, float("nan")], r"non-finite value \(NaN or inf\) for joints \['hinge'\]"),
        ({"slider": float("inf"), "hinge": 0.0}, r"non-finite.*\['slider'\]"),
        ({"slider": "left", "hinge": 0.0}, "must be numbers"),
    ],
)
def test_bad_configurations_are_named(q: object, expected: str) -> None:
    g = load_robot("inverted_pendulum")
    with pytest.raises(ConfigurationError, match=expected):
        g.poses(q)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("robot", "xml"),
    [("walker2d", "walker2d_v5.xml"), ("half_cheetah", "half_cheetah.xml"), (None, "hopper.xml")],
)
def test_joint_values_as_mujoco_reports_them_give_mujocos_anchors(robot: str | None, xml: str) -> None:
    """A hinge or slide with a ``ref`` (Walker2d's and Hopper's rootz: 1.25, the torso's height)
    moves by q - ref in MuJoCo: the MJCF reader and the shipped description both take that in, so
    the values a simulator publishes place every joint where MuJoCo does."""
    model = mujoco.MjModel.from_xml_path(str(ASSETS / xml))
    data = mujoco.MjData(model)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    graphs = [load_robot(ASSETS / xml)] + ([load_robot(robot)] if robot else [])
    rng = np.random.default_rng(3)
    for _ in range(10):
        data.qpos[:] = model.qpos0 + rng.uniform(-0.5, 0.5, model.nq)
        mujoco.mj_kinematics(model, data)
        values = {n: float(data.qpos[model.jnt_qposadr[j]]) for j, n in enumerate(names)}
        for g in graphs:
            poses = g.chain.poses(np.array([values[n] for n in g.chain.joint_names]))
            frames = list(g.chain.node_names)
            for j, n in enumerate(names):
                assert np.allclose(poses[frames.index(n)][:3, 3], data.xanchor[j], atol=1e-9), (g.name, n)
