"""Bad input into the ROS-free cores never crashes them (hypothesis): joint-state streams into the
matcher's RewardStream, URDF text into EmbodimentGraph, actions into SimCore. Each input ends in
the project's own error (naming what was wrong) or a counted skip, and nothing non-finite comes out.

Known bugs are kept as strict xfail tests at the end of each section (deterministic, so that they
fail every run until fixed).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from array import array
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.robots import load_robot
from c4il_matcher.errors import ConfigurationError, RobotDescriptionError
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.stream.joint_samples import (
    DUPLICATE_JOINT,
    MISSING_JOINT,
    MISSING_POSITION,
    NON_FINITE_POSITION,
    NON_FINITE_REWARD,
    JointSelector,
    SampleError,
)
from c4il_matcher.stream.reward_stream import ModelScorer, RewardStream, StreamConfig
from c4il_sim.env.core import SUPPORTED_ENVS, SimCore
from c4il_sim.errors import ActionError, SimError

# C4IL_HYPOTHESIS_EXAMPLES=500 for a longer search than the test command's.
SETTINGS = settings(
    max_examples=int(os.environ.get("C4IL_HYPOTHESIS_EXAMPLES", "20")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

# =============================================================================================
# 1. JointState samples into the matcher core
# =============================================================================================

LEARNER = ["slider", "hinge", "hinge2"]
EXPERT = ["slider", "hinge"]
TOPIC = "/learner/joint_states"
S = 1_000_000_000  # one second in ns


@pytest.fixture(scope="module")
def model() -> CorrespondenceModel:
    return CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), MatchParams()
    )


# A position: mostly moderate finite values, sometimes NaN, +-inf, or a huge finite value (which
# may overflow the distance: that must be a counted non_finite_reward skip, not a NaN reward).
positions_values = st.one_of(
    st.floats(-10.0, 10.0, allow_nan=False),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, 5e-324]),
)


@st.composite
def joint_samples(draw: st.DrawFn, joints: list[str]) -> tuple[list[str], Any]:
    """(names, positions) of a JointState as the node hands it over: the robot's joints, shuffled,
    with joints dropped, duplicated, extras added, and a position list that may be too short or
    too long; positions as rclpy's array('d') or a plain list."""
    names = [n for n in joints if draw(st.floats(0, 1)) > 0.1]
    names += draw(st.lists(st.sampled_from(["extra", "wheel", "rotor_1", ""]), max_size=3, unique=True))
    duplicate: bool = draw(st.booleans()) and draw(st.booleans())
    if names and duplicate:
        names.append(draw(st.sampled_from(names)))
    names = draw(st.permutations(names))
    n_pos = len(names) + draw(st.sampled_from([0, 0, 0, 0, -1, -2, 1, -len(names)]))
    values = draw(st.lists(positions_values, min_size=max(n_pos, 0), max_size=max(n_pos, 0)))
    return list(names), array("d", values) if draw(st.booleans()) else values


def expected_reason(joints: list[str], names: list[str], positions: Any) -> str | None:
    """What the selector must say of a sample, worked out independently of its code."""
    if len(set(names)) != len(names):
        return DUPLICATE_JOINT
    if any(n not in names for n in joints):
        return MISSING_JOINT
    index = [names.index(n) for n in joints]
    if len(positions) <= max(index, default=-1):
        return MISSING_POSITION
    if not all(math.isfinite(positions[i]) for i in index):
        return NON_FINITE_POSITION
    return None


@SETTINGS
@given(sample=joint_samples(LEARNER))
def test_selector_turns_every_sample_into_finite_positions_or_a_named_skip(sample: Any) -> None:
    names, positions = sample
    want = expected_reason(LEARNER, names, positions)
    sel = JointSelector(LEARNER, TOPIC)
    for _ in range(2):  # the second call goes through the selector's name cache
        try:
            q = sel.select(names, positions)
        except SampleError as err:
            assert err.reason == want, (names, list(positions), err)
            assert TOPIC in str(err)
        else:
            assert want is None, (names, list(positions), q)
            assert q.shape == (3,) and np.isfinite(q).all()
            assert q.tolist() == [positions[names.index(n)] for n in LEARNER]


@dataclass
class Ledger:
    """What the test sent and what the stream said, per role."""

    raised: Counter[str]  # role.reason -> SampleErrors raised
    sent: Counter[str]  # role -> messages sent
    done: set[int]  # stamps that got a reward or a non_finite_reward skip
    rewards: int = 0
    first: dict[int, Any] = field(default_factory=dict)  # stamp -> its reward
    republished: int = 0


def _check_reward(out: Any, seen: set[int], by_stamp: bool) -> None:
    # r = exp(-d / tau) is documented in (0, 1]; it underflows to exactly 0.0 for d / tau > ~745.
    assert math.isfinite(out.reward) and 0.0 <= out.reward <= 1.0, out
    assert math.isfinite(out.distance) and out.distance >= 0.0, out
    if by_stamp:
        assert out.stamp_ns not in seen, f"a second reward for stamp {out.stamp_ns}"
        seen.add(out.stamp_ns)


# Events: one role each; a role takes the next of its own unique stamps, so each stamp is used once
# per role, in a random order (stamps go backwards); repeats come afterwards as replays of completed stamps.
# Repeats of a stamp still waiting (refused as duplicates, the first kept) have their own tests below.
events_strategy = st.lists(st.sampled_from(["learner", "expert", "step"]), min_size=1, max_size=25)


@SETTINGS
@given(
    alignment=st.sampled_from(["time", "nearest", "latest"]),
    use_steps=st.booleans(),
    roles=events_strategy,
    stamps=st.lists(st.integers(0, 40), min_size=25, max_size=25, unique=True),
    data=st.data(),
)
def test_stream_counts_every_sample_and_emits_only_finite_rewards(
    model: CorrespondenceModel,
    alignment: str,
    use_steps: bool,
    roles: list[str],
    stamps: list[int],
    data: st.DataObject,
) -> None:
    # Stamps span 4 s, under stale_after: staleness is exercised here only by the final flush (and
    # by its own test below).
    config = StreamConfig(alignment=alignment, use_steps=use_steps)
    rs = RewardStream(LEARNER, EXPERT, ModelScorer(model), config)
    by_stamp = use_steps or alignment == "time"
    led = Ledger(Counter(), Counter(), set())
    seen: set[int] = set()
    used: Counter[str] = Counter()

    def send(role: str, stamp: int) -> None:
        nfr_before = rs.counts["learner"][f"skipped.{NON_FINITE_REWARD}"]
        led.sent[role] += 1
        want: str | None = None
        repeat = by_stamp and role != "expert" and stamp in led.done
        try:
            if role == "step":
                outs = rs.on_learner_step(
                    stamp, data.draw(st.integers(0, 2**63)), data.draw(st.integers(0, 9))
                )
            else:
                joints = LEARNER if role == "learner" else EXPERT
                names, positions = data.draw(joint_samples(joints))
                want = expected_reason(joints, names, positions)
                if role == "learner":
                    outs = rs.on_learner_state(stamp, names, positions)
                else:
                    outs = rs.on_expert(
                        stamp, names, positions, data.draw(st.sampled_from(["", "episode_2"]))
                    )
        except SampleError as err:
            key = {"learner": "learner", "expert": "expert", "step": "learner_step"}[role]
            if want is None:  # a usable sample: each role's stamps are unique, nothing is refused
                raise AssertionError(f"usable {role} sample refused: {err}") from err
            else:
                assert err.reason == want, err
            led.raised[f"{key}.{err.reason}"] += 1
            return
        assert want is None, f"{role} sample should have been skipped ({want})"
        if repeat:  # a re-sent step: the piece that completes a pair gets the first reward again
            completes = role == ("step" if use_steps else "learner")
            assert outs == ([led.first[stamp]] if completes and stamp in led.first else []), outs
            led.republished += len(outs)
            return
        for out in outs:
            _check_reward(out, seen, by_stamp)
            led.done.add(out.stamp_ns)
            led.first[out.stamp_ns] = out
        led.rewards += len(outs)
        if rs.counts["learner"][f"skipped.{NON_FINITE_REWARD}"] > nfr_before:
            led.done.add(stamp)

    for role in roles:
        send(role, stamps[used[role]] * S // 10)
        used[role] += 1
    for stamp in sorted(led.done)[:3]:  # replays of completed stamps
        send(data.draw(st.sampled_from(["learner", "step", "expert"])), stamp)

    c = rs.counts
    # Every SampleError raised was counted, under its reason; nothing was counted without one
    # (except non_finite_reward, which is decided after the sample was accepted).
    for key, n in led.raised.items():
        role, reason = key.split(".")
        assert c[role][f"skipped.{reason}"] == n, (key, dict(c[role]))
    for role in ("learner", "expert", "learner_step"):
        raised = sum(n for k, n in led.raised.items() if k.startswith(role + "."))
        nfr = c[role][f"skipped.{NON_FINITE_REWARD}"] if role == "learner" else 0
        assert c[role]["skipped"] == raised + nfr, (role, dict(c[role]))
    assert c["learner"]["received"] == led.sent["learner"]
    assert c["expert"]["received"] == led.sent["expert"]
    assert c["learner_step"]["received"] == led.sent["step"]
    assert c["reward"]["published"] == led.rewards
    assert c["reward"]["republished"] == led.republished

    # Flush: a step far in the future makes everything else stale, so every waiting piece is
    # dropped and counted; then each accepted learner state is accounted for exactly once.
    flush = 10**6 * S
    if use_steps:
        rs.on_learner_step(flush, 0, 0)
    elif by_stamp:  # time without steps: a learner state (it then waits itself)
        rs.on_learner_state(flush, LEARNER, [0.0, 0.0, 0.0])
    waiting = int(by_stamp and not use_steps)
    r, learner = c["reward"], c["learner"]
    consumed = r["published"] + learner[f"skipped.{NON_FINITE_REWARD}"]
    if by_stamp:
        state_drops = r["dropped.no_expert"] + (r["dropped.no_step"] if use_steps else 0)
        skipped = learner["skipped"] - learner[f"skipped.{NON_FINITE_REWARD}"]
        repeated = learner["repeated"]
        assert learner["received"] == skipped + consumed + state_drops + waiting + repeated, (
            dict(learner),
            dict(r),
        )
    else:
        assert learner["received"] == learner["skipped"] + r["published"] + r["dropped.no_expert"]
    if use_steps:
        steps = c["learner_step"]
        step_drops = r["dropped.no_state"] + r["dropped.no_expert"]
        accounted = steps["skipped"] + consumed + step_drops + steps["repeated"] + 1
        assert steps["received"] == accounted, (dict(steps), dict(r))
    if alignment == "time":  # each used expert sample is matched once or dropped, counted
        expert = c["expert"]
        assert expert["used"] == expert["received"] - expert["skipped"]
        assert expert["used"] == consumed + expert["dropped"] + rs.n_expert_buffered, (dict(expert), dict(r))


def test_time_alignment_without_steps_pairs_by_stamp(model: CorrespondenceModel) -> None:
    rs = RewardStream(LEARNER, EXPERT, ModelScorer(model), StreamConfig(alignment="time", use_steps=False))
    outs = rs.on_expert(5, EXPERT, [0.0, 0.0]) + rs.on_learner_state(5, LEARNER, [0.0, 0.0, 0.0])
    assert len(outs) == 1, dict(rs.counts["reward"])


def test_stale_learner_state_is_dropped_as_what_it_lacks(model: CorrespondenceModel) -> None:
    config = StreamConfig(alignment="time", stale_after_ns=S // 2)
    rs = RewardStream(LEARNER, EXPERT, ModelScorer(model), config)
    rs.on_learner_step(3 * S, 1, 0)
    rs.on_learner_state(1 * S, LEARNER, [0.0, 0.0, 0.0])  # 2 s behind the newest stamp
    assert rs.counts["reward"]["dropped.no_step"] == 1, dict(rs.counts["reward"])


@pytest.mark.parametrize("role", ["learner", "step"])
def test_repeated_stamp_while_waiting_is_counted(model: CorrespondenceModel, role: str) -> None:
    rs = RewardStream(LEARNER, EXPERT, ModelScorer(model), StreamConfig(alignment="time"))
    for _ in range(2):
        try:
            if role == "learner":
                rs.on_learner_state(5, LEARNER, [0.0, 0.0, 0.0])
            else:
                rs.on_learner_step(5, 1, 0)
        except SampleError:
            pass
    rs.on_learner_step(10**6 * S, 0, 0)  # flush: the waiting piece is dropped
    c = rs.counts
    key = "learner" if role == "learner" else "learner_step"
    # 2 received: one skipped (duplicate) and one dropped, or both dropped.
    assert c[key]["skipped"] + c["reward"]["dropped"] == 2, (dict(c[key]), dict(c["reward"]))


def test_repeated_expert_stamp_in_time_buffer_is_counted(model: CorrespondenceModel) -> None:
    rs = RewardStream(LEARNER, EXPERT, ModelScorer(model), StreamConfig(alignment="time"))
    rs.on_expert(7, EXPERT, [0.0, 0.0])
    with contextlib.suppress(SampleError):  # a skip (duplicate_stamp) raises, counted
        rs.on_expert(7, EXPERT, [1.0, 1.0])  # no learner state came for stamp 7 yet
    rs.on_learner_step(10**6 * S, 0, 0)  # flush: what waits is dropped, counted
    c = rs.counts["expert"]
    # 2 received: both dropped, or one skipped as a duplicate and one dropped
    assert c["dropped"] + c["skipped"] == 2, dict(c)


def test_time_buffer_overflow_is_counted(model: CorrespondenceModel) -> None:
    rs = RewardStream(LEARNER, EXPERT, ModelScorer(model), StreamConfig(alignment="time", max_pending=2))
    for k in range(5):
        rs.on_expert(k, EXPERT, [0.0, 0.0])
    c = rs.counts["expert"]
    assert c["used"] == c["dropped"] + rs.n_expert_buffered, dict(c)


# =============================================================================================
# 2. Robot descriptions (URDF) into EmbodimentGraph, and the kinematics of valid ones
# =============================================================================================

MOVABLE = ("revolute", "continuous", "prismatic")
TYPES = (*MOVABLE, "fixed", "floating")


@dataclass(frozen=True)
class UJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]


@dataclass(frozen=True)
class Tree:
    links: tuple[str, ...]  # links[0] is the root
    joints: tuple[UJoint, ...]
    order: tuple[int, ...]  # order of the elements in the document (links then joints, shuffled)

    def urdf(self, name: str = "rand") -> str:
        items = [f'<link name="{n}"/>' for n in self.links] + [_joint_xml(j) for j in self.joints]
        body = "\n".join(items[i] for i in self.order if i < len(items))
        return f'<?xml version="1.0"?>\n<robot name="{name}">\n{body}\n</robot>\n'

    def top(self) -> int:
        return sum(j.parent == self.links[0] for j in self.joints)


def _v(t: tuple[float, ...]) -> str:
    return " ".join(repr(float(x)) for x in t)


def _joint_xml(j: UJoint) -> str:
    return (
        f'<joint name="{j.name}" type="{j.type}"><parent link="{j.parent}"/><child link="{j.child}"/>'
        f'<origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/><axis xyz="{_v(j.axis)}"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )


coordinate = st.one_of(st.floats(-2.0, 2.0), st.sampled_from([0.0, 1e9, -1e9]))
angle = st.floats(-math.pi, math.pi)
axes = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda a: math.hypot(*a) > 0.1)


@st.composite
def trees(draw: st.DrawFn, min_links: int = 2, max_links: int = 8) -> Tree:
    """A random valid kinematic tree: link k > 0 hangs from a random earlier link."""
    n = draw(st.integers(min_links, max_links))
    links = tuple(f"link_{k}" for k in draw(st.permutations(range(n))))
    joints = []
    for k in range(1, n):
        parent = links[draw(st.integers(0, k - 1))]
        xyz = draw(st.tuples(coordinate, coordinate, coordinate))
        joints.append(
            UJoint(
                f"joint_{k}",
                draw(st.sampled_from(TYPES)),
                parent,
                links[k],
                xyz,
                draw(st.tuples(angle, angle, angle)),
                draw(axes),
            )
        )
    order = tuple(draw(st.permutations(range(n + len(joints)))))
    return Tree(links, tuple(joints), order)


@SETTINGS
@given(tree=trees(), data=st.data())
def test_valid_random_trees_build_one_node_per_joint_with_finite_geometry(
    tree: Tree, data: st.DataObject
) -> None:
    graph = EmbodimentGraph.from_urdf_string(tree.urdf())
    # joint rule (the from_urdf default): a node per joint, plus the root link when it carries
    # more than one joint; one edge per non-root node.
    extra = [tree.links[0]] if tree.top() > 1 else []
    assert sorted(graph.node_names) == sorted([j.name for j in tree.joints] + extra)
    assert graph.n_edges == graph.n_nodes - 1
    assert sorted(graph.joint_names) == sorted(j.name for j in tree.joints if j.type in MOVABLE)
    for g in (graph, graph.with_rule("body")):
        lengths = g.edge_lengths()
        assert np.isfinite(lengths).all() and (lengths >= 0).all()
        assert np.isfinite(g.reference_poses).all()
        assert math.isfinite(g.reach())
    # forward kinematics at random finite configurations, one and a batch
    n = graph.chain.n_joints
    q = data.draw(hnp.arrays(np.float64, (3, n), elements=st.floats(-10.0, 10.0)))
    for poses in (graph.poses(q[0]), graph.poses(q), graph.chain.poses(q[1])):
        assert np.isfinite(poses).all()
    assert np.isfinite(graph.edge_lengths(graph.poses(q[2]))).all()


@SETTINGS
@given(tree=trees(max_links=4), data=st.data())
def test_bad_configurations_are_a_configuration_error(tree: Tree, data: st.DataObject) -> None:
    graph = EmbodimentGraph.from_urdf_string(tree.urdf())
    n = graph.chain.n_joints
    shapes = [(n + 1,), (2, n + 2), (1, 1, n), ()] + ([(0,)] if n else [])
    bad = [
        hnp.arrays(np.float64, st.sampled_from(shapes)),
        st.lists(st.text(alphabet="abc", min_size=1), min_size=max(n, 1), max_size=max(n, 1)),
        st.just({"no_such_joint": 0.0}),
    ]
    if n:
        nonfinite = st.sampled_from([math.nan, math.inf, -math.inf])
        bad.append(
            hnp.arrays(np.float64, (n,), elements=st.one_of(nonfinite, st.floats(-1, 1))).filter(
                lambda a: not np.isfinite(a).all()
            )
        )
    with pytest.raises(ConfigurationError, match="configuration"):
        graph.poses(data.draw(st.one_of(*bad)))


def _movable(tree: Tree, k: int) -> Tree:
    joints = list(tree.joints)
    joints[k] = replace(joints[k], type="revolute")
    return replace(tree, joints=tuple(joints))


def _with_joint(tree: Tree, k: int, **change: Any) -> Tree:
    joints = list(tree.joints)
    joints[k] = replace(joints[k], **change)
    return replace(tree, joints=tuple(joints))


def _descendants(tree: Tree, link: str) -> list[str]:
    out, stack = [], [link]
    while stack:
        parent = stack.pop()
        kids = [j.child for j in tree.joints if j.parent == parent]
        out += kids
        stack += kids
    return out


def _extend(tree: Tree, *, links: tuple[str, ...] = (), joints: tuple[UJoint, ...] = ()) -> Tree:
    n_old = len(tree.links) + len(tree.joints)
    return Tree(
        tree.links + links,
        tree.joints + joints,
        tree.order + tuple(range(n_old, n_old + len(links) + len(joints))),
    )


@st.composite
def corrupted(draw: st.DrawFn) -> tuple[str, str, tuple[str, ...]]:
    """(kind, URDF text, words of which the error message must contain at least one)."""
    tree = draw(trees(min_links=3))
    k = draw(st.integers(0, len(tree.joints) - 1))
    j = tree.joints[k]
    spare = UJoint("joint_x", "revolute", "", "", (0.1, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    kind = draw(
        st.sampled_from(
            ["cycle_to_root", "cycle_inside", "two_parents", "missing_parent", "missing_child", "two_roots",
             "unknown_type", "nan_axis", "zero_axis", "truncated", "not_xml", "wrong_root", "no_joints",
             "no_name"]
        )
    )  # fmt: skip
    if kind == "cycle_to_root":  # the root link gets a parent: no root left
        src = draw(st.sampled_from(tree.links))
        return (
            kind,
            _extend(tree, joints=(replace(spare, parent=src, child=tree.links[0]),)).urdf(),
            ("cycle",),
        )
    if kind == "cycle_inside":  # a joint hangs its child from the child itself or a descendant
        src = draw(st.sampled_from([j.child, *_descendants(tree, j.child)]))
        return kind, _with_joint(tree, k, parent=src).urdf(), ("cycle", "not connected", "two joints")
    if kind == "two_parents":
        src = draw(st.sampled_from(tree.links))
        bad = _extend(tree, joints=(replace(spare, parent=src, child=j.child),))
        return kind, bad.urdf(), ("child of two joints",)
    if kind == "missing_parent":
        return kind, _with_joint(tree, k, parent="ghost_link").urdf(), ("ghost_link",)
    if kind == "missing_child":
        return kind, _with_joint(tree, k, child="ghost_link").urdf(), ("ghost_link",)
    if kind == "two_roots":
        return kind, _extend(tree, links=("island",)).urdf(), ("root links",)
    if kind == "unknown_type":
        t = draw(st.sampled_from(["hinge", "ball", "", "REVOLUTE", "planar"]))
        return kind, _with_joint(tree, k, type=t).urdf(), ("unknown type", "planar")
    if kind in ("nan_axis", "zero_axis"):
        axis = (
            (0.0, 0.0, 0.0)
            if kind == "zero_axis"
            else (draw(st.sampled_from([math.nan, math.inf])), 0.0, 1.0)
        )
        return kind, _with_joint(_movable(tree, k), k, axis=axis).urdf(), ("axis",)
    if kind == "truncated":
        text = tree.urdf().rstrip()
        return kind, text[: draw(st.integers(0, len(text) - 2))], ("malformed XML",)
    if kind == "not_xml":
        return kind, draw(st.text(st.characters(exclude_characters="<"), max_size=40)), ("malformed XML",)
    if kind == "wrong_root":
        return kind, tree.urdf().replace("robot", "mujoco"), ("root element",)
    if kind == "no_joints":
        return kind, '<robot name="r"><link name="only"/></robot>', ("no joints",)
    return kind, tree.urdf().replace(' name="rand"', ""), ("name",)


@SETTINGS
@given(case=corrupted())
def test_corrupted_descriptions_are_a_robot_description_error_naming_the_problem(case: Any) -> None:
    kind, text, words = case
    with pytest.raises(RobotDescriptionError) as info:
        EmbodimentGraph.from_urdf_string(text, source="probe.urdf")
    message = str(info.value)
    assert any(w in message for w in words), (kind, message)


@pytest.fixture(scope="module")
def tmp_dir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@SETTINGS
@given(tree=trees(max_links=5), cut=st.booleans())
def test_urdf_files_load_or_fail_naming_the_file(tmp_dir: Path, tree: Tree, cut: bool) -> None:
    path = tmp_dir / "robot.urdf"
    text = tree.urdf()
    path.write_text(text[: len(text) // 2] if cut else text)
    if cut:
        with pytest.raises(RobotDescriptionError, match="malformed XML") as info:
            load_robot(str(path))
        assert str(path) in str(info.value)
    else:
        graph = load_robot(str(path))
        assert np.isfinite(graph.edge_lengths()).all()


def test_missing_and_directory_paths_are_named(tmp_dir: Path) -> None:
    for spec, words in ((tmp_dir / "nope.urdf", "not found"), (tmp_dir, "not a file")):
        with pytest.raises(RobotDescriptionError, match=words) as info:
            load_robot(str(spec))
        assert str(spec) in str(info.value)
    with pytest.raises(RobotDescriptionError, match="not found"):
        EmbodimentGraph.from_urdf(tmp_dir / "nope.urdf")


def _one_joint(xyz: str = "0 0 0", rpy: str = "0 0 0") -> str:
    return (
        '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="0 0 1"/></joint>'
        '<joint name="tip" type="fixed"><parent link="b"/><child link="c"/>'
        '<origin xyz="1 0 0"/></joint></robot>'
    )


@pytest.mark.parametrize(
    "origin", [{"xyz": "nan 0 0"}, {"xyz": "0 inf 0"}, {"rpy": "nan 0 0"}, {"rpy": "0 0 -inf"}]
)
def test_non_finite_origin_is_a_robot_description_error(origin: dict[str, str]) -> None:
    with pytest.raises(RobotDescriptionError, match="origin"):
        graph = EmbodimentGraph.from_urdf_string(_one_joint(**origin))
        assert np.isfinite(graph.reference_poses).all() and np.isfinite(graph.edge_lengths()).all()


def test_empty_robot_is_named_as_empty() -> None:
    with pytest.raises(RobotDescriptionError) as info:
        EmbodimentGraph.from_urdf_string('<robot name="r"/>')
    assert "cycle" not in str(info.value) and "link" in str(info.value), str(info.value)


def test_duplicate_joint_names_are_named_as_duplicates() -> None:
    urdf = _one_joint().replace('name="tip"', 'name="j"')
    with pytest.raises(RobotDescriptionError) as info:
        EmbodimentGraph.from_urdf_string(urdf)
    assert "cycle" not in str(info.value) and "j" in str(info.value), str(info.value)


def test_root_link_may_share_a_joint_name() -> None:
    urdf = (
        _one_joint()
        .replace('<link name="a"/>', '<link name="j"/>')
        .replace('parent link="a"', 'parent link="j"')
    )
    urdf = urdf.replace(
        "</robot>",
        '<link name="d"/><joint name="side" type="fixed"><parent link="j"/><child link="d"/></joint></robot>',
    )
    graph = EmbodimentGraph.from_urdf_string(urdf)
    assert "j" in graph.joint_names


# =============================================================================================
# 3. Actions into SimCore
# =============================================================================================


@pytest.fixture(scope="module")
def cores() -> Iterator[dict[str, SimCore]]:
    made = {env: SimCore(env, seed=0) for env in SUPPORTED_ENVS}
    yield made
    for core in made.values():
        core.close()


finite_big = st.one_of(
    st.floats(-1.0, 1.0),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([1e300, -1e300, 1.7976931348623157e308, 5e-324, -0.0]),
)


@st.composite
def actions(draw: st.DrawFn, dim: int) -> Any:
    kind = draw(st.integers(0, 7))
    if kind == 0:  # the right shape, finite, possibly huge (the env clips or diverges)
        return draw(hnp.arrays(np.float64, (dim,), elements=finite_big))
    if kind == 1:  # the right shape with NaN / inf somewhere
        a = draw(hnp.arrays(np.float64, (dim,), elements=finite_big))
        a[draw(st.integers(0, dim - 1))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        return a
    if kind == 2:  # any other shape
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=dim + 2))
        assume(shape != (dim,))
        return draw(hnp.arrays(np.float64, shape, elements=finite_big))
    if kind == 3:  # strings
        return draw(st.lists(st.text(alphabet="abcxyz-.", max_size=5), min_size=dim, max_size=dim))
    if kind == 4:  # other dtypes of the right length
        dtype = draw(st.sampled_from([np.int64, np.int8, np.bool_, np.float16, np.float32, np.uint64]))
        return draw(hnp.arrays(dtype, (dim,)))
    if kind == 5:  # python lists of mixed junk
        return draw(st.lists(st.one_of(finite_big, st.none(), st.just([1.0])), min_size=dim, max_size=dim))
    if kind == 6:
        return draw(st.sampled_from([None, {}, set(), b"\x00\x01", "0.5", object(), (), [[]]]))
    return draw(hnp.arrays(np.float64, (dim,), elements=st.floats(-1.0, 1.0))).tolist()


@SETTINGS
@given(env=st.sampled_from(SUPPORTED_ENVS), data=st.data())
def test_every_action_is_a_sim_error_or_a_finite_step(
    cores: dict[str, SimCore], env: str, data: st.DataObject
) -> None:
    core = cores[env]
    if core.done:
        obs = core.reset()
        assert np.isfinite(obs).all()
    for _ in range(5):
        action = data.draw(actions(core.action_dim), label="action")
        before = (core.episode_id, core.step_id, core.observation)
        try:
            out = core.step(action)
        except SimError as err:
            assert isinstance(err, ActionError) and str(err), err
            # "nothing changed"
            assert (core.episode_id, core.step_id) == before[:2]
            assert np.array_equal(core.observation, before[2])
            continue
        assert out.observation.shape == (core.observation_dim,)
        assert np.isfinite(out.observation).all() and math.isfinite(out.reward), out
        assert np.isfinite(core.joint_positions()).all() and np.isfinite(core.joint_velocities()).all()
        if out.diverged:
            assert out.truncated and out.reward == 0.0 and "diverged" in out.info
        if out.done:
            assert np.isfinite(core.reset()).all()


def test_step_before_reset_and_after_the_end_is_an_action_error() -> None:
    with SimCore("InvertedPendulum-v5", seed=1, max_episode_steps=1) as core:
        with pytest.raises(ActionError, match="reset"):
            core.step([0.0])
        core.reset()
        assert core.step([0.0]).done
        with pytest.raises(ActionError, match="over"):
            core.step([0.0])
