"""`c4il demo`: the whole node graph, the double pendulum learning from the single pendulum.

Starts, as separate processes (the graph of ARCHITECTURE.md; ``--graph composed``: all of them in
one ``composed_graph`` process):

- ``sim_node`` in ``/learner``: InvertedDoublePendulum-v5 in lock-step mode;
- ``matcher_node``: the correspondence of the two embodiment graphs and the reward of every
  learner step, against the shipped expert demonstration (InvertedPendulum-v5) that it reads
  itself (expert sample t for learner step t; `c4il_learner.graph.commands` can put a
  ``bag_player`` in between instead);
- ``learner_node``: PPO with the combined reward (0.5 r_env + 0.5 r_corr).

When the learner has finished (or on Ctrl-C) every process is stopped, and the run folder holds
the learner's outputs, the nodes' logs, ``summary.md`` / ``summary.json`` (environment return
before and after, time balanced, how many evaluation episodes held the full 50 s, steps per
second, and one sentence saying whether the pendulum balances) and ``learning_curves.png``.
``--quick`` only checks that the graph works; its summary says so.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from c4il_learner.graph.commands import (
    GRAPH_MODES,
    LEARNER_ENV,
    SHIPPED_BAG,
    graph_commands,
    main_process,
    shipped_bag,
    start_graph,
)
from c4il_learner.graph.launch import Graph, GraphError, isolated_ros_env, launched
from c4il_learner.training.config import TrainConfig

# Budgets. The full demo's is the one after which the double pendulum balanced on every seed
# measured (docs/performance.md, "The demo's budget"); --quick only checks that the graph works.
FULL = {"timesteps": 160_000, "eval_every": 10_000, "eval_episodes": 5}
QUICK = {"timesteps": 3_000, "eval_every": 1_500, "eval_episodes": 2}
#: Environments on the demo's simulator: with 8, seeds 0-4 balanced by 150,000 steps, in half the
#: wall time of one (docs/performance.md, "The demo on a simulator of 8").
DEMO_ENVS = 8
#: PPO's rollout, in steps of all environments together (TrainConfig's n_steps for one).
ROLLOUT_STEPS = TrainConfig.n_steps
#: The demo balances when at least this many of its final evaluation episodes last the full time.
BALANCED_EPISODES = 4
#: InvertedDoublePendulum-v5's episode: 1,000 steps of 0.05 s.
EPISODE_S = 50.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick", action="store_true", help="a one-minute check that the graph works (too short to balance)"
    )
    parser.add_argument(
        "--graph",
        choices=GRAPH_MODES,
        default="separate",
        help="separate: a process per node (default); composed: every node in one process",
    )
    parser.add_argument(
        "--envs-per-sim",
        type=int,
        default=DEMO_ENVS,
        metavar="M",
        help="the simulator steps M environments, one message per vector step; PPO's rollout stays "
        f"{ROLLOUT_STEPS} steps ({ROLLOUT_STEPS} / M per environment). Default {DEMO_ENVS}; 1: one "
        "environment, the graph of the budget's seven seeds",
    )
    parser.add_argument("--timesteps", type=int, help=f"training steps (default {FULL['timesteps']:,})")
    parser.add_argument("--reward", default="combined", choices=["env", "correspondence", "combined"])
    parser.add_argument("--seed", type=int, default=0, help="seed of the learner and its simulator")
    parser.add_argument("--bag", help=f"expert demonstration bag (default: the shipped {SHIPPED_BAG})")
    parser.add_argument("--out", type=Path, help="run folder (default: runs/demo-<date>-<time>)")


def _say(text: str) -> None:
    print(f"[demo] {text}", flush=True)


def demo_commands(
    *,
    bag: Path,
    out: Path,
    reward: str,
    seed: int,
    budget: dict[str, int],
    n_envs: int = 1,
    mode: str = "separate",
    **graph: Any,
) -> dict[str, list[str]]:
    """The demo's graph (`graph_commands`) with a training budget; ``graph`` passes
    ``expert_source`` and ``auto_reset`` on."""
    learner = {
        "reward_mode": reward,
        "total_timesteps": budget["timesteps"],
        "out_dir": str(out / "learner"),
        "eval_every": budget["eval_every"],
        "eval_episodes": budget["eval_episodes"],
        "checkpoint_every": max(budget["timesteps"] // 5, 1000),
        "progress_every": budget.get("progress_every", max(budget["timesteps"] // 20, 500)),
        **({"n_steps": budget["n_steps"]} if "n_steps" in budget else {}),
    }
    return graph_commands(
        bag=bag,
        learner_params=learner,
        matcher_params={},
        seed=seed,
        n_envs=n_envs,
        mode=mode,
        params_dir=out,
        **graph,
    )


def follow(graph: Graph, learner: Any, poll: float = 0.5) -> int:
    """Echo the learner's progress lines until it exits; fail if another node dies first."""
    offset = 0
    while True:
        text = learner.log_path.read_text(errors="replace") if learner.log_path.exists() else ""
        for line in text[offset:].splitlines():
            if "[train]" in line or "[eval]" in line or "ERROR" in line or "error" in line:
                print("  " + line.split("]: ", 1)[-1], flush=True)
        offset = len(text)
        if not learner.alive():
            return int(learner.process.returncode)
        graph.check_alive(except_for=[learner.name])
        time.sleep(poll)


def _read_csv(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def untrained_return(out: Path, seed: int, episodes: int) -> dict[str, float]:
    """Environment return of the run's initial policy: PPO built as `train` builds it, untrained."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from c4il_learner.training.evaluation import evaluate

    config = TrainConfig.from_dict(json.loads((out / "learner" / "config.json").read_text()))
    env = gym.make(LEARNER_ENV)
    model = PPO("MlpPolicy", env, seed=seed, policy_kwargs={"net_arch": list(config.net_arch)}, device="cpu")

    def predict(obs: Any) -> Any:
        action, _ = model.predict(obs, deterministic=True)
        return action

    record = evaluate(predict, env, episodes, config.eval_seed, 0)
    return {
        "mean_return": record.mean_return,
        "mean_time_balanced_s": record.mean_time_balanced_s,
        "full_episodes": record.full_episodes,
        "episodes": record.episodes,
    }


def _trailing_mean(steps: list[int], values: list[float], window: int) -> list[float]:
    """Mean of the episodes that ended in the last ``window`` training steps, at every episode.

    A window of steps, not of episodes: early episodes are short and many, late ones long and
    few, and a window of episodes would lag far behind the late ones.
    """
    out, start, total, count = [], 0, 0.0, 0
    for step, value in zip(steps, values, strict=True):
        if math.isfinite(value):
            total, count = total + value, count + 1
        while steps[start] <= step - window:
            if math.isfinite(values[start]):
                total, count = total - values[start], count - 1
            start += 1
        out.append(total / count if count else math.nan)
    return out


def plot_learning_curves(out: Path, reward: str) -> Path:
    """Training returns per episode (environment, correspondence, combined) and evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = _read_csv(out / "learner" / "episodes.csv")
    evals = _read_csv(out / "learner" / "evaluations.csv")
    fig, (ax_train, ax_eval) = plt.subplots(1, 2, figsize=(12, 4.5))
    steps = [int(r["step"]) for r in episodes]
    for key, label in (
        ("env_return", "environment"),
        ("corr_return", "correspondence"),
        ("train_return", f"training ({reward})"),
    ):
        values = [float(r[key]) if r.get(key) not in (None, "") else math.nan for r in episodes]
        if any(math.isfinite(v) for v in values):
            ax_train.plot(steps, values, ".", alpha=0.3, markersize=3)
            smooth = _trailing_mean(steps, values, window=max(1, steps[-1] // 40))
            ax_train.plot(steps, smooth, label=f"{label} return", color=ax_train.lines[-1].get_color())
    ax_train.set(title="training episodes (raw returns, kept apart)", xlabel="training step", ylabel="return")
    ax_train.legend()
    if evals:
        x = [int(r["step"]) for r in evals]
        mean = [float(r["mean_return"]) for r in evals]
        std = [float(r["std_return"]) for r in evals]
        ax_eval.plot(x, mean, "o-", label="environment return (deterministic)")
        ax_eval.fill_between(
            x,
            [m - s for m, s in zip(mean, std, strict=True)],
            [m + s for m, s in zip(mean, std, strict=True)],
            alpha=0.2,
        )
        last = evals[-1]
        ax_eval.annotate(
            f"{last['full_episodes']} of {last['episodes']} episodes\nheld the full {EPISODE_S:.0f} s",
            (x[-1], mean[-1]),
            xytext=(-10, -40),
            textcoords="offset points",
            ha="right",
            arrowprops={"arrowstyle": "->"},
        )
    ax_eval.set(title="evaluation on the environment's own return", xlabel="training step", ylabel="return")
    ax_eval.legend()
    fig.suptitle("InvertedDoublePendulum-v5 learner, InvertedPendulum-v5 expert, through the ROS graph")
    fig.tight_layout()
    path = out / "learning_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def verdict(summary: dict[str, Any], quick: bool) -> str:
    """One plain sentence on what the run shows: balanced, not yet, or (``--quick``) only the graph."""
    full, episodes = summary["full_episodes_after"], summary["evaluation_episodes"]
    seconds = f"{summary['episode_s']:.0f} s"
    if quick:
        return (
            f"This was `--quick`: {summary['timesteps']:,} steps only show that the graph works (every "
            "node started, trained, evaluated and stopped); they are far too few to balance the pendulum. "
            "`make demo` trains it to balance."
        )
    if full >= BALANCED_EPISODES:
        return (
            f"The double pendulum balances: {full} of {episodes} evaluation episodes held the full {seconds}."
        )
    return (
        f"The double pendulum does not balance yet: {full} of {episodes} evaluation episodes held the full "
        f"{seconds} (the demo aims at {BALANCED_EPISODES}). The default budget balanced every seed measured; "
        'docs/performance.md ("The demo\'s budget") says how many steps that took, and how fast the '
        "graph must run."
    )


GRAPH_WORDS = {
    "separate": "a process per node (sim_node, matcher_node, learner_node)",
    "composed": "every node in one composed_graph process",
}


def write_summary(
    out: Path,
    before: dict[str, float],
    wall_s: float,
    reward: str,
    quick: bool = False,
    graph: str = "separate",
    envs_per_sim: int = 1,
) -> dict[str, Any]:
    result = json.loads((out / "learner" / "summary.json").read_text())
    final = result.get("final_evaluation") or {}
    summary = {
        "reward_mode": reward,
        "timesteps": result["num_timesteps"],
        "return_before": before["mean_return"],
        "return_after": final.get("mean_return"),
        "time_balanced_before_s": before["mean_time_balanced_s"],
        "time_balanced_after_s": final.get("mean_time_balanced_s"),
        "full_episodes_after": int(final.get("full_episodes", 0)),
        "evaluation_episodes": int(final.get("episodes", 0)),
        "episode_s": EPISODE_S,
        "best_evaluation_return": result.get("best_mean_return"),
        "training_steps_per_s": result["train_steps_per_s"],
        "wall_time_s": wall_s,
        "quick": quick,
        "graph": graph,
        "envs_per_sim": envs_per_sim,
    }
    summary["balanced"] = not quick and summary["full_episodes_after"] >= BALANCED_EPISODES
    summary["verdict"] = verdict(summary, quick)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = [
        "# C4IL demo: the double pendulum learns from the single pendulum, through the ROS graph",
        "",
        summary["verdict"],
        "",
        f"Reward: {reward}{' (0.5 r_env + 0.5 r_corr)' if reward == 'combined' else ''}; "
        f"{summary['timesteps']:,} training steps; wall time {wall_s:.0f} s.",
        f"Graph: {GRAPH_WORDS[graph]}, talking over DDS topics"
        + (f"; {envs_per_sim} environments on the simulator." if envs_per_sim > 1 else "."),
        "",
        "| | before training | after training |",
        "| --- | --- | --- |",
        f"| environment return (deterministic) | {before['mean_return']:.1f} "
        f"| {final.get('mean_return', math.nan):.1f} |",
        f"| time balanced (s) | {before['mean_time_balanced_s']:.2f} "
        f"| {final.get('mean_time_balanced_s', math.nan):.2f} |",
        f"| evaluation episodes balanced the full {EPISODE_S:.0f} s | {before['full_episodes']} of "
        f"{before['episodes']} | {summary['full_episodes_after']} of {summary['evaluation_episodes']} |",
        "",
        f"Training steps per second through the graph: {summary['training_steps_per_s']:.0f}.",
        "",
        "![learning curves](learning_curves.png)",
        "",
    ]
    (out / "summary.md").write_text("\n".join(lines))
    return summary


def run(args: argparse.Namespace) -> int:
    budget = dict(QUICK if args.quick else FULL)
    if args.timesteps is not None:
        if args.timesteps <= 0:
            raise SystemExit("c4il demo: --timesteps must be > 0")
        budget["timesteps"] = args.timesteps
        budget["eval_every"] = min(budget["eval_every"], args.timesteps)
    if not 1 <= args.envs_per_sim <= ROLLOUT_STEPS // 64:
        raise SystemExit(
            f"c4il demo: --envs-per-sim must be 1 to {ROLLOUT_STEPS // 64}; got {args.envs_per_sim}"
        )
    if args.envs_per_sim > 1:
        budget["n_steps"] = ROLLOUT_STEPS // args.envs_per_sim
    bag = Path(args.bag) if args.bag else shipped_bag()
    out = args.out or Path("runs") / datetime.now().strftime("demo-%Y%m%d-%H%M%S")
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    env = isolated_ros_env()
    _say(f"run folder {out}")
    _say(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} (discovery: {env['ROS_AUTOMATIC_DISCOVERY_RANGE']})")
    _say(f"expert {bag}; learner {LEARNER_ENV}; reward {args.reward}; {budget['timesteps']:,} steps")
    if args.envs_per_sim > 1:
        _say(f"{args.envs_per_sim} environments on one simulator, {budget['n_steps']} rollout steps each")
    if args.quick:
        _say("--quick: a one-minute check that the graph works; too few steps to balance the pendulum")
    started = time.monotonic()
    try:
        with launched(out / "logs", env) as graph:
            commands = demo_commands(
                bag=bag, out=out, reward=args.reward, seed=args.seed, budget=budget, mode=args.graph,
                envs_per_sim=args.envs_per_sim,
            )  # fmt: skip
            nodes = start_graph(graph, commands, _say)
            trainer = nodes[main_process(commands)]
            status = follow(graph, trainer)
            if status != 0:
                raise GraphError(
                    f"{trainer.name} exited with status {status}; last lines of "
                    f"{trainer.log_path}:\n{trainer.log_tail()}"
                )
        _say("every process of the graph has stopped")
    except GraphError as error:
        _say(f"failed: {error}")
        return 1
    except KeyboardInterrupt:
        _say("interrupted; every process of the graph has stopped (run it again with --out to resume)")
        return 130
    before = untrained_return(out, args.seed, budget["eval_episodes"])
    wall = time.monotonic() - started
    summary = write_summary(
        out, before, wall, args.reward, quick=args.quick, graph=args.graph, envs_per_sim=args.envs_per_sim
    )
    plot = plot_learning_curves(out, args.reward)
    _say(
        f"environment return {summary['return_before']:.1f} before -> {summary['return_after']:.1f} after; "
        f"balanced {summary['time_balanced_after_s']:.2f} s on average; "
        f"{summary['training_steps_per_s']:.0f} steps/s; {wall:.0f} s"
    )
    _say(summary["verdict"])
    _say(f"results: {out / 'summary.md'}, {plot}")
    return 0
