"""Embodiment graphs from URDF and MJCF: nodes, edges, features, and every bad input named."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import networkx as nx
import numpy as np
import pytest

from c4il_matcher.body.graph import FEATURE_NAMES, EmbodimentGraph
from c4il_matcher.body.graph_arrays import GraphArrays
from c4il_matcher.body.robots import load_robot, robot_description
from c4il_matcher.errors import RobotDescriptionError

ASSETS = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets"

GOOD = """<robot name="r">
  <link name="base"/><link name="a"/><link name="b"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="end" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 0 0.5"/></joint>
</robot>"""


def test_pendulum_graphs_have_the_thesis_node_counts() -> None:
    single, double = load_robot("inverted_pendulum"), load_robot("inverted_double_pendulum")
    assert single.node_names == ["slider", "hinge", "tip"]  # base joint, pivot, end point
    assert double.node_names == ["slider", "hinge", "hinge2", "tip"]
    assert single.joint_names == ["slider", "hinge"]
    assert double.joint_names == ["slider", "hinge", "hinge2"]
    assert isinstance(single.nx, nx.Graph) and nx.is_tree(single.nx) and nx.is_tree(double.nx)


def test_node_and_edge_attributes() -> None:
    g = load_robot("inverted_double_pendulum")
    node = g.nx.nodes[2]
    assert node["name"] == "hinge2" and node["var"] == 0.0 and node["type"] == "revolute"
    assert np.allclose(node["pose"][:3, 3], [0, 0, 0.6])
    for f in FEATURE_NAMES:
        assert f in node
    assert node["degree"] == 2 and node["depth"] == 2
    lengths = sorted(d["length"] for _a, _b, d in g.nx.edges(data=True))
    assert lengths == pytest.approx([0.0, 0.6, 0.6])


def test_base_joint_is_fixed_and_pivot_moves_with_the_cart() -> None:
    g = load_robot("inverted_pendulum")
    p = g.poses({"slider": 0.4, "hinge": 0.3})
    assert np.allclose(p[0], np.eye(4))  # the slider's frame sits on the rail
    assert np.allclose(p[1][:3, 3], [0.4, 0, 0])  # the hinge rides on the cart
    tip = np.array(
        [0.4 + 0.001 * np.cos(0.3) + 0.6 * np.sin(0.3), 0, -0.001 * np.sin(0.3) + 0.6 * np.cos(0.3)]
    )
    assert np.allclose(p[2][:3, 3], tip)


def test_urdf_string_and_mjcf_loading() -> None:
    g = EmbodimentGraph.from_urdf_string(GOOD)
    assert g.node_names == ["j1", "end"] and g.joint_names == ["j1"]
    m = load_robot(ASSETS / "inverted_double_pendulum.xml")
    assert m.node_names == ["slider", "hinge", "hinge2", "tip"]
    single = load_robot(ASSETS / "inverted_pendulum.xml")
    assert single.node_names == ["slider", "hinge", "pole_end"]  # a leaf body's geom end is its end point


def test_root_link_with_several_joints_gets_a_root_node() -> None:
    xml = GOOD.replace(
        "</robot>",
        '<link name="c"/><joint name="j2" type="prismatic"><parent link="base"/><child link="c"/>'
        '<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
    )
    g = EmbodimentGraph.from_urdf_string(xml)
    assert g.node_names[0] == "base" and set(g.node_names) == {"base", "j1", "end", "j2"}
    assert nx.is_tree(g.nx)


def test_graph_arrays_permutation_round_trip() -> None:
    a = load_robot("ant").arrays()
    perm = np.random.default_rng(0).permutation(a.n_nodes)
    b = a.permuted(perm)
    assert isinstance(b, GraphArrays)
    assert b.names == [a.names[k] for k in perm]
    assert np.allclose(sorted(b.edge_lengths()), sorted(a.edge_lengths()))
    assert np.allclose(b.incidence().sum(axis=0), 2)


def _load(xml: str) -> EmbodimentGraph:
    return EmbodimentGraph.from_urdf_string(xml, source="test.urdf")


@pytest.mark.parametrize(
    ("xml", "expected"),
    [
        ("<robot name='r'><link name='a'>", "malformed XML"),
        ("<mujoco/>", "a URDF starts with <robot>"),
        (GOOD.replace('type="revolute"', 'type="wobbly"'), "unknown type 'wobbly'"),
        (GOOD.replace('type="revolute"', 'type="planar"'), "'planar'"),
        (
            GOOD.replace(
                "</robot>",
                '<joint name="back" type="fixed"><parent link="b"/><child link="a"/></joint></robot>',
            ),
            "child of two joints",
        ),
        (
            '<robot name="r"><link name="a"/><link name="b"/>'
            '<joint name="x" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="y" type="fixed"><parent link="b"/><child link="a"/></joint></robot>',
            "cycle",
        ),
        (GOOD.replace("</robot>", '<link name="island"/></robot>'), "2 root links"),
        (
            GOOD.replace('<child link="b"/>', '<child link="nowhere"/>'),
            "link 'nowhere', which does not exist",
        ),
        (GOOD.replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>'), "zero or invalid axis"),
        # an empty description names the file and what is missing, not a parser's KeyError
        (
            "<robot></robot>",
            'test.urdf: the <robot> element has no name; a URDF starts with <robot name="...">',
        ),
        ('<robot name=" "><link name="a"/></robot>', "test.urdf: the <robot> element has no name"),
        (
            '<robot name="r"><link name="a"/></robot>',
            "test.urdf: robot 'r' has no joints; an embodiment graph needs at least one <joint> between "
            "two <link>s (it has the links",
        ),
    ],
)
def test_bad_urdf_is_named(xml: str, expected: str) -> None:
    with pytest.raises(RobotDescriptionError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        _load(xml)


def test_missing_files_and_bad_specs(tmp_path: Path) -> None:
    with pytest.raises(RobotDescriptionError, match="not found"):
        load_robot(tmp_path / "nope.urdf")
    with pytest.raises(RobotDescriptionError, match="neither a built-in robot"):
        load_robot("wheelbarrow")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody>")
    with pytest.raises(RobotDescriptionError, match="malformed XML"):
        load_robot(bad)
    other = tmp_path / "other.xml"
    other.write_text("<sdf/>")
    with pytest.raises(RobotDescriptionError, match="neither <robot>"):
        load_robot(other)
    broken_mjcf = tmp_path / "broken.xml"
    broken_mjcf.write_text("<mujoco><worldbody><body><joint type='nonsense'/></body></worldbody></mujoco>")
    with pytest.raises(RobotDescriptionError, match="MuJoCo could not load"):
        load_robot(broken_mjcf)


def test_builtin_descriptions_are_valid_urdf_text() -> None:
    xml = robot_description("inverted_pendulum")
    assert xml.lstrip().startswith("<?xml") and "<robot" in xml
