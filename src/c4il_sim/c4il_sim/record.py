"""`c4il record`: run an expert policy in-process and write its joint states to one rosbag2 bag.

    c4il record --env InvertedPendulum-v5 --policy bags/inverted_pendulum_expert.zip \
        --episodes 5 --out bags/inverted_pendulum_expert

Episode k (1-based) is reset with seed ``--seed + k - 1``; actions are the policy's deterministic
ones, so the same command records the same trajectories (only the bag's wall-clock stamps
differ). The bag's layout and metadata are described in `c4il_sim.demonstrations.bags`. Nothing appears at
``--out`` until the bag is complete; an existing ``--out`` is refused.
"""

from __future__ import annotations

import argparse
import hashlib
import signal
import sys
import time
from pathlib import Path
from types import FrameType

from c4il_sim.demonstrations.demonstration import DEFAULT_TOPIC, RecordingInfo
from c4il_sim.demonstrations.rosbag2_storage import STORAGES
from c4il_sim.demonstrations.writer import DemonstrationWriter
from c4il_sim.env.ids import SUPPORTED_ENVS
from c4il_sim.errors import SimError


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the options of `c4il record` to ``parser``."""
    parser.add_argument("--env", required=True, help=f"environment id, one of {', '.join(SUPPORTED_ENVS)}")
    parser.add_argument("--policy", required=True, type=Path, help="the expert: a stable-baselines3 zip")
    parser.add_argument("--episodes", type=int, default=5, help="episodes to record (default 5)")
    parser.add_argument("--out", required=True, type=Path, help="the bag folder to create (must not exist)")
    parser.add_argument("--seed", type=int, default=0, help="reset seed of the first episode (default 0)")
    parser.add_argument("--storage", choices=STORAGES, default="mcap", help="rosbag2 storage (default mcap)")
    parser.add_argument(
        "--topic", default=DEFAULT_TOPIC, help=f"JointState topic name (default {DEFAULT_TOPIC})"
    )
    parser.add_argument(
        "--joint-names",
        help="names to record the joints under, comma-separated, in the environment's joint order "
        "(default: the environment's own names; e.g. the joint names of a robot's URDF)",
    )
    parser.add_argument(
        "--max-steps", type=int, default=None, help="time limit per episode in steps (default: the env's own)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            digest.update(block)
    return digest.hexdigest()


def _terminate(signum: int, _frame: FrameType | None) -> None:
    # SIGTERM unwinds like an error, so the writer drops its temporary bag on the way out.
    raise SystemExit(128 + signum)


def run(args: argparse.Namespace) -> int:
    """Record; returns 0 on success, 2 for bad arguments, 1 when recording failed."""
    out: Path = args.out
    if out.exists():
        print(f"c4il record: --out {out} exists already; choose a new name or delete it", file=sys.stderr)
        return 2
    if args.episodes < 1:
        print(f"c4il record: --episodes must be at least 1, got {args.episodes}", file=sys.stderr)
        return 2
    if args.seed < 0:
        print(f"c4il record: --seed must be non-negative, got {args.seed}", file=sys.stderr)
        return 2
    if not args.policy.is_file() and not args.policy.with_name(args.policy.name + ".zip").is_file():
        print(f"c4il record: --policy {args.policy} is not a file (expected an SB3 zip)", file=sys.stderr)
        return 2
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _record(args)
    except SimError as err:
        print(f"c4il record: {err}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)


def _record(args: argparse.Namespace) -> int:
    from c4il_sim.env.core import SimCore, observes_contact_forces
    from c4il_sim.env.policy import load_policy

    say = (lambda _text: None) if args.quiet else (lambda text: print(text, flush=True))
    # A policy learned without Ant's contact forces is played without them.
    policy = load_policy(args.policy, deterministic=True)
    contact_forces = observes_contact_forces(args.env, policy.observation_dim)
    with SimCore(
        args.env, seed=args.seed, max_episode_steps=args.max_steps, contact_forces=contact_forces
    ) as core:
        policy.check_fits(core.observation_dim, core.action_dim, str(args.policy))
        import torch

        torch.set_num_threads(1)  # tiny networks: one thread is faster and leaves the other cores alone
        dt_ns = round(core.dt * 1e9)
        info = RecordingInfo(
            env_id=args.env,
            seed=args.seed,
            policy=str(args.policy),
            policy_sha256=_sha256(args.policy),
            dt=core.dt,
            deterministic=True,
            recorder="c4il record",
        )
        command = (
            f"c4il record --env {args.env} --policy {args.policy} --episodes {args.episodes} "
            f"--out {args.out} --seed {args.seed} --storage {args.storage}"
            + (f" --max-steps {args.max_steps}" if args.max_steps is not None else "")
        )
        names = list(core.joint_names)
        if args.joint_names:
            names = [n.strip() for n in str(args.joint_names).split(",") if n.strip()]
            if len(names) != len(core.joint_names):
                raise SimError(
                    f"--joint-names gives {len(names)} names; {args.env} has {len(core.joint_names)} "
                    f"joints {list(core.joint_names)}"
                )
            command += f" --joint-names {','.join(names)}"
        if args.topic != DEFAULT_TOPIC:
            command += f" --topic {args.topic}"
        say(f"recording {args.episodes} episode(s) of {args.env} with {args.policy} -> {args.out}")
        start = time.time_ns()
        sample = 0
        writer = DemonstrationWriter(
            args.out,
            names,
            topic=args.topic,
            storage=args.storage,
            info=info,
            custom_data={"c4il.command": command},
        )
        with writer:
            for k in range(1, args.episodes + 1):
                seed = args.seed + k - 1
                obs = core.reset(seed=seed)
                writer.start_episode(seed=seed)
                # Stamps on one continuous clock at the environment's rate: a realtime replay
                # then runs at the simulated speed, episode after episode.
                writer.add_sample(start + sample * dt_ns, core.joint_positions(), core.joint_velocities())
                sample += 1
                total = 0.0
                while True:
                    outcome = core.step(policy(obs))
                    if outcome.diverged:
                        say(f"  episode {k}: the simulation diverged at step {core.step_id}; episode cut")
                        break
                    total += outcome.reward
                    obs = outcome.observation
                    writer.add_sample(start + sample * dt_ns, core.joint_positions(), core.joint_velocities())
                    sample += 1
                    if outcome.done:
                        break
                writer.end_episode(
                    total_return=total, terminated=outcome.terminated, truncated=outcome.truncated
                )
                end = "terminated" if outcome.terminated else "truncated"
                steps = core.step_id
                say(f"  episode {k}/{args.episodes} (seed {seed}): {steps} steps, return {total:.1f}, {end}")
    size = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
    say(f"wrote {args.out}: {sample} joint states, {size / 1024:.0f} KiB ({args.storage})")
    return 0


def main() -> int:
    """Stand-alone entry (``python -m c4il_sim.record``), the same as `c4il record`."""
    parser = argparse.ArgumentParser(prog="c4il record", description=__doc__.split("\n")[0])
    configure(parser)
    return run(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
