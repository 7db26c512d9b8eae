"""An experiment's report: ``results.json``, the tables of ``results.md`` and the plots, from its runs.

Outputs in the experiment folder: ``results.json`` (every evaluation of every run, per-mode
statistics: `c4il_learner.experiments.results`), ``results.md`` (the tables) and the plots
(`c4il_learner.experiments.plots`). `compare_runs` sets two experiments' evaluations side by side.
"""

from __future__ import annotations

import json
import math
import os
import platform
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from c4il_learner.errors import ConfigError, ExpertDataError
from c4il_learner.experiments.kinds import KINDS, ExperimentKind
from c4il_learner.experiments.plots import write_plots
from c4il_learner.experiments.results import EPISODE_LIMIT, MODE_LABELS, TRANSFER_GOAL, collect, stats
from c4il_learner.experiments.target_speed import TargetSpeed, target_speed
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import GW_MODES


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    system = f"{platform.system()} {platform.release()}, Python {platform.python_version()}"
    return f"{cpu}, {os.cpu_count()} logical CPUs, {system}"


def _pm(stats: dict[str, Any], digits: int = 0, unit: str = "") -> str:
    if stats["mean"] is None:
        return "n/a"
    return f"{stats['mean']:,.{digits}f} ± {stats['std']:,.{digits}f}{unit}"


def render_markdown(results: dict[str, Any], settings: dict[str, Any] | None = None) -> str:
    """``results.md``: a summary table with a row per mode, then one table per mode (a row per seed)."""
    kind = KINDS[results.get("experiment", "ip2idp")]
    lines = [f"# {kind.title}", ""]
    if settings:
        base = {**TrainConfig().to_dict(), **settings.get("base_config", {})}
        lines += [
            f"Learner {base['env_id']}, expert {base['expert_bag']} ({base['expert_robot']}), correspondence "
            f"preset `{base['preset']}`. Budget {base['total_timesteps']:,} steps per run, seeds "
            f"{settings.get('seeds')}, evaluation every {base['eval_every']:,} steps over "
            f"{base['eval_episodes']} deterministic episodes on the environment's own return.",
            "",
        ]
    lines += [f"Machine: {_machine()}.", ""]
    if kind.yardstick == "forward_velocity":
        lines += _velocity_tables(results)
    else:
        lines += _balance_tables(results, kind.solved_return or 0.0)
    gw_modes = [m for m in results["modes"] if m in GW_MODES]
    if gw_modes:
        cost = ", ".join(
            f"{MODE_LABELS.get(m, m)} {_pm(results['per_mode'][m]['gw_solve_ms_per_step'], 3, ' ms')}"
            for m in gw_modes
        )
        lines += ["", f"GWIL's couplings per training step (wall time, mean ± std over seeds): {cost}."]
    lines += [
        "",
        "Figures: `training_reward_<mode>.png` (mean training return per episode over seeds, ± std: thesis "
        "figures 4.5, 4.7, 4.9; for the gw modes the step-time part plus the weighted sum of GWIL's rewards "
        "per episode, binned apart), `training_reward_<mode>_rescaled.png` (the same curve min-max "
        "rescaled to [0, 1]: figures 4.6, 4.8, 4.10), `evaluation_return.png` and "
        f"`{kind.yardstick}.png` (every mode on the environment's own yardstick).",
        "",
    ]
    return "\n".join(lines)


def _balance_tables(results: dict[str, Any], solved: float) -> list[str]:
    lines = [
        "Final return: the last evaluation's mean environment return, mean ± std over seeds. "
        f"Steps to {solved:,.0f}: the first evaluation whose mean return reached it (median over the "
        "seeds that reached it; how many did). Time balanced: seconds the pendulum stayed up in the last "
        "evaluation (50 s is the full 1000-step episode). Full-episode seeds: seeds whose every final "
        "evaluation episode ran the full episode. Wall time: per run, mean ± std.",
        "",
        f"| mode | runs | final return | best return | steps to {solved:,.0f} | time balanced "
        "| full-episode seeds | wall time |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for mode in results["modes"]:
        m = results["per_mode"][mode]
        sts = m["steps_to_solved"]
        steps = (
            f"{sts['median']:,.0f} ({sts['reached']}/{m['finished']})"
            if sts["median"] is not None
            else f"never (0/{m['finished']})"
        )
        lines.append(
            f"| {MODE_LABELS.get(mode, mode)} | {m['finished']}/{m['runs']} | {_pm(m['final_return'])} | "
            f"{_pm(m['best_return'])} | {steps} | {_pm(m['final_time_balanced_s'], 1, ' s')} | "
            f"{m['seeds_full_episode']}/{m['finished']} | {_pm(m['wall_time_s'], 0, ' s')} |"
        )
    return lines + _seed_tables(
        results,
        [
            "final return",
            "best return",
            f"steps to {solved:,.0f}",
            "time balanced",
            "full episodes",
            "steps/s",
        ],
        lambda run: _balance_row(run, solved),
    )


def _balance_row(run: dict[str, Any], solved: float) -> str:
    """A run's row in its mode's table of `_balance_tables`."""
    final = run["evaluations"][-1]
    best = max(e["mean_return"] for e in run["evaluations"])
    reach = next((e["step"] for e in run["evaluations"] if e["mean_return"] >= solved), None)
    rate = run["summary"]["train_steps_per_s"] if run["summary"] else None
    return (
        f"| {run['seed']} | {final['mean_return']:,.0f}{'' if run['finished'] else ' (unfinished)'} "
        "| "
        f"{best:,.0f} | {'never' if reach is None else f'{reach:,}'} | "
        f"{final['mean_time_balanced_s']:.1f} s | {final['full_episodes']}/{final['episodes']} | "
        f"{'n/a' if rate is None else f'{rate:,.0f}'} |"
    )


def _velocity_tables(results: dict[str, Any]) -> list[str]:
    target = results.get("target_speed")
    lines = [
        "Final return: the last evaluation's mean environment return, mean ± std over seeds; best: the "
        "best evaluation of each seed. Forward velocity: the mean of the environment's `x_velocity` over "
        "the evaluation episodes' steps (m/s), at the last evaluation and at the best. Length: mean "
        "steps per final evaluation episode (1,000 without a fall). Wall time and training steps/s: "
        "per run, mean ± std.",
        "",
    ]
    if target:
        goal = TRANSFER_GOAL
        lines += [
            f"Scaled target: the expert's mean forward speed {target['expert_speed']:.2f} m/s "
            f"(`{target['forward_joint']}`) times sqrt(reach_learner / reach_expert) = "
            f"sqrt({target['learner_reach']:.3f} / {target['expert_reach']:.3f}) = {target['scale']:.3f}: "
            f"**{target['target']:.2f} m/s**. Of target: the final forward velocity over it. Goal: "
            f"seeds at >= {goal['speed_fraction']:.0%} of it with episodes >= "
            f"{goal['length_fraction']:.0%} of the {EPISODE_LIMIT:,}-step limit.",
            "",
        ]
    extra = " of target (final) | seeds at goal |" if target else ""
    lines += [
        "| mode | runs | final return | best return | forward velocity (final) | forward velocity (best) "
        f"|{extra} length | wall time | steps/s |",
        "| --- | --- | --- | --- | --- | --- |" + (" --- | --- |" if target else "") + " --- | --- | --- |",
    ]
    for mode in results["modes"]:
        m = results["per_mode"][mode]
        lengths = [
            r["evaluations"][-1]["mean_length"]
            for r in results["runs"]
            if r["mode"] == mode and r["evaluations"]
        ]
        lines.append(
            f"| {MODE_LABELS.get(mode, mode)} | {m['finished']}/{m['runs']} | {_pm(m['final_return'])} | "
            f"{_pm(m['best_return'])} | {_pm(m['final_forward_velocity'], 2, ' m/s')} | "
            f"{_pm(m['best_forward_velocity'], 2, ' m/s')} | "
            + (
                f"{_pm(m['final_speed_fraction'], 2)} | {m['seeds_meeting_goal']}/{m['finished']} | "
                if target
                else ""
            )
            + f"{_pm(stats(lengths))} | {_pm(m['wall_time_s'], 0, ' s')} | {_pm(m['train_steps_per_s'])} |"
        )
    columns = ["final return", "best return", "forward velocity (final)"]
    columns += ["of target"] if target else []
    return lines + _seed_tables(
        results,
        [*columns, "length", "steps/s"],
        lambda run: _velocity_row(run, None if target is None else float(target["target"])),
    )


def _velocity_row(run: dict[str, Any], target: float | None) -> str:
    """A run's row in its mode's table of `_velocity_tables` (with its fraction of ``target``)."""
    final = run["evaluations"][-1]
    best = max(e["mean_return"] for e in run["evaluations"])
    rate = run["summary"]["train_steps_per_s"] if run["summary"] else None
    speed = final.get("mean_forward_velocity", math.nan)
    return (
        f"| {run['seed']} | {final['mean_return']:,.0f}{'' if run['finished'] else ' (unfinished)'} "
        f"| {best:,.0f} | {speed:.2f} m/s | "
        + ("" if target is None else f"{speed / target:.2f} | ")
        + f"{final['mean_length']:,.0f} | {'n/a' if rate is None else f'{rate:,.0f}'} |"
    )


def _seed_tables(
    results: dict[str, Any], columns: Sequence[str], row: Callable[[dict[str, Any]], str]
) -> list[str]:
    """A table per mode with a row per seed: the seed, then ``columns``; ``row`` writes the row of a
    run that has evaluations, one without reads "not run"."""
    lines: list[str] = []
    for mode in results["modes"]:
        lines += ["", f"## {MODE_LABELS.get(mode, mode)}", ""]
        lines += ["| " + " | ".join(["seed", *columns]) + " |"]
        lines += ["|" + " --- |" * (len(columns) + 1)]
        for run in (r for r in results["runs"] if r["mode"] == mode):
            if not run["evaluations"]:
                lines.append(f"| {run['seed']} | not run |" + " |" * (len(columns) - 1))
                continue
            lines.append(row(run))
    return lines


def _target_speed(
    kind: ExperimentKind, settings: dict[str, Any] | None, log: Callable[[str], None]
) -> TargetSpeed | None:
    """The expert's speed scaled to the learner, for the experiments scored by forward velocity
    (None, said in the log, where the settings or the demonstration do not give it)."""
    if kind.yardstick != "forward_velocity" or not settings:
        return None
    try:
        return target_speed(TrainConfig.from_dict(settings.get("base_config", {})))
    except (ConfigError, ExpertDataError) as exc:
        log(f"[experiment] no scaled target speed: {exc}")
        return None


def write_report(
    out_dir: Path,
    modes: Sequence[str],
    seeds: Sequence[int],
    runner: str = "in-process",
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Write ``results.json``, ``results.md`` and the plots from the runs in ``out_dir``."""
    settings_path = out_dir / "experiment.json"
    settings = json.loads(settings_path.read_text()) if settings_path.exists() else None
    kind = KINDS[(settings or {}).get("experiment", "ip2idp")]
    target = _target_speed(kind, settings, log)
    results = collect(out_dir, modes, seeds, runner=runner, kind=kind, target=target)
    results["settings"] = settings
    (out_dir / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    (out_dir / "results.md").write_text(render_markdown(results, settings))
    plots = write_plots(out_dir, results)
    log(f"[experiment] wrote {out_dir / 'results.md'}, {out_dir / 'results.json'} and {len(plots)} plots")
    for mode in modes:
        m = results["per_mode"][mode]
        if kind.yardstick == "forward_velocity":
            log(
                f"[experiment] {mode:>14s}: final return {_pm(m['final_return'])}, forward velocity "
                f"{_pm(m['final_forward_velocity'], 2, ' m/s')}"
            )
        else:
            log(
                f"[experiment] {mode:>14s}: final return {_pm(m['final_return'])}, time balanced "
                f"{_pm(m['final_time_balanced_s'], 1, ' s')}, "
                f"full-episode seeds {m['seeds_full_episode']}/{m['finished']}"
            )
    return results


def compare_runs(reference: Path, other: Path) -> str:
    """A markdown table: for every run of ``other`` (e.g. through the node graph) its evaluations
    next to those of the run of the same name in ``reference`` (e.g. in process) at the same steps.

    :raises ConfigError: a folder holds no runs, or no run of ``other`` is in ``reference``.
    """
    from c4il_learner.training.evaluation import read_evaluations

    names = sorted(p.name for p in (other / "runs").glob("*") if (p / "evaluations.csv").exists())
    common = [n for n in names if (reference / "runs" / n / "evaluations.csv").exists()]
    if not common:
        raise ConfigError(f"no run of {other} has a counterpart with evaluations in {reference}")
    lines = [
        f"| run | step | return, {reference.name} | return, {other.name} "
        f"| time balanced, {reference.name} | time balanced, {other.name} |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in common:
        ref = {e.step: e for e in read_evaluations(reference / "runs" / name / "evaluations.csv")}
        for e in read_evaluations(other / "runs" / name / "evaluations.csv"):
            r = ref.get(e.step)
            if r is None:
                continue
            lines.append(
                f"| {name} | {e.step:,} | {r.mean_return:,.0f} ± {r.std_return:,.0f} "
                f"| {e.mean_return:,.0f} ± {e.std_return:,.0f} "
                f"| {r.mean_time_balanced_s:.1f} s | {e.mean_time_balanced_s:.1f} s |"
            )
    return "\n".join(lines) + "\n"
