"""Where an Ant-v5 policy goes: per episode, how it ended, its heading and its speed.

Plays a policy (``policy.zip`` beside its ``_vecnormalize.pkl``) deterministically on seeds
1000, 1001, ... and prints, per episode: its length, the torso's height at the end (Ant-v5 ends an
episode when it leaves [0.2, 1.0] m) and its highest, the heading at the end (the torso's x axis,
in radians from the world's +x), the mean speed along that heading and along +x, and the mean
|action|. Written for docs/results/cheetah2ant_expert_start/README.md:

    .venv/bin/python scripts/ant_heading.py runs/.../policy.zip [more policies] [--episodes 10]
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

from c4il_sim.env.core import observes_contact_forces
from c4il_sim.env.policy import load_policy


def heading(quat_wxyz: np.ndarray) -> float:
    """Yaw of the body's x axis in the world (MuJoCo's quaternion order w, x, y, z)."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    # first column of the rotation matrix: the body's x axis in world coordinates
    fx, fy = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
    return math.atan2(fy, fx)


def episode(env: gym.Env, act, seed: int) -> dict[str, float]:
    obs, _ = env.reset(seed=seed)
    z, yaw, v_heading, v_x, effort = [], [], [], [], []
    while True:
        action = np.asarray(act(np.asarray(obs))).reshape(-1)
        obs, _, terminated, truncated, _ = env.step(action)
        data = env.unwrapped.data
        psi = heading(data.qpos[3:7])
        vx, vy = float(data.qvel[0]), float(data.qvel[1])
        z.append(float(data.qpos[2]))
        yaw.append(psi)
        v_heading.append(math.cos(psi) * vx + math.sin(psi) * vy)
        v_x.append(vx)
        effort.append(float(np.abs(action).mean()))
        if terminated or truncated:
            break
    return {
        "length": len(z),
        "z_end": z[-1],
        "z_max": max(z),
        "heading_end": yaw[-1],
        "v_heading": float(np.mean(v_heading)),
        "v_x": float(np.mean(v_x)),
        "abs_action": float(np.mean(effort)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", help="policy.zip files (each with its _vecnormalize.pkl)")
    parser.add_argument("--episodes", type=int, default=10, help="seeds 1000 .. 1000 + N - 1")
    args = parser.parse_args()
    print(
        "policy | seed | length | z end | z max | heading end (rad) | v heading (m/s) | v x (m/s) | |action|"
    )
    for path in args.policies:
        # a policy learned without the contact forces (27 numbers) is played without them
        forces = observes_contact_forces("Ant-v5", load_policy(path).observation_dim)
        env = gym.make("Ant-v5", include_cfrc_ext_in_observation=forces)
        obs, _ = env.reset(seed=0)
        act = load_policy(path, observation_dim=len(obs), action_dim=int(np.prod(env.action_space.shape)))
        for seed in range(1000, 1000 + args.episodes):
            e = episode(env, act, seed)
            print(
                f"{path} | {seed} | {e['length']} | {e['z_end']:.2f} | {e['z_max']:.2f} | "
                f"{e['heading_end']:+.2f} | {e['v_heading']:.2f} | {e['v_x']:.2f} | {e['abs_action']:.2f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
