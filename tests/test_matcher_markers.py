"""The correspondence as a visualization_msgs/MarkerArray (c4il_matcher.node.correspondence_markers)
and matcher_node's ``/correspondence/markers`` stream.

- unit: on real graph pairs (the pendulums; A1 vs Go1 from their URDFs) a sphere per node at its
  forward-kinematics position, two points per edge, a segment per matched pair coloured by its
  score, everything finite and in range, namespaces and ids the same from one call to the next;
  non-finite input is left out, never drawn;
- process: a real matcher_node given learner and expert joint states publishes an array whose
  skeletons are the forward kinematics of exactly those configurations, and redraws on a new one.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.presets import PRESETS
from c4il_matcher.node.correspondence_markers import (
    EXPERT_LABELS_NS,
    EXPERT_NS,
    LEARNER_LABELS_NS,
    LEARNER_NS,
    PAIRS_NS,
    correspondence_markers,
    score_rgba,
)
from c4il_matcher.node.qos import MARKERS_QOS, RELIABLE_QOS
from c4il_matcher.reward.model import CorrespondenceModel
from ros_procs import ros_client, start_node

ROBOTS = Path(__file__).resolve().parent / "data" / "robots"
PAIRS = [
    ("inverted_double_pendulum", "inverted_pendulum"),
    (str(ROBOTS / "a1.urdf"), str(ROBOTS / "go1.urdf")),
]
OFFSET = 1.0


@pytest.fixture(scope="module", params=PAIRS, ids=["pendulums", "a1-go1"])
def model(request: pytest.FixtureRequest) -> CorrespondenceModel:
    learner, expert = request.param
    return CorrespondenceModel.build(load_robot(learner), load_robot(expert), PRESETS["body"])


def configurations(model: CorrespondenceModel, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-0.5, 0.5, model.learner.chain.n_joints),
        rng.uniform(-0.5, 0.5, model.expert.chain.n_joints),
    )


def build(
    model: CorrespondenceModel, q_l: np.ndarray, q_e: np.ndarray, **kwargs: Any
) -> tuple[MarkerArray, np.ndarray, np.ndarray]:
    """The markers of ``model`` at (q_l, q_e), and the node positions they are drawn from."""
    pl, pe = model.learner.poses(q_l)[:, :3, 3], model.expert.poses(q_e)[:, :3, 3]
    corr = model.correspondence
    arr = correspondence_markers(
        pl,
        model.learner.edges,
        pe,
        model.expert.edges,
        corr.pairs,
        corr.pair_scores,
        offset=(0.0, OFFSET, 0.0),
        learner_names=model.learner.node_names,
        expert_names=model.expert.node_names,
        **kwargs,
    )
    return arr, pl, pe


def by_key(arr: MarkerArray) -> dict[tuple[str, int], Marker]:
    return {(m.ns, m.id): m for m in arr.markers if m.action != Marker.DELETEALL}


def xyz(marker: Marker) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in marker.points]).reshape(-1, 3)


def numbers(marker: Marker) -> list[float]:
    """Every float a marker carries."""
    pose = marker.pose
    out = [pose.position.x, pose.position.y, pose.position.z]
    out += [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
    out += [marker.scale.x, marker.scale.y, marker.scale.z]
    out += [c for p in marker.points for c in (p.x, p.y, p.z)]
    out += [v for c in [marker.color, *marker.colors] for v in (c.r, c.g, c.b, c.a)]
    return out


def rgba(marker: Marker) -> np.ndarray:
    return np.array([[c.r, c.g, c.b, c.a] for c in marker.colors]).reshape(-1, 4)


# -- correspondence_markers.py on real graphs ----------------------------------------------------------------


def test_skeletons_and_pairs_are_drawn_from_the_graphs(model: CorrespondenceModel) -> None:
    q_l, q_e = configurations(model, 0)
    arr, pl, pe = build(model, q_l, q_e, frame_id="world", stamp=Time(sec=3, nanosec=4))
    markers = by_key(arr)
    shift = np.array([0.0, OFFSET, 0.0])
    for ns, graph, positions in ((LEARNER_NS, model.learner, pl), (EXPERT_NS, model.expert, pe + shift)):
        nodes, edges = markers[(ns, 0)], markers[(ns, 1)]
        assert (nodes.type, edges.type) == (Marker.SPHERE_LIST, Marker.LINE_LIST)
        assert len(nodes.points) == graph.n_nodes
        np.testing.assert_allclose(xyz(nodes), positions, atol=1e-12)
        assert len(edges.points) == 2 * graph.n_edges
        np.testing.assert_allclose(xyz(edges), positions[graph.edges.reshape(-1)], atol=1e-12)
    pairs = markers[(PAIRS_NS, 0)]
    corr = model.correspondence
    assert pairs.type == Marker.LINE_LIST
    assert len(pairs.points) == len(pairs.colors) == 2 * len(corr.pairs)
    ends = xyz(pairs).reshape(-1, 2, 3)
    index = np.array(corr.pairs)
    np.testing.assert_allclose(ends[:, 0], pl[index[:, 0]], atol=1e-12)
    np.testing.assert_allclose(ends[:, 1], pe[index[:, 1]] + shift, atol=1e-12)
    # both vertices of a pair carry its score's colour
    np.testing.assert_allclose(rgba(pairs), np.repeat(score_rgba(corr.pair_scores), 2, axis=0))
    labels = [m for m in arr.markers if m.ns in (LEARNER_LABELS_NS, EXPERT_LABELS_NS)]
    assert [m.text for m in labels] == model.learner.node_names + model.expert.node_names
    for m in arr.markers:
        assert m.header.frame_id == "world" and (m.header.stamp.sec, m.header.stamp.nanosec) == (3, 4)
        assert m.action == Marker.ADD
        assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0)
        values = numbers(m)
        assert all(math.isfinite(v) for v in values)
        colours = [v for c in [m.color, *m.colors] for v in (c.r, c.g, c.b, c.a)]
        assert all(0.0 <= v <= 1.0 for v in colours)
        assert m.type == Marker.TEXT_VIEW_FACING or m.scale.x > 0


def test_namespaces_and_ids_are_stable_across_updates(model: CorrespondenceModel) -> None:
    first, _, _ = build(model, *configurations(model, 1), delete_all=True)
    second, _, _ = build(model, *configurations(model, 2))
    assert first.markers[0].action == Marker.DELETEALL
    keys = [(m.ns, m.id, m.type) for m in first.markers[1:]]
    assert keys == [(m.ns, m.id, m.type) for m in second.markers]
    assert len(set(keys)) == len(keys)
    assert {k[0] for k in keys} == {LEARNER_NS, EXPERT_NS, PAIRS_NS, LEARNER_LABELS_NS, EXPERT_LABELS_NS}


def test_non_finite_input_is_left_out_never_drawn() -> None:
    model = CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), PRESETS["body"]
    )
    pl = model.learner.poses(np.zeros(3))[:, :3, 3].copy()
    pe = model.expert.poses(np.zeros(2))[:, :3, 3]
    bad = 2
    pl[bad, 1] = math.nan
    corr = model.correspondence
    scores = [math.nan, math.inf, -math.inf, 0.5][: len(corr.pairs)]
    arr = correspondence_markers(
        pl,
        model.learner.edges,
        pe,
        model.expert.edges,
        corr.pairs,
        scores,
        learner_names=model.learner.node_names,
    )
    markers = by_key(arr)
    assert len(markers[(LEARNER_NS, 0)].points) == model.learner.n_nodes - 1
    touching = int((model.learner.edges == bad).any(axis=1).sum())
    assert len(markers[(LEARNER_NS, 1)].points) == 2 * (model.learner.n_edges - touching)
    kept = [(s, p) for s, p in zip(scores, corr.pairs, strict=False) if p[0] != bad]
    pairs = markers[(PAIRS_NS, 0)]
    assert len(pairs.points) == 2 * len(kept)
    # NaN and -inf are drawn as score 0 (red), +inf as 1 (green)
    expected = {math.inf: 1.0, 0.5: 0.5}
    greens = [expected.get(s, 0.0) for s, _ in kept]
    np.testing.assert_allclose(rgba(pairs)[::2, 1], greens)
    assert markers[(LEARNER_LABELS_NS, bad)].action == Marker.DELETE
    assert all(math.isfinite(v) for m in arr.markers for v in numbers(m))


def test_bad_indices_are_refused() -> None:
    p = np.zeros((2, 3))
    with pytest.raises(ValueError, match="pairs"):
        correspondence_markers(p, [[0, 1]], p, [[0, 1]], [[0, 2]], [1.0])
    with pytest.raises(ValueError, match="learner edges"):
        correspondence_markers(p, [[0, 5]], p, [[0, 1]], [[0, 1]], [1.0])
    with pytest.raises(ValueError, match="scores"):
        correspondence_markers(p, [[0, 1]], p, [[0, 1]], [[0, 1]], [1.0, 0.5])


def test_score_colours_run_red_to_green() -> None:
    c = score_rgba([0.0, 0.25, 1.0, 2.0, -1.0, math.nan])
    red, green = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    np.testing.assert_allclose(c[:, :3], np.array([red, [0.75, 0.25, 0.0], green, green, red, red]))
    assert ((c >= 0) & (c <= 1)).all()


# -- matcher_node publishes them --------------------------------------------------------------


def joint_state(names: list[str], positions: list[float]) -> JointState:
    msg = JointState()
    msg.name = names
    msg.position = positions
    return msg


@pytest.mark.ros
def test_matcher_node_publishes_the_skeletons_of_the_latest_samples() -> None:
    learner = load_robot("inverted_double_pendulum").with_rule("body")
    expert = load_robot("inverted_pendulum").with_rule("body")
    reference = CorrespondenceModel.build(learner, expert, PRESETS["body"])
    params = {"alignment": "latest", "learner_step_topic": "", "markers_period": 0.05, "status_period": 0.1}
    with start_node("matcher_node", params=params) as matcher, ros_client("markers_probe") as client:
        node = client.node
        arrays: list[MarkerArray] = []
        sub = node.create_subscription(MarkerArray, "/correspondence/markers", arrays.append, MARKERS_QOS)
        expert_pub = node.create_publisher(JointState, "/expert/joint_states", RELIABLE_QOS)
        learner_pub = node.create_publisher(JointState, "/learner/joint_states", RELIABLE_QOS)
        for endpoint, what in ((sub, "markers"), (expert_pub, "expert"), (learner_pub, "learner")):
            client.wait_matched(endpoint, what, proc=matcher)

        def drawn(q_l: list[float], q_e: list[float]) -> MarkerArray:
            """Send (q_l, q_e) until an array drawn from them arrives (samples sent while discovery
            is still under way are lost; copies of a sample are harmless)."""
            want = (learner.poses(q_l)[:, :3, 3], expert.poses(q_e)[:, :3, 3] + [0.0, OFFSET, 0.0])

            def found() -> MarkerArray | None:
                for arr in reversed(arrays):
                    m = by_key(arr)
                    got = (xyz(m[(LEARNER_NS, 0)]), xyz(m[(EXPERT_NS, 0)]))
                    close = (
                        g.shape == w.shape and np.abs(g - w).max() <= 1e-9
                        for g, w in zip(got, want, strict=True)
                    )
                    if all(close):
                        return arr
                return None

            for _ in range(120):
                expert_pub.publish(joint_state(["hinge", "slider"], [q_e[1], q_e[0]]))
                learner_pub.publish(joint_state(["slider", "hinge", "hinge2"], q_l))
                until = time.monotonic() + 0.5
                while time.monotonic() < until and found() is None:
                    client.executor.spin_once(timeout_sec=0.01)
                arr = found()
                if arr is not None:
                    return arr
            raise AssertionError(f"no markers of {q_l}, {q_e}; matcher output:\n{matcher.output()}")

        first = drawn([0.1, 0.3, -0.4], [0.05, -0.2])
        markers = by_key(first)
        assert len(markers[(LEARNER_NS, 0)].points) == learner.n_nodes
        assert len(markers[(EXPERT_NS, 0)].points) == expert.n_nodes
        assert len(markers[(LEARNER_NS, 1)].points) == 2 * learner.n_edges
        assert len(markers[(EXPERT_NS, 1)].points) == 2 * expert.n_edges
        pairs = reference.correspondence.pairs
        assert len(markers[(PAIRS_NS, 0)].points) == len(markers[(PAIRS_NS, 0)].colors) == 2 * len(pairs)
        ends = xyz(markers[(PAIRS_NS, 0)]).reshape(-1, 2, 3)
        np.testing.assert_allclose(
            ends[:, 0], xyz(markers[(LEARNER_NS, 0)])[[i for i, _ in pairs]], atol=1e-9
        )
        np.testing.assert_allclose(ends[:, 1], xyz(markers[(EXPERT_NS, 0)])[[a for _, a in pairs]], atol=1e-9)
        assert all(m.header.frame_id == "world" for m in first.markers)
        # A new learner configuration is drawn too, under the same namespaces and ids.
        second = drawn([-0.2, -0.1, 0.6], [0.05, -0.2])
        assert sorted(by_key(first)) == sorted(by_key(second))
        assert matcher.alive(), matcher.output()
