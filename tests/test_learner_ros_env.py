"""The learner through the ROS graph: the Gymnasium adapter over real nodes, learner_node's
timeouts, and resuming after the learner process is killed."""

from __future__ import annotations

import csv
import json
import signal
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import pytest
from c4il_msgs.msg import StepResult
from stable_baselines3.common.env_checker import check_env

from c4il_learner.ros.ros_env import RosEnv, RosVecEnv
from c4il_learner.ros.sim_link import LinkConfig, RosTimeoutError, SimLink
from c4il_learner.training.rewards import INFO_R_ENV, RewardMix
from c4il_sim.env.core import SimCore
from ros_procs import ros_client, start_node, wait_for

pytestmark = pytest.mark.ros

IDP = "InvertedDoublePendulum-v5"


def sim_params(seed: int = 0) -> dict[str, object]:
    return {"env_id": IDP, "mode": "lockstep", "seed": seed}


def test_ros_env_passes_check_env_and_matches_the_simulator_in_process() -> None:
    with (
        start_node("sim_node", ns="/t_env", params=sim_params()) as sim,
        ros_client("t_env_learner") as client,
    ):
        # The test's own (Python) executor: nothing of the env outlives the client.
        env = RosEnv(client.node, IDP, RewardMix("env"), LinkConfig(namespace="/t_env"), client.executor)
        check_env(env)
        # The same seed and actions through the graph and in process give the same trajectory.
        core = SimCore(IDP)
        obs, _ = env.reset(seed=7)
        np.testing.assert_allclose(obs, core.reset(seed=7), rtol=1e-6)
        rng = np.random.default_rng(0)
        for _ in range(30):
            action = rng.uniform(-1, 1, size=1)
            obs, reward, terminated, truncated, info = env.step(action)
            expected = core.step(action)
            np.testing.assert_allclose(obs, expected.observation, rtol=1e-5, atol=1e-6)
            assert reward == pytest.approx(expected.reward) == pytest.approx(info[INFO_R_ENV])
            assert terminated == expected.terminated
            if terminated or truncated:
                break
        assert sim.alive()


def test_vec_env_steps_several_simulators_and_resets_finished_ones() -> None:
    with (
        start_node("sim_node", ns="/t_vec0", params=sim_params()),
        start_node("sim_node", ns="/t_vec1", params=sim_params()),
        ros_client("t_vec_learner") as client,
    ):
        links = [LinkConfig(namespace="/t_vec0"), LinkConfig(namespace="/t_vec1")]
        venv = RosVecEnv(client.node, IDP, RewardMix("env"), links, seed=3, executor=client.executor)
        obs = venv.reset()
        assert obs.shape == (2, 9)
        np.testing.assert_allclose(obs[0], SimCore(IDP).reset(seed=3), rtol=1e-5)
        finished = 0
        for _ in range(60):
            obs, rewards, dones, infos = venv.step(np.ones((2, 1)))  # full push: falls within a few steps
            assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
            for i in np.flatnonzero(dones):
                finished += 1
                assert "terminal_observation" in infos[i]
        assert finished >= 2, "a constant push should end episodes on both simulators"


def _result(episode: int, step: int, *, truncated: bool = False) -> StepResult:
    msg = StepResult(episode_id=episode, step_id=step, truncated=truncated)
    msg.observation = [0.0] * 9
    return msg


@pytest.mark.parametrize("length", [10, 64, 65, 300])
def test_a_self_reset_episode_survives_the_end_of_a_long_one(length: int) -> None:
    # A simulator with auto_reset publishes its episode's last step and, at once, the next
    # episode's step 0; both can be delivered before the learner takes the last step. Taking it
    # must not drop the new episode as an old step (it did for episodes longer than the buffer,
    # and the learner then waited a step_timeout for a step 0 it had thrown away).
    with ros_client("t_link_learner") as client:
        link = SimLink(client.node, LinkConfig(namespace="/t_link", auto_reset=True), needs_reward=False)
        link.episode_id, link.step_id = 4, length - 1
        link._on_result(_result(4, length, truncated=True))
        link._on_result(_result(5, 0))
        assert link.step_ready()
        assert link.take_step().truncated
        assert link.next_episode_ready(), f"episode 5 step 0 was dropped after a {length}-step episode"
        link.take_next_episode()
        assert (link.episode_id, link.step_id) == (5, 0)
        # Steps of an episode that is over are still forgotten.
        link._on_result(_result(4, length - 3))
        link._forget_old()
        assert not link._results


def test_step_fails_with_the_topic_named_when_the_simulator_stops() -> None:
    with ros_client("t_stop_learner") as client:
        with start_node("sim_node", ns="/t_stop", params=sim_params()) as sim:
            env = RosEnv(
                client.node,
                IDP,
                RewardMix("env"),
                LinkConfig(namespace="/t_stop", step_timeout=1.0, outage_timeout=3.0),
                client.executor,
            )
            env.reset(seed=0)
            env.step(np.zeros(1))
            sim.stop()
        with pytest.raises(RosTimeoutError, match=r"/t_stop/step_result.*episode \d+ step 2"):
            env.step(np.zeros(1))


def test_learner_node_without_simulator_fails_within_its_timeout_naming_the_topic(tmp_path: Path) -> None:
    params = {"out_dir": str(tmp_path / "run"), "namespaces": "['/nobody']", "service_timeout": 2.0}
    with start_node("learner_node", params=params) as learner:
        status = learner.wait(timeout=60)
    assert status == 1, learner.output()
    assert "/nobody/action" in learner.output()
    assert "Traceback" not in learner.output()


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("executable", ["learner_node", "composed_graph"])
def test_killed_learner_node_resumes_from_its_last_checkpoint(tmp_path: Path, executable: str) -> None:
    """Separate (the learner against a sim_node process) and composed (one process holding the
    learner, its sim_node and its matcher): killed, restarted, resumed."""
    out = tmp_path / "run"
    params = {
        "out_dir": str(out),
        "namespaces": "['/t_resume']",
        "total_timesteps": 3072,
        "n_steps": 256,
        "checkpoint_every": 512,
        "eval_every": 100000,
        "eval_episodes": 1,
    }
    simulator = (
        start_node("sim_node", ns="/t_resume", params=sim_params())
        if executable == "learner_node"
        else nullcontext()
    )
    if executable == "composed_graph":
        params["env_id"] = IDP  # -p is for every node of the process: the learner's and its sim's
    with simulator:
        with start_node(executable, params=params) as first:
            latest = out / "checkpoints" / "latest.json"
            wait_for(lambda: latest.exists(), 120, "the first checkpoint", proc=first)
            checkpoint_step = json.loads(latest.read_text())["num_timesteps"]
            first.stop(signal.SIGKILL)
        rows_before = _rows(out / "episodes.csv")
        assert not (out / "summary.json").exists()

        with start_node(executable, params=params) as second:
            assert second.wait(timeout=180) == 0, second.output()
        assert "resuming from the checkpoint at step" in second.output()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_timesteps"] >= 3072
    rows_after = _rows(out / "episodes.csv")
    # What was written up to the checkpoint is kept, and the step count goes on from there.
    kept = [r for r in rows_before if int(r["step"]) <= checkpoint_step]
    assert rows_after[: len(kept)] == kept
    steps = [int(r["step"]) for r in rows_after]
    assert steps == sorted(steps), "episode rows must not repeat or go back in steps"
    assert steps[-1] > checkpoint_step
