"""`c4il bench-graph`: PPO training through the node graph against `c4il train` in one process,
same environment, reward and settings, measured in one run.

For every number of simulators n (``--n-envs 1,2,4``) it trains once in process and once per graph
mode (``--modes separate,composed``: every node its own process, or all in one `composed_graph`),
each with evaluation off so that only training is timed, and reports:

- training steps/s (the run's own ``train_steps_per_s``, wall time of training) and the ratio of
  each graph mode to in process at the same n (a DummyVecEnv; with ``--subproc`` also to a
  SubprocVecEnv, whose workers step on every core, as the graph's processes do);
- CPU per training step of every process (user + system time between the first and the last
  progress line, so start-up is left out), and in all;
- the graph's step latency, action sent to every result and reward received (median, p99).

``--json`` prints the same as one JSON object. Speed is never asserted anywhere: the figures are
for a person (``docs/performance.md`` holds the latest), and ``make test`` only runs ``--quick``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from c4il_learner.commands.demo import demo_commands
from c4il_learner.graph.commands import LEARNER_ENV, main_process, shipped_bag, start_graph
from c4il_learner.graph.launch import Graph, GraphError, NodeProcess, isolated_ros_env, launched
from c4il_learner.ros.learner_node import STEP_LATENCY_FILE
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.core import train

_PROGRESS = re.compile(r"\[train\] step\s+(\d+)/")
_TICK = os.sysconf("SC_CLK_TCK")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--timesteps", type=int, default=8192, help="training steps of each run")
    parser.add_argument("--reward", default="combined", choices=["env", "correspondence", "combined"])
    parser.add_argument("--bag", help="expert demonstration (default: the shipped one)")
    parser.add_argument("--n-envs", default="1", help="simulator counts to measure, e.g. 1,2,4 (default 1)")
    parser.add_argument("--modes", default="separate,composed", help="graph modes (default both)")
    parser.add_argument(
        "--expert-source",
        default="matcher",
        choices=["matcher", "bag_player"],
        help="separate graphs: the matcher reads the bag (default), or bag_player replays it to the matcher",
    )
    parser.add_argument(
        "--no-auto-reset", action="store_true", help="reset through the service every episode"
    )
    parser.add_argument(
        "--envs-per-sim",
        type=int,
        default=1,
        metavar="M",
        help="environments per sim_node in the graphs: n environments run on n / min(M, n) simulators of "
        "min(M, n) each, one message per vector step (default 1: a simulator per environment)",
    )
    parser.add_argument(
        "--sim-threads",
        type=int,
        default=1,
        metavar="K",
        help="with --envs-per-sim > 1: each simulator steps its environments on K threads (default 1)",
    )
    parser.add_argument(
        "--subproc",
        action="store_true",
        help="at n > 1 also train in process on a SubprocVecEnv (an environment per worker process)",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 600 steps, n = 1")
    parser.add_argument("--out", type=Path, help="keep every run here (default: a temporary folder)")


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a live process (None once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK


class CpuWindow:
    """CPU time of some processes between the first and the last training progress line."""

    def __init__(self) -> None:
        self.first: tuple[int, dict[str, float]] | None = None
        self.last: tuple[int, dict[str, float]] | None = None

    def sample(self, step: int, cpu: dict[str, float]) -> None:
        if self.first is None:
            self.first = (step, cpu)
        elif step > self.first[0]:
            self.last = (step, cpu)

    def per_step_us(self) -> dict[str, float]:
        if self.first is None or self.last is None:
            return {}
        steps = self.last[0] - self.first[0]
        out = {k: (self.last[1][k] - self.first[1].get(k, 0.0)) / steps * 1e6 for k in self.last[1]}
        out["all"] = sum(out.values())
        return out


def _config(out: Path, bag: Path, reward: str, timesteps: int, n_envs: int) -> TrainConfig:
    progress = max(timesteps // 16, 100)
    return TrainConfig(
        env_id=LEARNER_ENV,
        reward_mode=reward,
        expert_bag=str(bag),
        total_timesteps=timesteps,
        n_envs=n_envs,
        out_dir=str(out),
        eval_every=10 * timesteps,
        eval_episodes=0,
        checkpoint_every=10 * timesteps,
        progress_every=progress,
    )


def in_process(
    out: Path, bag: Path, reward: str, timesteps: int, n_envs: int, subproc: bool = False
) -> dict[str, Any]:
    """`c4il train` in this process: a DummyVecEnv, or with ``subproc`` a SubprocVecEnv (CPU then
    counts this process only, not its workers)."""
    from c4il_learner.training.sim_env import make_env_factory

    config = _config(out, bag, reward, timesteps, n_envs)
    window = CpuWindow()

    def log(line: str) -> None:
        m = _PROGRESS.search(line)
        if m:
            window.sample(int(m.group(1)), {"c4il train": time.process_time()})

    result = train(config, make_env_factory(config, subproc=subproc), log=log)
    return {"steps_per_s": result.train_steps_per_s, "cpu_us_per_step": window.per_step_us()}


def _follow(graph: Graph, main: NodeProcess, window: CpuWindow) -> int:
    """Wait for the training process to exit, sampling every process' CPU at each progress line."""
    offset, seen = 0, -1
    while main.alive():
        text = main.log_path.read_text(errors="replace") if main.log_path.exists() else ""
        steps = [int(m.group(1)) for m in _PROGRESS.finditer(text, offset)]
        offset = len(text)
        if steps and steps[-1] > seen:
            seen = steps[-1]
            cpu = {n.name: _cpu_s(n.process.pid) for n in graph.nodes}
            window.sample(seen, {k: v for k, v in cpu.items() if v is not None})
        graph.check_alive(except_for=[main.name])
        time.sleep(0.05)
    return int(main.process.returncode)


def through_graph(
    out: Path, bag: Path, reward: str, timesteps: int, n_envs: int, mode: str = "separate", **options: Any
) -> dict[str, Any]:
    config = _config(out / "learner", bag, reward, timesteps, n_envs)
    budget = {
        "timesteps": timesteps,
        "eval_every": config.eval_every,
        "eval_episodes": 0,
        "progress_every": config.progress_every,  # as often as in process, for the CPU window
    }
    window = CpuWindow()
    with launched(out / "logs", isolated_ros_env()) as graph:
        commands = demo_commands(
            bag=bag, out=out, reward=reward, seed=0, budget=budget, n_envs=n_envs, mode=mode, **options
        )
        nodes = start_graph(graph, commands, say=lambda _text: None)
        main = nodes[main_process(commands)]
        status = _follow(graph, main, window)
        if status != 0:
            raise GraphError(f"{main.name} exited with {status}:\n{main.log_tail()}")
    summary = json.loads((out / "learner" / "summary.json").read_text())
    latency = json.loads((out / "learner" / STEP_LATENCY_FILE).read_text())
    return {
        "steps_per_s": float(summary["train_steps_per_s"]),
        "cpu_us_per_step": window.per_step_us(),
        "latency_ms": {"median": latency["median_ms"], "p99": latency["p99_ms"]},
        "processes": len(commands),
    }


def _ints(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        values = []
    if not values or min(values) < 1:
        raise SystemExit(f"c4il bench-graph: --n-envs expects positive integers like 1,2,4; got {text!r}")
    return values


def measure(
    root: Path,
    bag: Path,
    reward: str,
    timesteps: int,
    counts: Sequence[int],
    modes: Sequence[str],
    say: Any,
    expert_source: str = "matcher",
    auto_reset: bool = True,
    envs_per_sim: int = 1,
    subproc: bool = False,
    sim_threads: int = 1,
) -> dict[str, Any]:
    for n in counts:
        if n % min(envs_per_sim, n):
            raise SystemExit(f"c4il bench-graph: n = {n} is not a multiple of --envs-per-sim {envs_per_sim}")
    results: dict[str, Any] = {
        "env_id": LEARNER_ENV,
        "reward": reward,
        "timesteps": timesteps,
        "executor": os.environ.get("C4IL_EXECUTOR", "events"),
        "expert_source": expert_source,
        "auto_reset": auto_reset,
        "envs_per_sim": envs_per_sim,
        "sim_threads": sim_threads,
        "cpus": os.cpu_count(),
        "runs": [],
    }
    for n in counts:
        local = in_process(root / f"n{n}" / "in_process", bag, reward, timesteps, n)
        say(f"n={n} in process: {local['steps_per_s']:.0f} steps/s")
        per_sim = min(envs_per_sim, n)
        row: dict[str, Any] = {"n_envs": n, "envs_per_sim": per_sim, "in_process": local}
        if subproc and n > 1:
            row["subproc"] = in_process(root / f"n{n}" / "subproc", bag, reward, timesteps, n, subproc=True)
            row["subproc"]["ratio"] = row["subproc"]["steps_per_s"] / local["steps_per_s"]
            say(f"n={n} in process, SubprocVecEnv: {row['subproc']['steps_per_s']:.0f} steps/s")
        for mode in modes:
            source = expert_source if mode == "separate" and per_sim == 1 else "matcher"
            graph = through_graph(
                root / f"n{n}" / mode,
                bag,
                reward,
                timesteps,
                n // per_sim,
                mode,
                expert_source=source,
                auto_reset=auto_reset,
                envs_per_sim=per_sim,
                **({"sim_params": {"threads": sim_threads}} if per_sim > 1 and sim_threads > 1 else {}),
            )
            graph["ratio"] = graph["steps_per_s"] / local["steps_per_s"]
            if "subproc" in row:
                graph["ratio_subproc"] = graph["steps_per_s"] / row["subproc"]["steps_per_s"]
            row[mode] = graph
            say(f"n={n} {mode}: {graph['steps_per_s']:.0f} steps/s, ratio {graph['ratio']:.2f}")
        results["runs"].append(row)
    return results


def table(results: dict[str, Any], modes: Sequence[str]) -> str:
    lines = [
        f"{results['env_id']}, reward {results['reward']}, {results['timesteps']} steps per run, "
        f"executor {results['executor']}, expert samples from the {results['expert_source']}, "
        f"auto reset {'on' if results['auto_reset'] else 'off'}, up to {results['envs_per_sim']} "
        f"environment(s) per simulator on {results['sim_threads']} thread(s), {results['cpus']} CPUs",
        "",
        "| n | in process steps/s | SubprocVecEnv steps/s (ratio) | "
        + " | ".join(f"{m} steps/s (ratio; to SubprocVecEnv)" for m in modes)
        + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in modes) + " |",
    ]
    for row in results["runs"]:
        sub = row.get("subproc")
        cells = [f"{sub['steps_per_s']:.0f} ({sub['ratio']:.2f})" if sub else "-"]
        for m in modes:
            versus = f"; {row[m]['ratio_subproc']:.2f}" if "ratio_subproc" in row[m] else ""
            cells.append(f"{row[m]['steps_per_s']:.0f} ({row[m]['ratio']:.2f}{versus})")
        lines.append(
            f"| {row['n_envs']} | {row['in_process']['steps_per_s']:.0f} | " + " | ".join(cells) + " |"
        )
    lines += ["", "CPU per training step (us) by process; step latency through the graph (ms):", ""]
    for row in results["runs"]:
        for name in ("in_process", *(["subproc"] if "subproc" in row else []), *modes):
            r = row[name]
            cpu = ", ".join(f"{k} {v:.0f}" for k, v in r["cpu_us_per_step"].items())
            latency = (
                f"; latency median {r['latency_ms']['median']:.2f}, p99 {r['latency_ms']['p99']:.2f}"
                if "latency_ms" in r
                else ""
            )
            lines.append(f"- n={row['n_envs']} {name}: {cpu}{latency}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    bag = Path(args.bag) if args.bag else shipped_bag()
    counts = [1] if args.quick else _ints(args.n_envs)
    timesteps = 600 if args.quick else args.timesteps
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in ("separate", "composed")]
    if bad or not modes:
        print(
            f"c4il bench-graph: --modes takes separate and/or composed; got {args.modes!r}", file=sys.stderr
        )
        return 2
    say = (lambda _t: None) if args.json else (lambda t: print(f"[bench-graph] {t}", flush=True))
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="c4il-bench-graph-") as tmp:
        root = (args.out or Path(tmp)).resolve()
        results = measure(
            root, bag, args.reward, timesteps, counts, modes, say, args.expert_source,
            not args.no_auto_reset, args.envs_per_sim, args.subproc, args.sim_threads,
        )  # fmt: skip
    results["wall_s"] = time.monotonic() - started
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(table(results, modes))
        print(
            f"\n{results['wall_s']:.0f} s in all; goals: ratio >= 0.6 separate, >= 0.8 composed at n = 1; "
            ">= 0.9 and >= 1.0 at n = 8"
        )
    return 0
