"""Train an expert policy with stable-baselines3 PPO and check that it solves its environment.

The expert that made the shipped demonstration (``bags/inverted_pendulum_expert.zip``) came from::

    python -m c4il_sim.train_expert --env InvertedPendulum-v5 --steps 60000 --seed 0 \
        --out bags/inverted_pendulum_expert.zip

``--evaluate POLICY`` only evaluates a saved policy (any SB3 PPO zip, with its
``NAME_vecnormalize.pkl`` when it was trained on normalised observations, as ``c4il train`` writes)::

    python -m c4il_sim.train_expert --env HalfCheetah-v5 --evaluate bags/half_cheetah_expert.zip --target 1500

Training is single-threaded on purpose (torch and BLAS threads pinned to 1: faster for these
small networks, and fair to other work on the machine). The saved file is an ordinary SB3 zip
(``PPO.load`` reads it; ``c4il record --policy`` and ``sim_node``'s policy parameter take it).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from c4il_sim.env.core import SUPPORTED_ENVS, SimCore, observes_contact_forces
from c4il_sim.env.policy import load_policy
from c4il_sim.errors import PolicyError


@dataclass(frozen=True)
class Evaluation:
    """Deterministic returns of a policy.

    :param seeds: the reset seed of each evaluation episode.
    :param returns: the environment's return of each episode.
    :param lengths: the number of steps of each episode.
    """

    seeds: tuple[int, ...]
    returns: tuple[float, ...]
    lengths: tuple[int, ...]

    @property
    def mean_return(self) -> float:
        """Mean of `returns`."""
        return sum(self.returns) / len(self.returns)


def evaluate(
    policy: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    env_id: str,
    seeds: Sequence[int],
    contact_forces: bool = True,
) -> Evaluation:
    """Run one episode per seed in a `SimCore` and collect returns and lengths.

    :param policy: observation (observation_dim,) -> action (action_dim,), e.g. `load_policy`'s.
    :param contact_forces: whether the observation holds the contact forces (`SimCore`).
    """
    returns, lengths = [], []
    with SimCore(env_id, contact_forces=contact_forces) as core:
        for seed in seeds:
            obs = core.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                outcome = core.step(policy(obs))
                total += outcome.reward
                obs, done = outcome.observation, outcome.done
            returns.append(total)
            lengths.append(core.step_id)
    return Evaluation(tuple(seeds), tuple(returns), tuple(lengths))


def train(env_id: str, steps: int, seed: int, out: Path) -> None:
    """Train PPO (MlpPolicy, SB3 defaults: [64, 64] networks) for ``steps`` steps; save to ``out``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(1)
    with SimCore(env_id, seed=seed) as core:
        model = PPO("MlpPolicy", core.env, seed=seed, device="cpu", verbose=0)
        # SB3's default logger makes an empty temporary folder per run even when it writes nothing.
        model.set_logger(Logger(folder=None, output_formats=[]))
        model.learn(total_timesteps=steps, progress_bar=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: train, save, evaluate deterministically, report; 1 if it does not solve."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    parser = argparse.ArgumentParser(
        prog="python -m c4il_sim.train_expert", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--env", default="InvertedPendulum-v5", choices=SUPPORTED_ENVS)
    parser.add_argument("--steps", type=int, default=60_000, help="PPO training steps (default 60000)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--out", type=Path, default=None, help="where to save the SB3 zip")
    parser.add_argument(
        "--evaluate", type=Path, default=None, metavar="POLICY", help="only evaluate this saved policy"
    )
    parser.add_argument(
        "--eval-seeds",
        type=int,
        default=10,
        help="deterministic evaluation episodes, seeds 1000.. (default 10)",
    )
    parser.add_argument(
        "--target",
        type=float,
        default=1000.0,
        help="return every evaluation episode must reach (default 1000)",
    )
    args = parser.parse_args(argv)
    if (args.out is None) == (args.evaluate is None):
        parser.error("give --out (train, then evaluate) or --evaluate POLICY (evaluate only)")
    if args.evaluate is not None:
        out = args.evaluate
    else:
        out = args.out if args.out.suffix == ".zip" else args.out.with_suffix(".zip")
        if out.exists():
            print(f"train_expert: {out} exists already; choose another --out or delete it", file=sys.stderr)
            return 2
        print(f"training PPO on {args.env} for {args.steps} steps (seed {args.seed})...", flush=True)
        train(args.env, args.steps, args.seed, out)
    # Evaluate the saved file, deterministically: exactly what `c4il record --policy` will run.
    try:
        policy = load_policy(out, deterministic=True)
    except PolicyError as exc:
        print(f"train_expert: {exc}", file=sys.stderr)
        return 2
    # A policy learned without Ant's contact forces is played without them.
    contact_forces = observes_contact_forces(args.env, policy.observation_dim)
    result = evaluate(policy, args.env, range(1000, 1000 + args.eval_seeds), contact_forces)
    print(f"{'evaluated' if args.evaluate is not None else 'saved'} {out} ({out.stat().st_size} bytes)")
    print(f"deterministic returns on seeds {list(result.seeds)}: {[round(r, 1) for r in result.returns]}")
    print(f"episode lengths: {list(result.lengths)}; mean return {result.mean_return:.1f}")
    if min(result.returns) < args.target:
        print(
            f"train_expert: not solved (every return must reach {args.target}); train longer", file=sys.stderr
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
