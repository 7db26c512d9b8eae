"""The shipped robot descriptions: every one loads, with the structure its docstring promises."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from c4il_matcher.body.robots import (
    BUILTIN_ROBOTS,
    load_robot,
    load_robot_from_urdf_string,
    random_robot,
    robot_description,
)
from c4il_matcher.errors import RobotDescriptionError


@pytest.mark.parametrize("name", BUILTIN_ROBOTS)
def test_builtin_robot_loads_as_a_tree(name: str) -> None:
    g = load_robot(name)
    assert nx.is_tree(g.nx) and g.nx.number_of_nodes() == g.n_nodes
    assert g.reach() > 0.1
    # the same robot from its robot_description text
    again = load_robot_from_urdf_string(robot_description(name))
    assert again.node_names == g.node_names
    assert np.allclose(again.poses(), g.poses())


def test_skeletons_have_plausible_proportions() -> None:
    human, dolphin = load_robot("human"), load_robot("dolphin")
    z = human.poses()[:, 2, 3]
    assert z.max() - z.min() == pytest.approx(1.75, abs=0.05)
    assert {"left_hand_tip", "right_toe_tip", "head_top"} <= set(human.node_names)
    zd = dolphin.poses()[:, 2, 3]
    assert 2.0 < zd.max() - zd.min() < 2.8
    assert {"rostrum_tip", "left_flipper_tip", "left_fluke_tip"} <= set(dolphin.node_names)


def test_random_robots_are_reproducible() -> None:
    a, b = random_robot(10, seed=3), random_robot(10, seed=3)
    assert np.allclose(a.poses(), b.poses())
    chain = random_robot(6, seed=1, chain=True)
    assert list(chain.parents) == [-1, 0, 1, 2, 3, 4]
    with pytest.raises(RobotDescriptionError, match="at least one node"):
        random_robot(0)
