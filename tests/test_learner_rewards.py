"""c4il_learner.training.rewards: reward modes, time/nearest alignment, the wrapper against the matcher's
CorrespondenceModel computed directly, and Gymnasium's/SB3's env checks on the wrapper.

Real parts: MuJoCo through c4il_sim's SimCore, the shipped expert demonstration bag, and
c4il_matcher's correspondence model of the two shipped pendulum robots.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import (
    INFO_EXPERT_EPISODE,
    INFO_EXPERT_SAMPLE,
    INFO_R_CORR,
    INFO_R_ENV,
    CorrespondenceRewardWrapper,
    ExpertTrajectories,
    RewardMix,
)
from c4il_learner.training.sim_env import SimCoreEnv, build_correspondence

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"


@pytest.fixture(scope="module")
def corr() -> tuple[Any, ExpertTrajectories, list[str]]:
    """(CorrespondenceModel, expert trajectories, learner joint order) of the shipped pair."""
    return build_correspondence(TrainConfig(reward_mode="combined", expert_bag=str(BAG)))


def _wrapped(
    corr: tuple[Any, ExpertTrajectories, list[str]], mode: str, alignment: str = "time", **kw: Any
) -> CorrespondenceRewardWrapper:
    model, expert, joints = corr
    return CorrespondenceRewardWrapper(
        SimCoreEnv("InvertedDoublePendulum-v5"),
        model,
        expert,
        RewardMix(mode, **kw),
        alignment=alignment,
        learner_joints=joints,
    )


def test_mix_modes_and_errors() -> None:
    assert RewardMix("env").combine(9.0, 0.2) == 9.0
    assert RewardMix("env").combine(9.0, None) == 9.0
    assert RewardMix("correspondence").combine(9.0, 0.2) == 0.2
    assert RewardMix("combined").combine(9.0, 0.2) == pytest.approx(0.5 * 9.0 + 0.5 * 0.2)
    assert RewardMix("combined", w_env=0.1, w_corr=2.0).combine(9.0, 0.2) == pytest.approx(0.9 + 0.4)
    with pytest.raises(ConfigError, match="needs the correspondence reward"):
        RewardMix("combined").combine(9.0, None)
    with pytest.raises(ConfigError, match="not one of"):
        RewardMix("imitation")
    with pytest.raises(ConfigError, match="finite"):
        RewardMix("combined", w_corr=float("nan"))


def test_expert_joints_follow_the_robot(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    model, expert, joints = corr
    assert expert.joint_names == tuple(model.expert.joint_names) == ("slider", "hinge")
    assert joints == ["slider", "hinge", "hinge2"]
    assert all(e.shape[1] == 2 for e in expert.episodes) and len(expert.episodes) >= 2
    with pytest.raises(ExpertDataError, match=r"joints \['elbow'\] of the expert robot are missing"):
        ExpertTrajectories.load(str(BAG), ["slider", "elbow"])
    with pytest.raises(ExpertDataError, match="cannot read"):
        ExpertTrajectories.load(str(BAG.with_name("no_such_bag")), ["slider"])


@pytest.mark.parametrize("mode", ["env", "correspondence", "combined"])
def test_step_reward_is_the_mode_of_info(corr: tuple[Any, ExpertTrajectories, list[str]], mode: str) -> None:
    """The returned reward is the mode's combination of the two rewards kept in info, and r_corr
    equals CorrespondenceModel.reward of the learner's joints and the time-aligned expert sample."""
    model, expert, _ = corr
    env = _wrapped(corr, mode, w_env=0.3, w_corr=0.7)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-0.2, 0.2, size=1))
        q_l = env.unwrapped.joint_positions()
        q_e = expert.episodes[info[INFO_EXPERT_EPISODE]][info[INFO_EXPERT_SAMPLE]]
        assert info[INFO_R_CORR] == pytest.approx(model.reward(q_l, q_e), rel=1e-12)
        assert 0.0 < info[INFO_R_CORR] <= 1.0
        expected = {
            "env": info[INFO_R_ENV],
            "correspondence": info[INFO_R_CORR],
            "combined": 0.3 * info[INFO_R_ENV] + 0.7 * info[INFO_R_CORR],
        }[mode]
        assert float(reward) == pytest.approx(expected, rel=1e-12)
        assert info[INFO_R_ENV] > 5.0  # near upright: alive bonus 10 minus small penalties
        if terminated or truncated:
            break
    env.close()


def test_time_alignment_index_cycles_and_clamps(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    _, expert, _ = corr
    n_e = len(expert.episodes)
    last = len(expert.episodes[1]) - 1
    assert expert.time_index(0, 0) == (0, 0)
    assert expert.time_index(1, 7) == (1, 7)
    assert expert.time_index(n_e + 1, 7) == (1, 7)  # expert episode cycles with the learner's count
    assert expert.time_index(1, last + 500) == (1, last)  # clamped to the episode's last sample

    env = _wrapped(corr, "combined")
    seen: list[tuple[int, int, int]] = []
    for episode in range(n_e + 1):
        # Only the first reset is seeded (as SB3 does): a seeded reset restarts the expert cycle.
        env.reset(seed=0 if episode == 0 else None)
        for t in range(1, 4):
            _, _, terminated, truncated, info = env.step(np.zeros(1))
            assert info["step_id"] == t  # SimCore's step id: the sample the expert is taken at
            seen.append((episode, info[INFO_EXPERT_EPISODE], info[INFO_EXPERT_SAMPLE]))
            assert not (terminated or truncated)
    assert seen[:3] == [(0, 0, 1), (0, 0, 2), (0, 0, 3)]
    assert seen[3] == (1, 1 % n_e, 1)
    assert seen[-1] == (n_e, 0, 3)  # episode n_e uses expert episode 0 again
    env.reset(seed=5)
    _, _, _, _, info = env.step(np.zeros(1))
    assert (info[INFO_EXPERT_EPISODE], info[INFO_EXPERT_SAMPLE]) == (0, 1)
    env.close()


def test_nearest_picks_the_best_expert_sample(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    model, expert, _ = corr
    env = _wrapped(corr, "correspondence", alignment="nearest")
    env.reset(seed=1)
    for _ in range(3):
        _, reward, _, _, info = env.step(np.array([0.5]))
    q_l = env.unwrapped.joint_positions()
    everything, _ = expert.all_samples()
    best = float(np.max(model.reward_batch(np.broadcast_to(q_l, (len(everything), 3)), everything)))
    # Candidates are the distinct states at 1e-3: the best of them is within a hair of the best of all.
    assert float(reward) == pytest.approx(best, rel=5e-3)
    assert float(reward) <= best + 1e-12
    chosen = expert.episodes[info[INFO_EXPERT_EPISODE]][info[INFO_EXPERT_SAMPLE]]
    assert float(reward) == pytest.approx(model.reward(q_l, chosen), rel=1e-12)
    reduced, index = expert.all_samples(resolution=1e-3)
    assert 1 <= len(reduced) < len(everything) and index.shape == (len(reduced), 2)
    env.close()


def test_check_env_on_the_wrapper(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    from stable_baselines3.common.env_checker import check_env

    for alignment in ("time", "nearest"):
        env = _wrapped(corr, "combined", alignment=alignment)
        check_env(env, warn=True, skip_render_check=True)
        env.close()


def test_seeded_reset_replays_the_same_rewards(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    env = _wrapped(corr, "combined")
    actions = np.random.default_rng(1).uniform(-0.3, 0.3, size=(6, 1))
    runs = []
    for _ in range(2):
        env.reset(seed=11)
        runs.append([(float(r), i[INFO_R_CORR]) for r, i in (env.step(a)[1::3] for a in actions)])
    assert runs[0] == runs[1]
    env.close()


def test_wrapper_rejects_bad_settings(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    model, expert, _ = corr
    with pytest.raises(ConfigError, match="alignment 'latest'"):
        CorrespondenceRewardWrapper(
            SimCoreEnv("InvertedDoublePendulum-v5"),
            model,
            expert,
            RewardMix("combined"),
            alignment="latest",
            learner_joints=["slider", "hinge", "hinge2"],
        )
    with pytest.raises(ConfigError, match=r"joints \['hinge3'\] of the learner robot are missing"):
        CorrespondenceRewardWrapper(
            SimCoreEnv("InvertedDoublePendulum-v5"),
            model,
            expert,
            RewardMix("combined"),
            learner_joints=["slider", "hinge", "hinge3"],
        )


def test_plain_mujoco_env_reads_joints_by_name(corr: tuple[Any, ExpertTrajectories, list[str]]) -> None:
    """Without SimCore the wrapper reads the joints from the MuJoCo model by name."""
    import gymnasium as gym

    model, expert, joints = corr
    env = CorrespondenceRewardWrapper(
        gym.make("InvertedDoublePendulum-v5"), model, expert, RewardMix("combined"), learner_joints=joints
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    qpos = env.unwrapped.data.qpos
    q_e = expert.episodes[0][1]
    assert info[INFO_R_CORR] == pytest.approx(model.reward(np.asarray(qpos[:3]), q_e), rel=1e-12)
    env.close()
