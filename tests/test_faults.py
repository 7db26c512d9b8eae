"""Faults injected into a running graph of real processes: nodes killed (SIGKILL) and started
again while a learner steps or trains. The learner says what it waits for, rides the outage out,
puts a restarted simulator back where it was, and never takes one step's reward for another's."""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json
import re
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from c4il_learner.ros.ros_env import INFO_STEP, RosVecEnv
from c4il_learner.ros.sim_link import LinkConfig
from c4il_learner.training.rewards import INFO_R_CORR, RewardMix
from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.presets import PRESETS
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_sim.demonstrations.bags import read_demonstration
from c4il_sim.demonstrations.playback import lockstep_sample
from ros_procs import NodeProcess, ros_client, start_node

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
IDP = "InvertedDoublePendulum-v5"
SIM = {"env_id": IDP, "mode": "lockstep", "seed": 0, "auto_reset": True}
MATCHER = {"expert_bag": str(BAG), "alignment": "time", "status_period": 0.2}
# The graph's processes talk over UDP on loopback (no shared memory): Fast DDS 2.14's shared-memory
# transport can lose every message to a process restarted after a SIGKILL (see the profile), an
# upstream defect these tests would otherwise hit about once in 25 runs.
UDP_LOOPBACK = {
    "FASTRTPS_DEFAULT_PROFILES_FILE": str(Path(__file__).parent / "data" / "fastdds" / "udp_loopback.xml"),
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
}


class Restartable:
    """A node process that can be killed and started again under the same name."""

    def __init__(self, stack: contextlib.ExitStack, executable: str, **kwargs: Any) -> None:
        self.stack, self.executable, self.kwargs = stack, executable, kwargs
        self.generations: list[NodeProcess] = []
        self.start()

    def start(self) -> None:
        node = start_node(self.executable, env=UDP_LOOPBACK, **self.kwargs)
        self.generations.append(self.stack.enter_context(node))

    def kill(self) -> None:
        self.generations[-1].stop(signal.SIGKILL)

    def restart_later(self, delay: float) -> threading.Timer:
        """Kill now, start again ``delay`` s later (while the learner is waiting)."""
        self.kill()
        timer = threading.Timer(delay, self.start)
        timer.start()
        return timer

    def output(self) -> str:
        return "\n".join(p.output() for p in self.generations)


@contextlib.contextmanager
def graph(num_envs: int = 1) -> Iterator[tuple[Restartable, Restartable]]:
    """A simulator and its matcher; ``num_envs`` > 1: a simulator of batches and a matcher of them."""
    sim_params, matcher_params = dict(SIM), dict(MATCHER)
    if num_envs > 1:
        sim_params["num_envs"] = num_envs
        matcher_params["learner_batch_topic"] = "/learner/step_batch"
    with contextlib.ExitStack() as stack:
        sim = Restartable(stack, "sim_node", ns="/learner", params=sim_params)
        matcher = Restartable(stack, "matcher_node", params=matcher_params)
        yield sim, matcher


def _q_of(obs: np.ndarray) -> np.ndarray:
    """InvertedDoublePendulum-v5's joint positions from its observation (x, sin, sin, cos, cos, ...)."""
    return np.array([obs[0], np.arctan2(obs[1], obs[3]), np.arctan2(obs[2], obs[4])])


StepLog = list[tuple[tuple[int, int, int], np.ndarray, float]]
FAULT_LINK = LinkConfig(step_timeout=1.0, service_timeout=30.0, auto_reset=True, outage_timeout=120.0)


def _reset_env(client: Any, num_envs: int = 1) -> RosVecEnv:
    """The learner's side over the graph's one simulator, reset: correspondence reward only."""
    link = dataclasses.replace(FAULT_LINK, num_envs=num_envs)
    env = RosVecEnv(client.node, IDP, RewardMix("correspondence"), [link], seed=0, executor=client.executor)
    env.reset()
    return env


def _run(env: RosVecEnv, rng: np.random.Generator, n: int, *steps: StepLog) -> None:
    """``n`` random vector steps, each environment's logged in its ``steps`` as (ids, observation
    it ended in, r_corr)."""
    for _ in range(n):
        obs, _r, _done, infos = env.step(rng.uniform(-0.3, 0.3, size=(len(steps), 1)))
        for i, log in enumerate(steps):
            terminal = infos[i].get("terminal_observation")
            log.append((infos[i][INFO_STEP], obs[i] if terminal is None else terminal, infos[i][INFO_R_CORR]))


def _assert_own_steps(steps: StepLog) -> None:
    """Each reward is the one of its own step: the learner's state (from its observation) against
    the expert sample the time alignment gives for its (episode_index, step). Steps follow on inside
    each episode: a restarted simulator continued the learner's episode."""
    model = CorrespondenceModel.build(
        load_robot("inverted_double_pendulum"), load_robot("inverted_pendulum"), PRESETS["body"]
    )
    demo = read_demonstration(BAG)
    lengths = [len(e) for e in demo.episodes]
    for (episode_id, step_id, episode_index), obs, r_corr in steps:
        position, index = lockstep_sample(lengths, episode_index, step_id)
        expected = model.reward(
            _q_of(np.asarray(obs, dtype=np.float64)), demo.episodes[position].positions[index]
        )
        assert r_corr == pytest.approx(expected, rel=1e-5, abs=1e-7), (episode_id, step_id)
    for (a, _o, _r), (b, _o2, _r2) in itertools.pairwise(steps):
        assert b[:2] == (a[0], a[1] + 1) or (b[0] > a[0] and b[1] == 1), (a, b)


@pytest.mark.parametrize("num_envs", [1, 3], ids=["one_env", "batch_of_3"])
def test_every_reward_is_its_own_steps_across_a_killed_matcher_and_simulator(num_envs: int) -> None:
    """Also for a simulator of batches and its matcher (one message per vector step each way):
    every environment is restored where it was, and each of its rewards is its own step's."""
    rng = np.random.default_rng(0)
    steps: list[StepLog] = [[] for _ in range(num_envs)]
    with graph(num_envs) as (sim, matcher), ros_client("t_faults") as client:
        env = _reset_env(client, num_envs)
        _run(env, rng, 60, *steps)
        timers = [matcher.restart_later(2.0)]
        _run(env, rng, 60, *steps)
        timers.append(sim.restart_later(2.0))
        _run(env, rng, 60, *steps)
        for timer in timers:
            timer.join()
        env.close()
    for i, log in enumerate(steps):
        assert len(log) == 180
        assert env.links[i].restores >= 1, sim.output()
        _assert_own_steps(log)
    restored = re.findall(r"restored (?:environment (\d+)'s )?episode", sim.output())
    assert {int(i or 0) for i in restored} == set(range(num_envs)), sim.output()


def test_a_simulator_replaced_while_its_step_waits_for_the_matcher_is_restored() -> None:
    """The matcher is down, so the learner holds the step's StepResult and waits for its reward;
    meanwhile the simulator is killed and started again (it lost the episode: re-sent actions are
    stale to it). The learner must restore it, though no StepResult is missing."""
    rng = np.random.default_rng(1)
    steps: StepLog = []
    with graph() as (sim, matcher), ros_client("t_faults_replaced") as client:
        env = _reset_env(client)
        _run(env, rng, 5, steps)
        matcher.kill()
        sim_restart = threading.Timer(2.0, lambda: sim.restart_later(1.0).join())
        matcher_back = threading.Timer(6.0, matcher.start)
        sim_restart.start()
        matcher_back.start()
        _run(env, rng, 15, steps)
        sim_restart.join()
        matcher_back.join()
        env.close()
    assert len(steps) == 20
    assert env.links[0].restores >= 1, sim.output()
    _assert_own_steps(steps)


def test_learner_node_trains_through_killed_nodes(tmp_path: Path) -> None:
    """A learner_node training for real while its bag_player, matcher and simulator are killed
    and started again, one after the other: it finishes, with every step counted."""
    out = tmp_path / "run"
    player = {"bag": str(BAG), "mode": "lockstep"}
    learner = {
        "reward_mode": "combined", "total_timesteps": 1536, "n_steps": 128, "batch_size": 64,
        "n_epochs": 1, "eval_every": 100000, "checkpoint_every": 512, "progress_every": 128,
        "out_dir": str(out), "sim_auto_reset": True, "step_timeout": 1.0, "outage_timeout": 120.0,
    }  # fmt: skip
    with contextlib.ExitStack() as stack:
        sim = Restartable(stack, "sim_node", ns="/learner", params=SIM)
        bag_player = Restartable(stack, "bag_player", params=player)
        matcher = Restartable(stack, "matcher_node", params={"alignment": "time", "status_period": 0.2})
        trainer = stack.enter_context(start_node("learner_node", params=learner, env=UDP_LOOPBACK))
        done = 0
        for node in (bag_player, matcher, sim):
            # Each fault lands in the middle of training: after the next progress line.
            done += 256
            trainer_wait_for_progress(trainer, done, lambda: graph_output(sim, bag_player, matcher))
            node.restart_later(2.0).join()
        assert trainer.wait(timeout=300) == 0, trainer.output() + graph_output(sim, bag_player, matcher)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_timesteps"] >= 1536
    log = trainer.output()
    assert "waiting" in log and "for the graph" in log and "training goes on" in log
    # The simulator's outage ends one of two ways, by timing: killed inside an episode, the new one
    # is restored at the learner's step; killed as an episode ended, the next episode is reset.
    assert "simulator restored at episode" in log or "resetting it through its service" in log, log


def graph_output(*nodes: Restartable) -> str:
    """What every generation of the graph's nodes printed, for a failure message."""
    return "".join(f"\n--- {node.executable} ---\n{node.output()}" for node in nodes)


def trainer_wait_for_progress(trainer: NodeProcess, steps: int, graph_log: Callable[[], str]) -> None:
    """Until the learner's progress lines reach ``steps`` (the learner must stay alive)."""
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        assert trainer.alive(), trainer.output() + graph_log()
        marks = [int(m) for m in re.findall(r"\[train\] step\s+(\d+)/", trainer.output())]
        if marks and max(marks) >= steps:
            return
        time.sleep(0.1)
    raise AssertionError(f"no progress to step {steps}: {trainer.output()}{graph_log()}")
