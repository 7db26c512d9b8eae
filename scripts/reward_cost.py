"""Wall-clock cost of each training reward per environment step, on both experiments' pairs.

    .venv/bin/python scripts/reward_cost.py [--steps 3000] > docs/results/reward_cost.md

Measured in one process on one core, the same steps for every reward:

- ``env``: the simulator's step alone (`SimCoreEnv`, random actions);
- ``correspondence``: what `CorrespondenceRewardWrapper` adds to each of those steps: the expert
  sample of the step (``time`` alignment) and r_corr of the learner's joint positions against it
  (forward kinematics of both robots, d_C); ``combined`` costs the same;
- ``gw``: GWIL's coupling of one episode of the learner's states (those same steps, cut into
  episodes of the given length) against an expert episode, divided by the episode's length
  (``gw_combined`` costs the same). The first coupling is left out (imports, caches).

PPO's own work per step (the policy, the updates) comes on top of every reward alike; the
experiments' tables give the training steps per second of each mode.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from c4il_learner.experiments.kinds import KINDS
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.gw_relabel import expert_states
from c4il_learner.training.gw_reward import gw_rewards
from c4il_learner.training.rewards import CorrespondenceRewardWrapper, RewardMix
from c4il_learner.training.sim_env import SimCoreEnv, build_correspondence


def _steps(env: SimCoreEnv, n: int, seed: int) -> tuple[float, list[np.ndarray], list[np.ndarray]]:
    """Seconds per step over ``n`` random steps, the observations and the joint positions."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    low, high = env.action_space.low, env.action_space.high
    observations, positions = [], []
    elapsed = 0.0
    for _ in range(n):
        started = time.perf_counter()
        obs, _, terminated, truncated, _ = env.step(rng.uniform(low, high))
        elapsed += time.perf_counter() - started
        observations.append(np.asarray(obs, dtype=np.float64))
        positions.append(env.joint_positions())
        if terminated or truncated:
            env.reset()
    return elapsed / n, observations, positions


def main() -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="environment steps per measurement")
    args = parser.parse_args()
    print("| pair | reward | cost per step | against env |")
    print("| --- | --- | --- | --- |")
    for name, kind in KINDS.items():
        config = TrainConfig.from_dict(
            {**kind.base_config, "expert_bag": kind.expert_bag, "reward_mode": "correspondence"}
        )
        env = SimCoreEnv(config.env_id)
        plain, observations, positions = _steps(env, args.steps, 0)
        model, expert, joints = build_correspondence(config)
        wrapped = CorrespondenceRewardWrapper(
            env, model, expert, RewardMix("correspondence"), learner_joints=joints
        )
        order = np.asarray([env.joint_names.index(j) for j in joints], dtype=np.intp)
        wrapped.episode = 0
        started = time.perf_counter()
        for t, q in enumerate(positions):
            wrapped.step_in_episode = t % 1000 + 1
            wrapped.correspondence(q[order])
        corr = (time.perf_counter() - started) / len(positions)
        print(f"| {name} | env | {plain * 1e3:.3f} ms | 1.00 |")
        print(f"| {name} | correspondence (r_corr) | +{corr * 1e3:.3f} ms | {(plain + corr) / plain:.2f} |")
        gw_expert = expert_states(kind.expert_bag, drop_positions=config.gw_drop_positions)
        states = np.stack(observations)
        for length in (50, 200, 1000):
            costs = []
            for k, start in enumerate(range(0, len(states) - length + 1, length)):
                result = gw_rewards(gw_expert[k % len(gw_expert)], states[start : start + length])
                costs.append(result.seconds / length)
            per_step = float(np.median(costs[1:] or costs))
            print(
                f"| {name} | gw (episodes of {length} steps, {config.gw_max_states} states kept) "
                f"| +{per_step * 1e3:.3f} ms | {(plain + per_step) / plain:.2f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
