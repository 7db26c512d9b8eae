"""An experiment's results: what its run folders hold, read and summed up over seeds per mode.

`collect` gives what ``results.json`` holds (every evaluation of every run, per-mode statistics);
`read_episodes` and `binned` read the training episodes that the plots draw.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from c4il_learner.experiments.kinds import KINDS, ExperimentKind
from c4il_learner.experiments.target_speed import TargetSpeed

MODE_LABELS = {
    "env": "vanilla RL (env)",
    "correspondence": "correspondence only",
    "combined": "combined",
    "gw": "GWIL (gw)",
    "gw_combined": "GWIL + env (gw_combined)",
}


#: Sub-folder of an experiment that keeps each finished run's small files, to be committed: the run
#: folders (``runs/``: checkpoints, TensorBoard) stay out of git, so an experiment continued on
#: another machine reads what earlier parts finished from here.
FINISHED_DIR = "finished"
#: The files of a run the report reads (those a run has; gw_episodes.csv in the gw modes only).
RECORD_FILES = (
    "summary.json",
    "config.json",
    "evaluations.csv",
    "episodes.csv",
    "gw_episodes.csv",
    "checkpoints/latest.json",
)


def run_folder(out_dir: Path, name: str) -> Path:
    """Where the report reads run ``name`` (``<mode>_s<seed>``): its kept record if it has one,
    else its run folder."""
    kept = out_dir / FINISHED_DIR / name
    return kept if (kept / "summary.json").exists() else out_dir / "runs" / name


def keep_run_record(out_dir: Path, name: str) -> Path:
    """Copy the small files of the finished run ``name`` into ``out_dir/finished/name``."""
    source, kept = out_dir / "runs" / name, out_dir / FINISHED_DIR / name
    for rel in RECORD_FILES:
        if (source / rel).is_file():
            (kept / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source / rel, kept / rel)
    return kept


def read_episodes(path: Path) -> dict[str, np.ndarray]:
    """Columns step, env_return, corr_return, train_return, length of an ``episodes.csv``."""
    cols: dict[str, list[float]] = {
        k: [] for k in ("step", "env_return", "corr_return", "train_return", "length")
    }
    if path.exists():
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                if None in row.values():
                    continue
                for k in cols:
                    cols[k].append(float(row[k]) if row[k] != "" else math.nan)
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def binned(steps: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of ``values`` per step bin; empty bins hold the previous bin's value (NaN before any)."""
    out = np.full(len(edges) - 1, np.nan)
    if len(steps):
        which = np.clip(np.searchsorted(edges, steps, side="right") - 1, 0, len(edges) - 2)
        for b in range(len(out)):
            sel = values[which == b]
            sel = sel[np.isfinite(sel)]
            if sel.size:
                out[b] = sel.mean()
            elif b > 0:
                out[b] = out[b - 1]
    return out


def stats(values: Sequence[float]) -> dict[str, float | None]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if not v.size:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "min": float(v.min()),
        "max": float(v.max()),
        "n": int(v.size),
    }


#: The time limit of every environment the experiments use (Gymnasium's, in steps).
EPISODE_LIMIT: Final = 1000
#: The goal of a transfer between bodies (issue 24): forward at >= half the scaled target speed, up
#: (not fallen) for >= 80 % of the episode limit, at the last evaluation.
TRANSFER_GOAL: Final = {"speed_fraction": 0.5, "length_fraction": 0.8}


def _speed_fractions(finals: Sequence[dict[str, Any]], target: TargetSpeed | None) -> dict[str, Any]:
    if target is None:
        return {}
    fractions = [target.fraction(e.get("mean_forward_velocity", math.nan)) for e in finals]
    met = sum(
        1
        for e, f in zip(finals, fractions, strict=True)
        if f >= TRANSFER_GOAL["speed_fraction"]
        and e["mean_length"] >= TRANSFER_GOAL["length_fraction"] * EPISODE_LIMIT
    )
    return {"final_speed_fraction": stats(fractions), "seeds_meeting_goal": met}


def collect(
    out_dir: Path,
    modes: Sequence[str],
    seeds: Sequence[int],
    runner: str = "in-process",
    kind: ExperimentKind = KINDS["ip2idp"],
    target: TargetSpeed | None = None,
) -> dict[str, Any]:
    """Everything the report needs, from the run folders under ``out_dir/runs`` (or their kept
    records); with ``target``, each final forward velocity also as a fraction of the expert's
    scaled speed, and how many seeds met the transfer goal (`TRANSFER_GOAL`)."""
    from c4il_learner.training.evaluation import read_evaluations

    solved = kind.solved_return if kind.solved_return is not None else math.inf

    runs: list[dict[str, Any]] = []
    per_mode: dict[str, dict[str, Any]] = {}
    for mode in modes:
        mode_runs: list[dict[str, Any]] = []
        for seed in seeds:
            folder = run_folder(out_dir, f"{mode}_s{seed}")
            summary_path = folder / "summary.json"
            summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
            evals = read_evaluations(folder / "evaluations.csv")
            run: dict[str, Any] = {
                "mode": mode,
                "seed": seed,
                "folder": str(folder.relative_to(out_dir)),
                "finished": summary is not None,
                "runner": runner,
                "evaluations": [e.__dict__ for e in evals],
                "summary": None
                if summary is None
                else {k: v for k, v in summary.items() if k not in ("config", "out_dir")},
            }
            runs.append(run)
            mode_runs.append(run)
        finished = [r for r in mode_runs if r["finished"] and r["evaluations"]]
        finals = [r["evaluations"][-1] for r in finished]
        reach = [
            next((e["step"] for e in r["evaluations"] if e["mean_return"] >= solved), None) for r in finished
        ]
        reached = [s for s in reach if s is not None]
        per_mode[mode] = {
            "runs": len(mode_runs),
            "finished": len(finished),
            "final_return": stats([e["mean_return"] for e in finals]),
            "best_return": stats([max(e["mean_return"] for e in r["evaluations"]) for r in finished]),
            "final_time_balanced_s": stats([e["mean_time_balanced_s"] for e in finals]),
            "final_forward_velocity": stats([e.get("mean_forward_velocity", math.nan) for e in finals]),
            "best_forward_velocity": stats(
                [max(e.get("mean_forward_velocity", math.nan) for e in r["evaluations"]) for r in finished]
            ),
            **_speed_fractions(finals, target),
            "gw_solve_ms_per_step": stats([_gw_ms_per_step(out_dir / r["folder"]) for r in finished]),
            "steps_to_solved": {
                "per_seed": reach,
                "reached": len(reached),
                "median": float(np.median(reached)) if reached else None,
            },
            "seeds_full_episode": sum(
                1 for e in finals if e["full_episodes"] == e["episodes"] and e["episodes"] > 0
            ),
            "wall_time_s": stats([r["summary"]["wall_time_s"] for r in finished]),
            "train_steps_per_s": stats([r["summary"]["train_steps_per_s"] for r in finished]),
        }
    return {
        "experiment": kind.name,
        "target_speed": None if target is None else target.to_dict(),
        "solved_return": kind.solved_return,
        "modes": list(modes),
        "seeds": list(seeds),
        "per_mode": per_mode,
        "runs": runs,
    }


def _gw_ms_per_step(folder: Path) -> float:
    """Wall time of GWIL's couplings per training step of a run, from its last checkpoint (NaN
    when it has none): every coupling counts, those of episodes cut by a rollout's end too."""
    try:
        state = json.loads((folder / "checkpoints" / "latest.json").read_text())
    except (OSError, ValueError):
        return math.nan
    gw, steps = state.get("gw"), int(state.get("num_timesteps", 0))
    if not gw or not steps:
        return math.nan
    return 1000.0 * float(gw.get("solve_s", math.nan)) / steps
