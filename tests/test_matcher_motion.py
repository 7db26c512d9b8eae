"""The base kinds of the graph and the motion reward (c4il_matcher.body.graph.base_of,
c4il_matcher.reward.motion).

Known answers: a demonstration replayed into its own body scores r = 1 at every step; a copy scaled
2x, moving at sqrt(2) times the speed, scores r = 1 (Froude); standing still against a running
expert scores lower than running, and r rises monotonically with the speed.
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from c4il_matcher.body.graph import EmbodimentGraph
from c4il_matcher.body.robots import load_robot, robot_description
from c4il_matcher.errors import ParameterError
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.matching.presets import PRESETS, preset_params
from c4il_matcher.reward.motion import MOTION_TERMS, MotionDataError, MotionModel
from c4il_sim.demonstrations.bags import read_demonstration

BAG = Path(__file__).resolve().parents[1] / "bags" / "half_cheetah_expert"


def _scaled(name: str, factor: float) -> EmbodimentGraph:
    """A built-in robot with every joint origin scaled by ``factor`` (a bigger copy of the body)."""

    def scale(m: re.Match[str]) -> str:
        return 'xyz="' + " ".join(repr(float(x) * factor) for x in m.group(1).split()) + '"'

    return EmbodimentGraph.from_urdf_string(
        re.sub(r'(?<=<origin )xyz="([^"]*)"', scale, robot_description(name))
    )


@pytest.fixture(scope="module")
def cheetah_demo() -> tuple[list[str], np.ndarray, np.ndarray]:
    demo = read_demonstration(BAG)
    ep = demo.episodes[0]
    assert ep.velocities is not None
    return list(demo.joint_names), ep.positions, ep.velocities


def _columns(names: list[str], wanted: tuple[str, ...]) -> list[int]:
    return [names.index(n) for n in wanted]


# ---------------------------------------------------------------- the base
@pytest.mark.parametrize(
    ("robot", "kind", "joints"),
    [
        ("half_cheetah", "planar", ("rootx", "rootz", "rooty")),
        ("walker2d", "planar", ("rootx", "rootz", "rooty")),
        ("ant", "free", ("root",)),
        ("human", "free", ("pelvis",)),
        # a single slide is a rail bolted to the world, driven by the policy: a limb
        ("inverted_pendulum", "fixed", ()),
        ("inverted_double_pendulum", "fixed", ()),
        ("cartpole", "fixed", ()),
    ],
)
def test_base_kind(robot: str, kind: str, joints: tuple[str, ...]) -> None:
    base = load_robot(robot).base
    assert (base.kind, base.joints) == (kind, joints)


def test_base_kind_of_gymnasium_mjcf() -> None:
    """Descriptions nobody here wrote: Gymnasium's own MJCF files (hopper's, swimmer's planar base)."""
    import gymnasium

    assets = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets"
    kinds = {
        f: EmbodimentGraph.from_mjcf(assets / f).base.kind
        for f in ("hopper.xml", "swimmer.xml", "humanoid.xml", "reacher.xml")
    }
    assert kinds == {
        "hopper.xml": "planar",
        "swimmer.xml": "planar",
        "humanoid.xml": "free",
        "reacher.xml": "fixed",
    }


def test_walker2d_urdf_moves_like_gymnasiums_mjcf() -> None:
    """The shipped walker2d URDF's joint frames are MuJoCo's, at any configuration."""
    import gymnasium

    mjcf = EmbodimentGraph.from_mjcf(Path(gymnasium.__file__).parent / "envs/mujoco/assets/walker2d_v5.xml")
    urdf = load_robot("walker2d")
    assert urdf.joint_names == mjcf.joint_names
    rng = np.random.default_rng(3)
    for q in rng.uniform(-1.0, 1.0, (4, len(urdf.joint_names))):
        pm, pu = mjcf.chain.poses(q), urdf.chain.poses(q)
        for name in urdf.joint_names[2:]:  # the slides' own origins are a convention of each file
            a = pm[mjcf.chain.node_names.index(name)]
            b = pu[urdf.chain.node_names.index(name)]
            np.testing.assert_allclose(b, a, atol=1e-9, err_msg=name)


def test_separate_base_never_pairs_the_base_with_a_limb() -> None:
    """Under ``body`` the cheetah's planar base is a node that an ant's hip takes; with the base
    separate it is no node, and the graphs are each body seen from its torso."""
    body = preset_params("body")
    model = MotionModel.build(load_robot("ant"), load_robot("half_cheetah"), preset_params("motion"))
    expert_nodes = model.correspondence.expert.node_names
    assert not any("root" in n for n in expert_nodes)
    assert model.correspondence.expert.joint_names == ["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"]
    from c4il_matcher.reward.model import CorrespondenceModel

    today = CorrespondenceModel.build(load_robot("ant"), load_robot("half_cheetah"), body)
    assert "rootx+rootz+rooty" in [b for _, b in today.correspondence.named_pairs()]


def test_presets_body_and_thesis_keep_every_motion_term_off() -> None:
    for name in ("body", "thesis"):
        p = PRESETS[name]
        assert not p.separate_base and not p.uses_motion and p.w_pose == 1.0


# ---------------------------------------------------------------- known answers
# The reward's shapes: how the terms combine, and each term's kernel. The linear kernel's speed
# scale is above the expert's scaled speed (Froude units, 0.86 on average here, up to 1.6), so that
# it pays from standing.
SHAPES = pytest.mark.parametrize(
    "shape",
    [{"combine": "sum"}, {"combine": "product"}, {"kernel": "linear", "tau_base_velocity": 2.0}],
    ids=["sum", "product", "linear"],
)


@SHAPES
def test_replay_into_the_same_body_scores_one(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray], shape: dict[str, Any]
) -> None:
    names, q, v = cheetah_demo
    model = MotionModel.build(
        load_robot("half_cheetah"), load_robot("half_cheetah"), preset_params("motion", **shape)
    )
    cols = _columns(names, model.expert.state_names)
    fl = model.learner_features(q[:, cols], v[:, cols])
    fe = model.expert_features(q[:, cols], v[:, cols])
    r = np.array([model.rewards(fl[t], fe[t : t + 1])[0] for t in range(len(fl))])
    assert np.all(r == 1.0)
    # and any other step of the same run scores less
    assert model.rewards(fl[300], fe[310:311])[0] < 0.99


@SHAPES
def test_a_2x_copy_at_sqrt2_speed_scores_one(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray], shape: dict[str, Any]
) -> None:
    """Froude: lengths x2, speeds x sqrt(2), times x sqrt(2): angles the same, angular rates / sqrt(2)."""
    names, q, v = cheetah_demo
    model = MotionModel.build(
        _scaled("half_cheetah", 2.0), load_robot("half_cheetah"), preset_params("motion", **shape)
    )
    assert model.learner.reach == pytest.approx(2 * model.expert.reach)
    assert model.time_scale() == pytest.approx(1 / math.sqrt(2))
    cols = _columns(names, model.expert.state_names)
    qe, ve = q[:, cols], v[:, cols]
    slides = [i for i, n in enumerate(model.learner.state_names) if n in ("rootx", "rootz")]
    ql, vl = qe.copy(), ve / math.sqrt(2)
    ql[:, slides] *= 2.0
    vl[:, slides] = ve[:, slides] * math.sqrt(2)
    fl, fe = model.learner_features(ql, vl), model.expert_features(qe, ve)
    r = np.array([model.rewards(fl[t], fe[t : t + 1])[0] for t in range(0, len(fl), 10)])
    np.testing.assert_allclose(r, 1.0, atol=1e-7)
    # the same copy at the expert's own speed (not scaled) does not
    fl_slow = model.learner_features(ql, ve)
    assert model.rewards(fl_slow[500], fe[500:501])[0] < 0.95


def _rewards_at_base_speed(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray], params: MatchParams, fractions: np.ndarray
) -> np.ndarray:
    """r (fractions, steps) of a 2x copy that moves its legs as the expert does, scaled in time,
    while its base travels at a fraction f of the scaled speed: f = 0 is running on the spot, f = 1
    the expert's gait."""
    names, q, v = cheetah_demo
    model = MotionModel.build(_scaled("half_cheetah", 2.0), load_robot("half_cheetah"), params)
    cols = _columns(names, model.expert.state_names)
    qe, ve = q[:, cols], v[:, cols]
    fe = model.expert_features(qe, ve)
    assert fe[400:800, model._slices()["base_velocity"]][:, 0].mean() > 0.3  # it runs forward
    base = [i for i, n in enumerate(model.learner.state_names) if n in ("rootx", "rootz", "rooty")]
    ql = qe.copy()
    ql[:, base[:2]] *= 2.0
    steps = np.arange(400, 800, 20)
    rewards = []
    for fraction in fractions:
        vl = ve / math.sqrt(2)
        vl[:, base[:2]] = ve[:, base[:2]] * math.sqrt(2)
        vl[:, base] *= fraction  # the base slows down, the legs keep their rhythm
        fl = model.learner_features(ql, vl)
        rewards.append([model.rewards(fl[t], fe[t : t + 1])[0] for t in steps])
    return np.array(rewards)


@SHAPES
def test_standing_scores_lower_than_running_and_r_rises_with_speed(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray], shape: dict[str, Any]
) -> None:
    r = _rewards_at_base_speed(cheetah_demo, preset_params("motion", **shape), np.linspace(0, 1, 6))
    assert np.all(np.diff(r, axis=0) > 0), r.min(axis=1)
    np.testing.assert_allclose(r[-1], 1.0, atol=1e-7)
    assert r[0].mean() < 0.8


def test_product_rewards_a_first_step_from_standing_more_than_the_sum(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray],
) -> None:
    """The point of ``combine="product"``: far from the target speed a sum's speed kernel is flat,
    so moving at a fifth of the speed instead of standing barely raises r; the geometric mean scales
    r by the same factor per unit of speed error, wherever it starts."""
    fractions = np.array([0.0, 0.2])
    gain = {
        c: _rewards_at_base_speed(cheetah_demo, preset_params("motion", combine=c), fractions)
        for c in ("sum", "product")
    }
    relative = {c: float((r[1] / r[0]).mean()) for c, r in gain.items()}
    assert relative["product"] > 1.1 * relative["sum"], relative


def test_one_weighted_term_gives_the_same_r_under_sum_and_product(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray],
) -> None:
    only_speed = {"w_pose": 0.0, "w_base_pose": 0.0, "w_end": 0.0, "w_node_velocity": 0.0}
    r = {
        c: _rewards_at_base_speed(
            cheetah_demo, preset_params("motion", combine=c, **only_speed), np.array([0.0, 0.5])
        )
        for c in ("sum", "product")
    }
    np.testing.assert_allclose(r["product"], r["sum"], rtol=1e-12)


def test_an_unknown_combine_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"combine .*one of \['sum', 'product'\]; got 'max'"):
        preset_params("motion", combine="max")


def test_an_unknown_kernel_or_a_linear_product_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"kernel .*one of \['exp', 'linear'\]; got 'cubic'"):
        preset_params("motion", kernel="cubic")
    with pytest.raises(ParameterError, match="kernel 'linear' needs combine 'sum'"):
        preset_params("motion", kernel="linear", combine="product")


def test_the_linear_kernel_pays_the_same_for_each_unit_of_speed(
    cheetah_demo: tuple[list[str], np.ndarray, np.ndarray],
) -> None:
    """With only the speed term, r = max(0, 1 - |v - v_target| / tau): equal steps of speed, equal
    steps of r, and nothing for standing when tau is the target speed."""
    names, q, v = cheetah_demo
    only_speed = {"w_pose": 0.0, "w_base_pose": 0.0, "w_end": 0.0, "w_node_velocity": 0.0}
    model = MotionModel.build(
        _scaled("half_cheetah", 2.0), load_robot("half_cheetah"), preset_params("motion")
    )
    cols = _columns(names, model.expert.state_names)
    target = np.linalg.norm(
        model.expert_features(q[:, cols], v[:, cols])[600, model._slices()["base_velocity"]]
    )
    params = preset_params("motion", kernel="linear", tau_base_velocity=float(target), **only_speed)
    r = _rewards_at_base_speed(cheetah_demo, params, np.linspace(0, 1, 5))[:, 10]  # sample 600
    np.testing.assert_allclose(np.diff(r), 0.25, atol=0.02)
    assert r[0] < 0.02 and r[-1] == pytest.approx(1.0)


# ---------------------------------------------------------------- bad input
def test_a_state_without_velocities_names_the_terms_that_need_them() -> None:
    model = MotionModel.build(load_robot("walker2d"), load_robot("half_cheetah"), preset_params("motion"))
    q = np.zeros((1, len(model.expert.state_names)))
    with pytest.raises(MotionDataError, match=r"base_velocity.*node_velocity"):
        model.expert_features(q, None)
    with pytest.raises(MotionDataError, match="non-finite"):
        model.expert_features(np.full_like(q, np.nan), q)


@pytest.mark.parametrize("field", [f"w_{t}" for t in MOTION_TERMS])
@pytest.mark.parametrize("value", [-0.1, 1.5, math.nan])
def test_a_weight_out_of_range_is_refused(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=rf"{field} .*must be in \[0, 1\]"):
        preset_params("motion", **{field: value})


def test_all_weights_zero_is_refused() -> None:
    zero = {f"w_{t}": 0.0 for t in MOTION_TERMS}
    with pytest.raises(ParameterError, match="all 0"):
        preset_params("motion", **zero)


def test_each_body_on_its_feet_is_at_height_zero_and_a_fallen_one_is_below() -> None:
    """The height term measures from each body's standing height (its base above its lowest point in
    the reference pose), not from where a description puts its slides: Walker2d's rootz counts from
    the ground (MuJoCo ref 1.25), the cheetah's from its torso. Upright, both read about 0 (the
    walker 0.08: its foot capsule's radius below the end point); the walker lying down reads far
    below, and its height term scores less than standing."""
    from c4il_sim.env.core import SimCore

    model = MotionModel.build(load_robot("walker2d"), load_robot("half_cheetah"), preset_params("motion"))
    core = SimCore("Walker2d-v5", seed=0)
    core.reset(seed=0)
    names = list(core.joint_names)
    cols = _columns(names, model.learner.state_names)
    q = np.asarray(core.joint_positions())[cols][None]
    v = np.zeros_like(q)
    standing = model.learner.features(q, v)["base_pose"][0]
    assert abs(standing[0]) < 0.1 and standing[3] == pytest.approx(1.0, abs=1e-3)  # level, up
    lying = q.copy()
    lying[0, list(model.learner.state_names).index("rootz")] = 0.3
    assert model.learner.features(lying, v)["base_pose"][0, 0] < -0.5

    demo = read_demonstration(BAG.parent / "half_cheetah_runner")
    ep = demo.episodes[0]
    assert ep.velocities is not None
    ec = _columns(list(demo.joint_names), model.expert.state_names)
    heights = model.expert.features(ep.positions[:, ec], ep.velocities[:, ec])["base_pose"][:, 0]
    assert abs(float(np.mean(heights))) < 0.1
    expert_rows = model.expert_features(ep.positions[100:101, ec], ep.velocities[100:101, ec])
    term = MOTION_TERMS.index("base_pose")
    up_score = model.term_rewards(model.learner_features(q, v), expert_rows)[0, term]
    down_score = model.term_rewards(model.learner_features(lying, v), expert_rows)[0, term]
    assert up_score > 2 * down_score


# ---------------------------------------------------------------- the heading term
def _ant_against_cheetah(**overrides: Any) -> tuple[MotionModel, np.ndarray, np.ndarray, np.ndarray]:
    """The ant at its reset state, velocities 0, and the cheetah runner's sample 100 as the expert."""
    from c4il_sim.env.core import SimCore

    model = MotionModel.build(
        load_robot("ant"), load_robot("half_cheetah"), preset_params("motion", **overrides)
    )
    core = SimCore("Ant-v5", seed=0)
    core.reset(seed=0)
    q = np.asarray(core.joint_positions())[_columns(list(core.joint_names), model.learner.state_names)][None]
    demo = read_demonstration(BAG.parent / "half_cheetah_runner")
    ep = demo.episodes[0]
    assert ep.velocities is not None
    ec = _columns(list(demo.joint_names), model.expert.state_names)
    return (
        model,
        q,
        np.zeros_like(q),
        model.expert_features(ep.positions[100:101, ec], ep.velocities[100:101, ec]),
    )


def test_heading_sees_a_free_base_turn_off_the_experts_line_and_no_other_term_does() -> None:
    """The ant turned about the vertical by yaw: its heading feature is (cos yaw, sin yaw), the
    cheetah's (planar) is (1, 0), so e = 2 sin(yaw / 2); every other term sees the body from its
    own heading and does not change."""
    model, q, v, expert = _ant_against_cheetah(w_heading=0.2)
    rz = list(model.learner.state_names).index("root_rz")
    assert list(model.learner.state_names)[rz - 2 : rz + 1] == ["root_rx", "root_ry", "root_rz"]
    heading = MOTION_TERMS.index("heading")
    kernels = []
    for yaw in np.linspace(0.0, math.pi, 7):
        turned = q.copy()
        turned[0, rz - 2 : rz + 1] = (0.0, 0.0, yaw)  # level, facing yaw
        feature = model.learner.features(turned, v)["heading"][0]
        np.testing.assert_allclose(feature, [math.cos(yaw), math.sin(yaw)], atol=1e-12)
        k = model.term_rewards(model.learner_features(turned, v), expert)[0]
        assert k[heading] == pytest.approx(math.exp(-2 * math.sin(yaw / 2) / 0.5), rel=1e-9)
        kernels.append(k)
    others = [i for i in range(len(MOTION_TERMS)) if i != heading]
    for k in kernels:
        np.testing.assert_allclose(k[others], kernels[0][others], rtol=0, atol=1e-9)
    assert all(a[heading] > b[heading] for a, b in itertools.pairwise(kernels))


def test_heading_between_two_planar_bases_always_pays_in_full(cheetah_demo: Any) -> None:
    names, q, v = cheetah_demo
    model = MotionModel.build(load_robot("walker2d"), load_robot("half_cheetah"), preset_params("motion"))
    cols = _columns(names, model.expert.state_names)
    rows = model.expert_features(q[::50, cols], v[::50, cols])
    assert np.all(model.errors(rows, rows[::-1])[:, MOTION_TERMS.index("heading")] == 0.0)


def test_a_reward_that_does_not_weight_heading_is_the_reward_without_it_to_the_last_bit() -> None:
    model, q, v, expert = _ant_against_cheetah()
    assert model.params.w_heading == 0.0
    turned = q.copy()
    turned[0, list(model.learner.state_names).index("root_rz")] = 1.0  # heading far off: no matter
    learner = model.learner_features(turned, v)
    w = np.array([model.params.term_weights[t] for t in MOTION_TERMS[:5]])
    before = (model.term_rewards(learner, expert)[:, :5] @ w) / w.sum()
    assert np.array_equal(model.rewards(learner, expert), before)


# ---------------------------------------------------------------- the base velocity's frame
def test_in_the_worlds_axes_the_base_velocity_counts_travel_whichever_way_the_torso_faces() -> None:
    """The ant moving at 1 m/s along +x, its torso turned by yaw: in the world's axes the base
    velocity term is the same at every yaw; in its heading frame a turned torso reads part of that
    speed as sideways, and the term falls as the turn grows."""
    world, q, v, expert = _ant_against_cheetah(base_velocity_frame="world")
    heading, *_ = _ant_against_cheetah()
    names = list(world.learner.state_names)
    rz, vx = names.index("root_rz"), names.index("root_x")
    moving = v.copy()
    moving[0, vx] = 1.0  # c4il_sim publishes a free joint's linear velocity in world axes
    term = MOTION_TERMS.index("base_velocity")
    in_world, in_heading = [], []
    for yaw in np.linspace(0.0, math.pi / 2, 4):
        turned = q.copy()
        turned[0, rz - 2 : rz + 1] = (0.0, 0.0, yaw)
        in_world.append(world.term_rewards(world.learner_features(turned, moving), expert)[0, term])
        in_heading.append(heading.term_rewards(heading.learner_features(turned, moving), expert)[0, term])
    np.testing.assert_allclose(in_world, in_world[0], rtol=0, atol=1e-12)
    assert in_heading[0] == pytest.approx(in_world[0], abs=1e-12)  # facing +x, the frames agree
    assert all(a > b for a, b in itertools.pairwise(in_heading))


def test_a_planar_base_reads_the_same_velocity_in_both_frames_to_the_last_bit(cheetah_demo: Any) -> None:
    names, q, v = cheetah_demo
    rows = {}
    for frame in ("heading", "world"):
        model = MotionModel.build(
            load_robot("walker2d"),
            load_robot("half_cheetah"),
            preset_params("motion", base_velocity_frame=frame),
        )
        cols = _columns(names, model.expert.state_names)
        rows[frame] = model.expert_features(q[::50, cols], v[::50, cols])
    assert np.array_equal(rows["heading"], rows["world"])


def test_an_unknown_base_velocity_frame_is_refused_with_the_ones_it_takes() -> None:
    with pytest.raises(ParameterError, match=r"base_velocity_frame .* \['heading', 'world'\]; got 'body'"):
        preset_params("motion", base_velocity_frame="body").validate()
