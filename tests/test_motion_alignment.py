"""The expert's motion on the learner's clock and the alignments of the motion reward
(c4il_matcher.reward.motion_expert), and the in-process motion reward
(c4il_learner.training.rewards.MotionRewardWrapper).

The measurement that picks the alignment is here as known answers, on the shipped cheetah
demonstration scored against the cheetah itself:
- the demonstration replayed step for step scores r = 1 under every alignment;
- replayed a stride-phase out of step, ``time`` scores it lower, ``window`` still r = 1;
- standing still scores low under ``time`` and ``window``, but ``nearest`` matches it with the
  expert's own start from rest.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.sim_env import make_env_factory
from c4il_matcher.body.robots import load_robot
from c4il_matcher.errors import ParameterError
from c4il_matcher.matching.presets import preset_params
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.reward.motion import MotionDataError, MotionModel
from c4il_matcher.reward.motion_expert import (
    ExpertMotion,
    MotionScorer,
    demonstration_dt,
    interpolate_rows,
    resample_times,
)
from c4il_matcher.stream.joint_samples import SampleError
from c4il_matcher.stream.reward_stream import ModelScorer, RewardStream, StreamConfig
from c4il_sim.demonstrations.bags import Demonstration, read_demonstration

BAG = Path(__file__).resolve().parents[1] / "bags" / "half_cheetah_expert"
CHEETAH_DT = 0.05


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return read_demonstration(BAG)


@pytest.fixture(scope="module")
def cheetah_model() -> MotionModel:
    cheetah = load_robot("half_cheetah")
    return MotionModel.build(cheetah, cheetah, preset_params("motion"))


def _states(demo: Demonstration, model: MotionModel, episode: int) -> tuple[np.ndarray, np.ndarray]:
    cols = [demo.joint_names.index(n) for n in model.learner.state_names]
    ep = demo.episodes[episode]
    assert ep.velocities is not None
    return ep.positions[:, cols], ep.velocities[:, cols]


def _mean_reward(scorer: MotionScorer, q: np.ndarray, v: np.ndarray, steps: range, episode: int = 0) -> float:
    return float(np.mean([scorer.score(episode, t, q[i], v[i])[0] for i, t in enumerate(steps)]))


def test_resampling_at_ratio_one_keeps_the_recorded_rows(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    assert expert.ratio == pytest.approx(1.0)
    q, v = _states(demo, cheetah_model, 1)
    np.testing.assert_array_equal(expert.features[1], cheetah_model.expert_features(q, v))
    assert demonstration_dt(demo) == pytest.approx(CHEETAH_DT)


def test_resampling_interpolates_between_samples() -> None:
    rows = np.array([[0.0, 10.0], [1.0, 20.0], [3.0, 40.0]])
    at = resample_times(3, 0.75)
    np.testing.assert_allclose(at, [0.0, 0.75, 1.5])
    np.testing.assert_allclose(interpolate_rows(rows, at), [[0.0, 10.0], [0.75, 17.5], [2.0, 30.0]])


def test_a_bigger_learner_is_on_a_slower_clock(demo: Demonstration) -> None:
    """Walker2d (reach 1.17 m, 125 Hz) from the cheetah (0.81 m, 20 Hz): an expert second is
    sqrt(1.17 / 0.81) learner seconds, so a learner step covers 0.008 * sqrt(0.81 / 1.17) / 0.05 of an
    expert sample."""
    model = MotionModel.build(load_robot("walker2d"), load_robot("half_cheetah"), preset_params("motion"))
    expert = ExpertMotion.from_demonstration(demo, model, 0.008)
    ratio = 0.008 * np.sqrt(model.expert.reach / model.learner.reach) / CHEETAH_DT
    assert expert.ratio == pytest.approx(ratio)
    assert 0.12 < expert.ratio < 0.15
    assert expert.lengths[0] == int((len(demo.episodes[0]) - 1) / ratio) + 1


@pytest.mark.parametrize("alignment", ["time", "window", "nearest"])
def test_the_demonstration_replayed_scores_one_under_every_alignment(
    demo: Demonstration, cheetah_model: MotionModel, alignment: str
) -> None:
    scorer = MotionScorer(
        cheetah_model, ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT), alignment
    )
    q, v = _states(demo, cheetah_model, 2)
    for t in range(0, len(q), 97):
        r, e, k = scorer.score(2, t, q[t], v[t])
        assert r == pytest.approx(1.0, abs=1e-12)
        if alignment != "nearest":
            assert (e, k) == (2, t)


def test_out_of_stride_phase_window_keeps_r_time_does_not(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    """The learner runs the expert's gait 0.15 s (3 samples, about half a stride) behind."""
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    q, v = _states(demo, cheetah_model, 0)
    lag = 3
    steps = range(100 + lag, 600 + lag)
    shifted = (q[100:600], v[100:600])
    r_time = _mean_reward(MotionScorer(cheetah_model, expert, "time"), *shifted, steps)
    r_window = _mean_reward(MotionScorer(cheetah_model, expert, "window", 0.2), *shifted, steps)
    assert r_window == pytest.approx(1.0, abs=1e-12)
    assert r_time < 0.8


def test_standing_still_scores_low_in_a_window_but_nearest_finds_the_start(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    q0, v0 = _states(demo, cheetah_model, 0)
    still_q = np.repeat(q0[:1], 400, axis=0)  # the expert's own first sample, held
    still_v = np.zeros_like(still_q)
    steps = range(100, 500)
    r = {
        a: _mean_reward(MotionScorer(cheetah_model, expert, a), still_q, still_v, steps)
        for a in ("time", "window")
    }
    r["nearest"] = _mean_reward(
        MotionScorer(cheetah_model, expert, "nearest"), still_q[:20], still_v[:20], range(100, 120)
    )
    running = _mean_reward(MotionScorer(cheetah_model, expert, "window"), q0[100:500], v0[100:500], steps)
    assert r["time"] < 0.6 and r["window"] < 0.6
    assert r["nearest"] > 0.9  # why nearest is not the default
    assert running > r["window"] + 0.3


def test_expert_start_aligns_the_first_step_later_in_each_expert_episode(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    """Known answers: with expert_start S, step t is scored exactly as step t + S / dt is with no
    start, and the sample reported is that later one; the demonstration replayed from S scores 1."""
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    assert expert.ratio == 1.0  # the cheetah on its own clock: 1 s is 20 samples
    q, v = _states(demo, cheetah_model, 1)
    for alignment in ("time", "window"):
        late = MotionScorer(cheetah_model, expert, alignment, 0.2, start_seconds=1.0)
        plain = MotionScorer(cheetah_model, expert, alignment, 0.2)
        assert late.start == 20
        for t in (0, 7, 300):
            r, e, k = late.score(1, t, q[t + 20], v[t + 20])
            assert r == pytest.approx(1.0, abs=1e-12)
            if alignment == "time":
                assert (e, k) == (1, t + 20)
            assert late.score(1, t, q[t], v[t]) == plain.score(1, t + 20, q[t], v[t])
    # Near the end, the alignment holds the episode's last sample, as it does with no start.
    late = MotionScorer(cheetah_model, expert, "time", start_seconds=1.0)
    assert late.score(1, 990, q[-1], v[-1])[2] == expert.lengths[1] - 1


def test_a_learner_standing_still_matches_the_experts_start_up_unless_it_is_skipped(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    """Why expert_start exists: a demonstration that starts from rest pays a learner's first steps
    for standing still; aligned 2.5 s in, standing scores as low as it does mid-run."""
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    q0, _ = _states(demo, cheetah_model, 0)
    still_q, still_v = q0[0], np.zeros(q0.shape[1])

    def first_steps(start: float) -> float:
        scorer = MotionScorer(cheetah_model, expert, "window", 0.2, start_seconds=start)
        return float(np.mean([scorer.score(0, t, still_q, still_v)[0] for t in range(5)]))

    assert first_steps(0.0) > 0.9
    assert first_steps(2.5) < 0.6


@pytest.mark.parametrize(
    ("alignment", "start", "words"),
    [
        ("window", -1.0, "expert_start must be >= 0"),
        ("time", float("nan"), "expert_start must be >= 0"),
        ("window", 60.0, r"past the end of the shortest expert episode \(50.00 expert seconds\)"),
        ("nearest", 1.0, "nearest alignment searches every sample"),
    ],
)
def test_a_bad_expert_start_is_refused(
    demo: Demonstration, cheetah_model: MotionModel, alignment: str, start: float, words: str
) -> None:
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    with pytest.raises(MotionDataError, match=words):
        MotionScorer(cheetah_model, expert, alignment, 0.2, start_seconds=start)


def test_expert_start_needs_the_motion_reward() -> None:
    with pytest.raises(ConfigError, match=r"expert_start 1.0 needs the motion reward"):
        make_env_factory(_walker_config(preset="body", alignment="time", expert_start=1.0))


def test_window_width_is_in_expert_seconds(demo: Demonstration) -> None:
    model = MotionModel.build(load_robot("walker2d"), load_robot("half_cheetah"), preset_params("motion"))
    expert = ExpertMotion.from_demonstration(demo, model, 0.008)
    scorer = MotionScorer(model, expert, "window", 0.2)
    assert scorer.window == round(0.2 / (expert.ratio * CHEETAH_DT))
    rows, index = expert.candidates("window", 4, 10, scorer.window)
    assert len(rows) == 10 + scorer.window + 1  # clipped at the episode's start
    assert set(index[:, 0]) == {4 % len(expert.features)}


def test_a_demonstration_without_velocities_names_them(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    bare = dataclasses.replace(
        demo, episodes=tuple(dataclasses.replace(e, velocities=None) for e in demo.episodes)
    )
    with pytest.raises(MotionDataError, match=r"no joint velocities.*base_velocity"):
        ExpertMotion.from_demonstration(bare, cheetah_model, CHEETAH_DT)


def test_a_demonstration_without_the_base_names_its_joints(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    keep = [i for i, n in enumerate(demo.joint_names) if n != "rootx"]
    no_base = dataclasses.replace(
        demo,
        joint_names=tuple(demo.joint_names[i] for i in keep),
        episodes=tuple(
            dataclasses.replace(
                e,
                positions=e.positions[:, keep],
                velocities=None if e.velocities is None else e.velocities[:, keep],
            )
            for e in demo.episodes
        ),
    )
    with pytest.raises(MotionDataError, match=r"lacks \['rootx'\]"):
        ExpertMotion.from_demonstration(no_base, cheetah_model, CHEETAH_DT)


def _walker_config(**kw: object) -> TrainConfig:
    base = {
        "env_id": "Walker2d-v5",
        "reward_mode": "correspondence",
        "expert_bag": str(BAG),
        "expert_robot": "half_cheetah",
        "learner_robot": "walker2d",
        "preset": "motion",
        "alignment": "window",
    }
    return TrainConfig(**{**base, **kw})  # type: ignore[arg-type]


def test_in_process_motion_reward_runs_a_fixed_length_episode() -> None:
    """A walker that falls (no torque) keeps its 1000 steps without early termination, and every
    step's reward is in (0, 1], scored against the sample of its own time."""
    venv = make_env_factory(_walker_config(early_termination=False))()
    venv.seed(0)
    venv.reset()
    rewards, samples, done_at = [], [], None
    for step in range(1, 1001):
        _, reward, done, info = venv.step(np.zeros((1, 6)))
        rewards.append(float(reward[0]))
        samples.append(info[0]["expert_sample"])
        assert reward[0] == info[0]["r_corr"]
        if done[0]:
            done_at = step
            break
    assert done_at == 1000
    assert all(0.0 < r <= 1.0 for r in rewards)
    window = venv.envs[0].scorer.window
    assert all(abs(k - t) <= window for t, k in enumerate(samples, start=1))
    venv.close()


def test_window_alignment_needs_the_motion_reward() -> None:
    with pytest.raises(ConfigError, match=r"window.*motion"):
        make_env_factory(_walker_config(preset="body"))


def test_a_bag_without_the_learners_expert_joints_is_a_clear_error() -> None:
    pendulum_bag = BAG.parent / "inverted_pendulum_expert"
    with pytest.raises(ExpertDataError, match="lacks"):
        make_env_factory(_walker_config(expert_bag=str(pendulum_bag)))()


# -- the node graph's path: RewardStream with the motion scorer ------------------------------


def _motion_stream(scorer: MotionScorer, **kw: object) -> RewardStream:
    cheetah = load_robot("half_cheetah")
    model = CorrespondenceModel.build(cheetah, cheetah, preset_params("motion"))
    config = StreamConfig(alignment=scorer.alignment, **kw)  # type: ignore[arg-type]
    return RewardStream(cheetah.joint_names, cheetah.joint_names, ModelScorer(model), config, motion=scorer)


def test_the_stream_scores_the_motion_reward_as_the_scorer_does(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    """Joint states and step results in, through `RewardStream`: the demonstration replayed scores
    r = 1 at every step, and each reward is exactly the in-process scorer's."""
    expert = ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT)
    scorer = MotionScorer(cheetah_model, expert, "window")
    rs = _motion_stream(scorer)
    names = list(scorer.state_names)
    q, v = _states(demo, cheetah_model, 1)
    bent = np.zeros(q.shape[1])
    bent[0] = 0.3  # one joint bent off the demonstration: r < 1, and still the scorer's
    for t in range(1, 80):
        for stamp, q_t, replayed in ((2 * t, q[t], True), (2 * t + 1, q[t] + bent, False)):
            assert rs.on_learner_state(stamp, names, q_t, v[t]) == []
            (out,) = rs.on_learner_step(stamp, 2, t, 1)
            r, e, k = scorer.score(1, t, q_t, v[t])
            assert (out.reward, out.expert_episode, out.expert_sample) == (r, e, k)
            assert out.distance == pytest.approx(-np.log(r))
            if replayed:
                assert out.reward == pytest.approx(1.0, abs=1e-9)
            else:
                assert out.reward < 0.999
    assert rs.counts["reward"]["published"] == 2 * 79


def test_the_stream_skips_a_learner_state_without_velocities(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    scorer = MotionScorer(cheetah_model, ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT))
    rs = _motion_stream(scorer)
    names = list(scorer.state_names)
    with pytest.raises(SampleError, match="velocity") as err:
        rs.on_learner_state(5, names, [0.0] * len(names), [])
    assert err.value.reason == "missing_velocity"
    bad_v = [0.0] * len(names)
    bad_v[2] = float("nan")
    with pytest.raises(SampleError) as err:
        rs.on_learner_state(6, names, [0.0] * len(names), bad_v)
    assert err.value.reason == "non_finite_velocity" and names[2] in str(err.value)
    assert rs.counts["learner"]["skipped"] == 2


def test_the_stream_refuses_motion_without_steps_and_window_without_motion(
    demo: Demonstration, cheetah_model: MotionModel
) -> None:
    scorer = MotionScorer(cheetah_model, ExpertMotion.from_demonstration(demo, cheetah_model, CHEETAH_DT))
    with pytest.raises(ParameterError, match="step results"):
        _motion_stream(scorer, use_steps=False)
    cheetah = load_robot("half_cheetah")
    model = CorrespondenceModel.build(cheetah, cheetah, preset_params("body"))
    with pytest.raises(ParameterError, match="window alignment is the motion reward's"):
        RewardStream(
            cheetah.joint_names, cheetah.joint_names, ModelScorer(model), StreamConfig(alignment="window")
        )
