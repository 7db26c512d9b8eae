"""The learner on a simulator of n environments (``sim_node -p num_envs:=3``): `RosVecEnv` gets one
environment per slot, steps them with one ActionBatch per vector step, takes the rewards from the
matcher's CorrespondenceRewardBatch, and rides out a simulator killed and started again."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from c4il_msgs.msg import CorrespondenceRewardBatch, StepResultBatch

from c4il_learner.ros.ros_env import INFO_STEP, RosVecEnv
from c4il_learner.ros.sim_link import STEP_QOS, LinkConfig
from c4il_learner.training.rewards import INFO_R_CORR, RewardMix
from c4il_sim.env.batch import ActionRow, SimBatch
from ros_procs import NodeProcess, ros_client, start_node

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parent.parent / "bags" / "inverted_pendulum_expert"
IDP = "InvertedDoublePendulum-v5"
N = 3
STEPS = 15  # a short time limit: episodes end and start again by themselves
SIM = {"env_id": IDP, "num_envs": N, "auto_reset": True, "max_episode_steps": STEPS, "seed": 0}
MATCHER = {"expert_bag": str(BAG), "learner_batch_topic": "/tb/step_batch", "preset": "thesis"}


def _reference_step(reference: SimBatch, latest: dict[int, Any], actions: np.ndarray) -> list[Any]:
    rows = [ActionRow(i, latest[i].episode_id, latest[i].step_id, actions[i]) for i in range(N)]
    out, refused = reference.step(rows)
    assert refused == []
    latest.update({r.env_index: r for r in out})
    return out


def _check_step(reference: SimBatch, latest: dict[int, Any], venv: RosVecEnv, actions: np.ndarray) -> int:
    """One vector step on both; returns how many episodes ended."""
    obs, _rewards, dones, infos = venv.step(actions)
    out = _reference_step(reference, latest, actions)
    finals = {r.env_index: r for r in out if r.step_id > 0}
    for i in range(N):
        final = finals[i]
        assert infos[i][INFO_STEP][1] == final.step_id  # (episode ids count the handshake's resets too)
        assert bool(dones[i]) == (final.terminated or final.truncated)
        # The observation after the step; after an auto reset, the new episode's first one.
        np.testing.assert_array_equal(obs[i], latest[i].observation.astype(np.float32))
        if dones[i]:
            np.testing.assert_array_equal(
                infos[i]["terminal_observation"], final.observation.astype(np.float32)
            )
        assert 0.0 < infos[i][INFO_R_CORR] <= 1.0
    return int(dones.sum())


def _fresh_episodes(reference: SimBatch, venv: RosVecEnv) -> dict[int, Any]:
    obs = venv.reset()
    latest = {i: reference.reset(i, 3 + i) for i in range(N)}  # RosVecEnv seeds simulator i with seed + i
    for i in range(N):
        np.testing.assert_array_equal(obs[i], latest[i].observation.astype(np.float32))
    return latest


def test_a_vec_env_over_a_simulator_of_three_environments_steps_them_as_in_process() -> None:
    with (
        start_node("sim_node", ns="/tb", params=SIM) as sim,
        start_node("matcher_node", params=MATCHER) as matcher,
        ros_client("t_batch_learner") as client,
    ):
        link = LinkConfig(namespace="/tb", num_envs=N, auto_reset=True)
        venv = RosVecEnv(client.node, IDP, RewardMix("combined"), [link], seed=3, executor=client.executor)
        assert venv.num_envs == N
        reference = SimBatch(IDP, N, 0, auto_reset=True, max_episode_steps=STEPS)
        try:
            latest = _fresh_episodes(reference, venv)
            rng = np.random.default_rng(0)
            ended = sum(
                _check_step(reference, latest, venv, rng.uniform(-1, 1, (N, 1))) for _ in range(3 * STEPS)
            )
            assert ended >= N  # every environment ended an episode and went on by itself
        finally:
            reference.close()
            venv.close()
        for proc in (sim, matcher):
            assert proc.alive(), proc.output()


def test_a_simulator_of_batches_killed_and_started_again_is_restored_environment_by_environment() -> None:
    with (
        start_node("matcher_node", params=MATCHER) as matcher,
        ros_client("t_batch_fault") as client,
    ):
        sims: list[NodeProcess] = []
        first = start_node("sim_node", ns="/tb", params=SIM)
        sims.append(first.__enter__())
        link = LinkConfig(namespace="/tb", num_envs=N, auto_reset=True, step_timeout=1.0)
        venv = RosVecEnv(client.node, IDP, RewardMix("combined"), [link], seed=3, executor=client.executor)
        second = None
        try:
            venv.reset()
            rng = np.random.default_rng(1)
            for _ in range(5):
                venv.step(rng.uniform(-1, 1, (N, 1)))
            before = [(s.episode_id, s.step_id) for s in venv.links]
            sims[0].stop(signal.SIGKILL)
            second = start_node("sim_node", ns="/tb", params=SIM)
            sims.append(second.__enter__())
            # The next steps wait for the new simulator, restore each environment, and go on.
            _obs, _rewards, _dones, infos = venv.step(rng.uniform(-1, 1, (N, 1)))
            after = [info[INFO_STEP][:2] for info in infos]
            assert after == [(e, s + 1) for e, s in before]  # the same episodes, the next step
            assert all(link.restores == 1 for link in venv.links)
            for _ in range(2 * STEPS):
                _obs, rewards, _dones, infos = venv.step(rng.uniform(-1, 1, (N, 1)))
                assert np.isfinite(rewards).all() and all(0.0 < i[INFO_R_CORR] <= 1.0 for i in infos)
        finally:
            venv.close()
            for ctx in (second, first):
                if ctx is not None:
                    ctx.__exit__(None, None, None)
        assert matcher.alive(), matcher.output()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["separate", "composed"])
def test_c4il_train_on_a_graph_of_simulators_of_batches(tmp_path: Path, mode: str) -> None:
    out = tmp_path / "run"
    cmd = [str(Path(sys.executable).parent / "c4il"), "train", "--graph", mode, "--envs-per-sim", "3"]
    cmd += ["--n-envs", "6", "--reward", "combined", "--expert-bag", str(BAG), "--timesteps", "1536"]
    cmd += ["--n-steps", "128", "--batch-size", "64", "--eval-every", "1536", "--eval-episodes", "1"]
    run = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, f"{run.stdout[-3000:]}\n{run.stderr[-2000:]}"
    # Two simulators of three environments each, every training episode rewarded by the matchers.
    log = (
        (out / "train.log").read_text()
        if mode == "composed"
        else (out / "logs" / "sim_node_1.log").read_text()
    )
    assert "3 environments (step_batch)" in log
    rows = (out / "episodes.csv").read_text().splitlines()
    column = rows[0].split(",").index("corr_return")
    assert len(rows) > 6 and all(float(row.split(",")[column]) > 0 for row in rows[1:])
    assert json.loads((out / "summary.json").read_text())["num_timesteps"] >= 1536


def test_malformed_batches_are_refused_and_counted_and_training_goes_on() -> None:
    """Batches no simulator or matcher of ours sends, injected on their topics: arrays that disagree,
    a NaN reward, an environment that does not exist. The learner refuses each (counted), stores no
    reward from them, and its next steps get their own finite rewards; every node stays up."""
    with (
        start_node("sim_node", ns="/tb", params=SIM) as sim,
        start_node("matcher_node", params=MATCHER) as matcher,
        ros_client("t_batch_malformed") as client,
    ):
        link = LinkConfig(namespace="/tb", num_envs=N, auto_reset=True, step_timeout=1.0)
        venv = RosVecEnv(client.node, IDP, RewardMix("combined"), [link], seed=3, executor=client.executor)
        try:
            venv.reset()
            rng = np.random.default_rng(2)
            _obs, _r, _d, infos = venv.step(rng.uniform(-1, 1, (N, 1)))
            episode, step = infos[0][INFO_STEP][:2]
            batch = venv.links[0].batch  # type: ignore[attr-defined]
            rogue_steps = client.node.create_publisher(StepResultBatch, "/tb/step_batch", STEP_QOS)
            rogue_rewards = client.node.create_publisher(
                CorrespondenceRewardBatch, link.reward_batch_topic, STEP_QOS
            )
            # The learner's and the matcher's subscriptions to step_batch; the learner's to rewards.
            client.wait_matched(rogue_steps, "the step batch subscribers", count=2, proc=sim)
            client.wait_matched(rogue_rewards, "the learner's reward batch subscription", proc=sim)
            bad_step = StepResultBatch(num_envs=N, env_index=[0], episode_id=[episode], step_id=[step + 1])
            bad_step.episode_index, bad_step.reward = [0], [1.0]
            bad_step.terminated, bad_step.truncated = [False], [False]
            bad_step.observation_dim, bad_step.observation = 11, [0.0] * 5  # 5 values for a row of 11
            rogue_steps.publish(bad_step)
            rogue_rewards.publish(
                CorrespondenceRewardBatch(env_index=[0, 1], episode_id=[episode], step_id=[1])
            )
            nan = CorrespondenceRewardBatch(
                env_index=[0, 9], episode_id=[episode] * 2, step_id=[step + 1] * 2
            )
            nan.reward, nan.distance = [float("nan"), 0.5], [float("nan"), 0.7]
            nan.expert_episode, nan.expert_sample = [0, 0], [0, 0]
            rogue_rewards.publish(nan)
            client.spin_until(lambda: batch.malformed >= 2, 20.0, "the learner's refusals", sim)
            refusal = "learner_batch message failed: BatchError: observation has"
            client.spin_until(lambda: refusal in matcher.output(), 20.0, "the matcher's refusal", matcher)
            slot = venv.links[0]
            assert (episode, step + 1) not in slot._results and (episode, step + 1) not in slot._rewards
            for _ in range(2 * STEPS):
                _obs, rewards, _dones, infos = venv.step(rng.uniform(-1, 1, (N, 1)))
                assert np.isfinite(rewards).all() and all(0.0 < i[INFO_R_CORR] <= 1.0 for i in infos)
            assert batch.malformed == 2
        finally:
            venv.close()
        for proc in (sim, matcher):
            assert proc.alive(), proc.output()
