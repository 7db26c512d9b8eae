"""`c4il soak`: a long run of the node graph, watching every process' memory and every reward.

Starts ``sim_node`` (``/learner``, InvertedDoublePendulum-v5, lock-step, auto reset) and
``matcher_node`` (reading the shipped demonstration itself, alignment ``time``; with
``--with-bag-player`` a lock-step ``bag_player`` replays it to the matcher instead) as separate
processes, and drives them from this process through `c4il_learner.ros.ros_env.RosVecEnv` with random
actions (seeded; no learning: the soak tests the graph) for ``--steps`` steps.

Every ``--sample-every`` steps it records the step count, the wall time, VmRSS and VmHWM of every
process (the nodes and this one, ``soak``) and the nodes' own counters (sim_node's ``~/status``,
the matcher's ``/diagnostics``: both come once a second, so they lag a little), and prints a
progress line. Every step must have its reward: a missing one makes `RosVecEnv` raise; besides,
steps whose info lacks ``r_corr`` and non-finite rewards are counted (both must stay 0).

Verdict: each process' RSS may grow at most ``--max-growth-mib`` from the first sample after
warm-up (``--warmup``, a fraction of the steps) to the end; otherwise, or when a reward is missing,
the run fails (exit 1) with a one-line reason. ``--out`` gets ``soak.json`` (samples and verdict),
``memory.png`` and ``summary.md``, and the nodes' logs in ``logs/``. The nodes are always stopped
(SIGINT, then SIGKILL), also on errors and Ctrl-C (exit 130).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from c4il_learner.errors import LearnerError
from c4il_learner.graph.commands import LEARNER_ENV, graph_commands, shipped_bag, start_graph
from c4il_learner.graph.launch import Graph, isolated_ros_env, launched

#: This process' name in the samples.
SELF = "soak"
# Counters kept from sim_node's ~/status and, per stream role, from the matcher's /diagnostics.
_SIM_COUNTERS = ("steps", "episodes", "actions_received", "actions_accepted", "rejected_total", "diverged")
_MATCHER_COUNTERS = ("received", "skipped", "published", "dropped")
_KIB_PER_MIB = 1024.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=100_000, help="environment steps (default 100000)")
    parser.add_argument("--n-envs", type=int, default=1, help="simulators (and matchers), default 1")
    parser.add_argument("--sample-every", type=int, default=1000, help="steps between samples (default 1000)")
    parser.add_argument(
        "--max-growth-mib",
        type=float,
        default=20.0,
        help="largest RSS growth of any process from warm-up to the end (default 20 MiB)",
    )
    parser.add_argument(
        "--warmup", type=float, default=0.1, help="fraction of the steps before the baseline sample (0.1)"
    )
    parser.add_argument(
        "--with-bag-player",
        action="store_true",
        help="a lock-step bag_player replays the demonstration to the matcher (default: it reads the bag)",
    )
    parser.add_argument("--reward", default="combined", choices=["correspondence", "combined"])
    parser.add_argument("--bag", help="expert demonstration (default: the shipped one)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and the simulators")
    parser.add_argument(
        "--out", type=Path, required=True, help="folder for soak.json, memory.png, summary.md"
    )


# -- measuring -------------------------------------------------------------------------------------


def memory_kib(pid: int) -> dict[str, int] | None:
    """VmRSS and VmHWM (KiB) of a live process, from /proc/<pid>/status; None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    values = {}
    for line in text.splitlines():
        key, _, rest = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            values["rss_kib" if key == "VmRSS" else "hwm_kib"] = int(rest.split()[0])
    return values if len(values) == 2 else None


class Counters:
    """The latest counters the nodes published, kept by subscriptions on the driving node."""

    def __init__(self, node: Any, sim_namespaces: Sequence[str]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import String

        from c4il_sim.nodes.runtime import LATCHED_QOS

        self.latest: dict[str, dict[str, Any]] = {}
        self._subs = [node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)]
        for i, ns in enumerate(sim_namespaces):
            name = "sim_node" if len(sim_namespaces) == 1 else f"sim_node_{i}"
            topic = f"{ns}/sim_node/status"
            self._subs.append(
                node.create_subscription(
                    String, topic, lambda msg, n=name: self._on_status(n, msg), LATCHED_QOS
                )
            )

    def _on_status(self, name: str, msg: Any) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            return
        self.latest[name] = {k: status[k] for k in _SIM_COUNTERS if k in status}

    def _on_diagnostics(self, msg: Any) -> None:
        # Statuses are named "<node>: <role> <topic>" (and "<node>: correspondence").
        for status in msg.status:
            node, _, what = str(status.name).partition(": ")
            role = what.split(" ", 1)[0]
            if not node.startswith("matcher_node") or role == "correspondence":
                continue
            values = {kv.key: kv.value for kv in status.values}
            counts = {k: int(values[k]) for k in _MATCHER_COUNTERS if str(values.get(k, "")).isdigit()}
            self.latest.setdefault(node, {})[role] = counts

    def snapshot(self) -> dict[str, dict[str, Any]]:
        return json.loads(json.dumps(self.latest))


@contextmanager
def _ros_domain(env: Mapping[str, str]) -> Iterator[None]:
    """This process joins the graph's domain (and discovery range) for the block."""
    keys = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: env[k] for k in keys})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextmanager
def driver(
    namespaces: Sequence[str], reward_topics: Sequence[str], reward: str, seed: int
) -> Iterator[tuple[Any, Counters]]:
    """A `RosVecEnv` over the graph's simulators (after its handshake) and the nodes' counters."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from c4il_learner.ros.ros_env import RosVecEnv
    from c4il_learner.ros.sim_link import LinkConfig
    from c4il_learner.training.rewards import RewardMix

    context = Context()
    # No rclpy signal handlers: Ctrl-C stays Python's KeyboardInterrupt.
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("soak_driver", context=context)
    venv: RosVecEnv | None = None
    try:
        counters = Counters(node, namespaces)
        links = [
            # A generous start-up timeout: two Python nodes start and discover on shared cores.
            LinkConfig(namespace=ns, reward_topic=topic, service_timeout=60.0, auto_reset=True)
            for ns, topic in zip(namespaces, reward_topics, strict=True)
        ]
        with warnings.catch_warnings():  # SB3's "render_mode attribute is not defined": not used here
            warnings.filterwarnings("ignore", message=".*render_mode")
            venv = RosVecEnv(node, LEARNER_ENV, RewardMix(reward), links, seed=seed)
        yield venv, counters
    finally:
        if venv is not None:
            venv.close()  # releases its executor before the node goes
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def take_sample(
    step: int, wall_s: float, pids: Mapping[str, int], counters: Counters | None
) -> dict[str, Any]:
    memory = {name: memory_kib(pid) for name, pid in pids.items()}
    return {
        "step": step,
        "wall_s": wall_s,
        "memory": {k: v for k, v in memory.items() if v is not None},
        "counters": counters.snapshot() if counters is not None else {},
    }


def _progress(sample: dict[str, Any], steps: int, rate: float) -> str:
    rss = ", ".join(f"{k} {v['rss_kib'] / _KIB_PER_MIB:.1f}" for k, v in sample["memory"].items())
    return f"step {sample['step']:>{len(str(steps))}}/{steps}  {rate:6.0f} steps/s  RSS MiB: {rss}"


def soak(args: argparse.Namespace, out: Path, say: Callable[[str], None]) -> dict[str, Any]:
    """Run the graph and drive it; the samples, reward checks and any error or interruption (not
    yet the verdict). Every node has stopped when it returns."""
    bag = Path(args.bag) if args.bag else shipped_bag()
    commands = graph_commands(
        bag=bag,
        learner_params={"reward_mode": args.reward, "env_id": LEARNER_ENV},
        matcher_params={},
        seed=args.seed,
        n_envs=args.n_envs,
        expert_source="bag_player" if args.with_bag_player else "matcher",
        auto_reset=True,
    )
    commands.pop("learner_node")  # this process is the learner
    ns = ["/learner"] if args.n_envs == 1 else [f"/learner_{i}" for i in range(args.n_envs)]
    topics = ["/correspondence/reward"] if args.n_envs == 1 else [f"{n}/correspondence/reward" for n in ns]
    result: dict[str, Any] = {
        "env_id": LEARNER_ENV,
        "bag": str(bag),
        "reward": args.reward,
        "expert_source": "bag_player" if args.with_bag_player else "matcher",
        "steps": args.steps,
        "n_envs": args.n_envs,
        "sample_every": args.sample_every,
        "seed": args.seed,
        "samples": [],
        "steps_done": 0,
        "missing_r_corr": 0,
        "non_finite_rewards": 0,
        "error": None,
        "interrupted": False,
    }
    env = isolated_ros_env()
    say(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; logs in {out / 'logs'}")
    graph: Graph | None = None
    try:
        with launched(out / "logs", env) as graph, _ros_domain(env):
            nodes = start_graph(graph, commands, say=say)
            pids = {name: n.process.pid for name, n in nodes.items()} | {SELF: os.getpid()}
            with driver(ns, topics, args.reward, args.seed) as (venv, counters):
                say("graph connected (handshake answered); stepping")
                try:
                    _drive(args, venv, counters, graph, pids, result, say)
                finally:
                    latency = venv.latency_summary()
                    result["latency_ms"] = {"median": latency["median_ms"], "p99": latency["p99_ms"]}
    except KeyboardInterrupt:  # (also SIGTERM, see `launched`)
        result["interrupted"] = True
    except LearnerError as error:  # RosTimeoutError (a missing result or reward), GraphError
        result["error"] = f"{type(error).__name__}: {error}"
    finally:
        # Every node's exit status after the stop (one that died early: see its log in logs/).
        if graph is not None:
            result["exit_status"] = {n.name: n.process.returncode for n in graph.nodes}
    return result


def _drive(
    args: argparse.Namespace,
    venv: Any,
    counters: Counters,
    graph: Graph,
    pids: Mapping[str, int],
    result: dict[str, Any],
    say: Callable[[str], None],
) -> None:
    from c4il_learner.training.rewards import INFO_R_CORR

    rng = np.random.default_rng(args.seed)
    low, high = venv.action_space.low, venv.action_space.high
    shape = (venv.num_envs, *venv.action_space.shape)
    samples = result["samples"]
    venv.reset()
    started = time.monotonic()
    samples.append(take_sample(0, 0.0, pids, counters))
    say(_progress(samples[-1], args.steps, 0.0))
    done, next_sample = 0, args.sample_every
    while done < args.steps:
        _obs, rewards, _dones, infos = venv.step(rng.uniform(low, high, size=shape))
        done += venv.num_envs
        for reward, info in zip(rewards, infos, strict=True):
            r_corr = info.get(INFO_R_CORR)
            result["missing_r_corr"] += r_corr is None
            result["non_finite_rewards"] += not (math.isfinite(reward) and math.isfinite(r_corr or 0.0))
        result["steps_done"] = done
        if done >= next_sample or done >= args.steps:
            graph.check_alive()
            wall = time.monotonic() - started
            last = samples[-1]
            rate = (done - last["step"]) / max(wall - last["wall_s"], 1e-9)
            samples.append(take_sample(done, wall, pids, counters))
            samples[-1]["steps_per_s"] = rate
            say(_progress(samples[-1], args.steps, rate))
            next_sample = (done // args.sample_every + 1) * args.sample_every
    result["wall_s"] = time.monotonic() - started
    result["steps_per_s"] = done / max(result["wall_s"], 1e-9)


# -- verdict and outputs -----------------------------------------------------------------------


def warmup_sample(samples: Sequence[dict[str, Any]], steps: int, warmup: float) -> dict[str, Any] | None:
    """The first sample at or after ``warmup`` * ``steps`` (the baseline of the growth check)."""
    return next((s for s in samples if s["step"] >= warmup * steps), None)


def verdict(result: dict[str, Any], max_growth_mib: float, warmup: float) -> dict[str, Any]:
    """Per process RSS growth from warm-up to the end, the reward checks, pass or fail and why."""
    samples = result["samples"]
    reasons: list[str] = []
    growth: dict[str, dict[str, float]] = {}
    start = warmup_sample(samples, result["steps"], warmup)
    end = samples[-1] if samples else None
    if start is not None and end is not None:
        for name, mem in end["memory"].items():
            if name not in start["memory"]:
                continue
            first = start["memory"][name]["rss_kib"] / _KIB_PER_MIB
            last = mem["rss_kib"] / _KIB_PER_MIB
            growth[name] = {
                "start_rss_mib": first,
                "end_rss_mib": last,
                "growth_mib": last - first,
                "growth_pct": 100.0 * (last - first) / first if first else 0.0,
                "end_hwm_mib": mem["hwm_kib"] / _KIB_PER_MIB,
            }
            if last - first > max_growth_mib:
                reasons.append(
                    f"{name} RSS grew {last - first:.1f} MiB (> {max_growth_mib:g}) "
                    f"from step {start['step']} to {end['step']}"
                )
    if result["error"]:
        reasons.append(result["error"].splitlines()[0])
    elif result["interrupted"]:
        reasons.append(f"interrupted at step {result['steps_done']}")
    elif result["steps_done"] < result["steps"]:
        reasons.append(f"only {result['steps_done']} of {result['steps']} steps")
    if result["missing_r_corr"]:
        reasons.append(f"{result['missing_r_corr']} steps without r_corr")
    if result["non_finite_rewards"]:
        reasons.append(f"{result['non_finite_rewards']} non-finite rewards")
    return {
        "passed": not reasons,
        "reason": "; ".join(reasons) if reasons else "ok",
        "max_growth_mib": max_growth_mib,
        "warmup": warmup,
        "warmup_step": start["step"] if start is not None else None,
        "end_step": end["step"] if end is not None else None,
        "growth": growth,
    }


def plot_memory(result: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = result["samples"]
    v = result["verdict"]
    names = sorted({name for s in samples for name in s["memory"]})
    # Left: RSS (solid) and VmHWM (dotted); right: RSS growth since the warm-up sample, and the bound.
    fig, (ax, ax_growth) = plt.subplots(1, 2, figsize=(13, 4.5))
    base: dict[str, Any] = next((s["memory"] for s in samples if s["step"] == v["warmup_step"]), {})
    for name in names:
        points = [(s["step"], s["memory"][name]) for s in samples if name in s["memory"]]
        x = [p[0] for p in points]
        rss = [p[1]["rss_kib"] / _KIB_PER_MIB for p in points]
        (line,) = ax.plot(x, rss, label=name)
        ax.plot(x, [p[1]["hwm_kib"] / _KIB_PER_MIB for p in points], ":", color=line.get_color())
        if name in base:
            zero = base[name]["rss_kib"] / _KIB_PER_MIB
            ax_growth.plot(x, [r - zero for r in rss], color=line.get_color(), label=name)
    if v["warmup_step"] is not None:
        for a in (ax, ax_growth):
            a.axvline(v["warmup_step"], color="grey", linestyle="--", linewidth=0.8, label="warm-up sample")
    ax_growth.axhline(v["max_growth_mib"], color="red", linewidth=0.8, label="bound")
    ax.set(xlabel="step", ylabel="MiB", title="RSS per process (dotted: VmHWM)")
    ax_growth.set(xlabel="step", ylabel="MiB", title="RSS growth since the warm-up sample")
    ax.legend(loc="center right", fontsize="small")
    ax_growth.legend(loc="center right", fontsize="small")
    fig.suptitle(f"c4il soak: {_verdict_word(result)}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _verdict_word(result: dict[str, Any]) -> str:
    return "passed" if result["verdict"]["passed"] else "FAILED"


def summary_md(result: dict[str, Any]) -> str:
    v = result["verdict"]
    lines = [
        f"# c4il soak: {_verdict_word(result)}",
        "",
        f"{result['env_id']}, reward {result['reward']}, expert samples from the {result['expert_source']}, "
        f"{result['n_envs']} simulator(s), random actions (seed {result['seed']}).",
        f"{result['steps_done']:,} of {result['steps']:,} steps"
        + (
            f" in {result['wall_s']:.0f} s ({result['steps_per_s']:.0f} steps/s)"
            if "wall_s" in result
            else ""
        )
        + f"; {len(result['samples'])} samples, every {result['sample_every']} steps.",
        f"Steps without r_corr: {result['missing_r_corr']}; "
        f"non-finite rewards: {result['non_finite_rewards']}.",
        "",
        f"| process | RSS at step {v['warmup_step']} (MiB) | RSS at step {v['end_step']} (MiB) "
        "| growth (MiB) | growth (%) | peak RSS (MiB) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, g in v["growth"].items():
        lines.append(
            f"| {name} | {g['start_rss_mib']:.1f} | {g['end_rss_mib']:.1f} | {g['growth_mib']:+.1f} "
            f"| {g['growth_pct']:+.1f} | {g['end_hwm_mib']:.1f} |"
        )
    lines += [
        "",
        f"Verdict: **{_verdict_word(result)}** ({v['reason']}); bound {v['max_growth_mib']:g} MiB of RSS "
        f"growth per process after warm-up ({v['warmup']:.0%} of the steps).",
        "",
        "![memory](memory.png)",
        "",
    ]
    return "\n".join(lines)


def write_outputs(result: dict[str, Any], out: Path) -> None:
    (out / "soak.json").write_text(json.dumps(result, indent=2) + "\n")
    if result["samples"]:
        plot_memory(result, out / "memory.png")
    (out / "summary.md").write_text(summary_md(result))


def run(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.n_envs < 1 or args.sample_every < 1 or not 0.0 <= args.warmup < 1.0:
        print(
            "c4il soak: --steps, --n-envs, --sample-every must be >= 1 and 0 <= --warmup < 1", file=sys.stderr
        )
        return 2
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)

    def say(text: str) -> None:
        print(f"[soak] {text}", flush=True)

    result = soak(args, out, say)
    result["verdict"] = verdict(result, args.max_growth_mib, args.warmup)
    write_outputs(result, out)
    v = result["verdict"]
    for name, g in v["growth"].items():
        say(f"{name}: RSS {g['start_rss_mib']:.1f} -> {g['end_rss_mib']:.1f} MiB ({g['growth_mib']:+.1f})")
    if result["interrupted"]:
        say(f"interrupted; every node has stopped; partial results in {out}")
        return 130
    if v["passed"]:
        say(f"passed; results in {out}")
        return 0
    say(f"FAILED: {v['reason']}; results in {out}")
    return 1


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="c4il soak", description=__doc__.splitlines()[0] if __doc__ else None
    )
    configure(parser)
    try:
        return run(parser.parse_args(argv))
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
