"""An experiment's plots: each mode's training reward over seeds (figures 4.5 - 4.10) and every mode's
evaluations on one axis.

``training_reward_<mode>.png`` and ``..._rescaled.png``, ``evaluation_return.png`` and
``time_balanced.png`` (or ``forward_velocity.png``), drawn with matplotlib's Agg backend.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from c4il_learner.experiments.kinds import KINDS
from c4il_learner.experiments.results import MODE_LABELS, binned, read_episodes, run_folder
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import GW_MODES

MODE_COLORS = {
    "env": "tab:blue",
    "correspondence": "tab:orange",
    "combined": "tab:green",
    "gw": "tab:red",
    "gw_combined": "tab:purple",
}


def _curves(out_dir: Path, mode: str, seeds: Sequence[int], edges: np.ndarray) -> np.ndarray:
    """(n_seeds_with_data, n_bins) binned training return of ``mode``. In the gw modes the
    step-time return (episodes.csv) plus the weighted GWIL return (gw_episodes.csv), binned apart:
    GWIL's part is known only when the rollout ends."""
    rows = []
    for seed in seeds:
        folder = run_folder(out_dir, f"{mode}_s{seed}")
        ep = read_episodes(folder / "episodes.csv")
        if not ep["step"].size:
            continue
        curve = binned(ep["step"], ep["train_return"], edges)
        if mode in GW_MODES:
            gw = _read_gw_episodes(folder / "gw_episodes.csv")
            weight = _run_weight(folder, mode)
            curve = curve + weight * binned(gw["step"], gw["gw_return"], edges)
        rows.append(curve)
    return np.asarray(rows, dtype=float).reshape(len(rows), len(edges) - 1)


def _read_gw_episodes(path: Path) -> dict[str, np.ndarray]:
    cols: dict[str, list[float]] = {"step": [], "gw_return": []}
    if path.exists():
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                if None not in row.values():
                    for k in cols:
                        cols[k].append(float(row[k]))
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def _run_weight(folder: Path, mode: str) -> float:
    """The weight of GWIL's reward in a run (``w_corr`` in gw_combined, 1 in gw)."""
    if mode != "gw_combined":
        return 1.0
    try:
        return float(json.loads((folder / "config.json").read_text())["w_corr"])
    except (OSError, ValueError, KeyError):
        return TrainConfig().w_corr


def write_plots(out_dir: Path, results: dict[str, Any], n_bins: int = 60) -> list[Path]:
    """The figures (PNG, matplotlib's Agg backend); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes, seeds = results["modes"], results["seeds"]
    kind = KINDS[results.get("experiment", "ip2idp")]
    max_step = max(
        [e["step"] for r in results["runs"] for e in r["evaluations"]] or [1],
    )
    edges = np.linspace(0, max_step, n_bins + 1)
    centers = 0.5 * (edges[:-1] + edges[1:])
    written = []
    for mode in modes:
        curves = _curves(out_dir, mode, seeds, edges)
        for rescaled in (False, True):
            fig, ax = plt.subplots(figsize=(7, 4))
            if curves.shape[0]:
                with np.errstate(all="ignore"):
                    import warnings

                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", RuntimeWarning)
                        mean = np.nanmean(curves, axis=0)
                        std = np.nanstd(curves, axis=0)
                lo, hi = mean - std, mean + std
                if rescaled:
                    finite = mean[np.isfinite(mean)]
                    a, b = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
                    span = b - a if b > a else 1.0
                    mean, lo, hi = (mean - a) / span, (lo - a) / span, (hi - a) / span
                ax.plot(
                    centers, mean, color=MODE_COLORS.get(mode), label=f"mean over {curves.shape[0]} seeds"
                )
                ax.fill_between(
                    centers, lo, hi, color=MODE_COLORS.get(mode), alpha=0.25, label="± std over seeds"
                )
                ax.legend(loc="best")
            ax.set_xlabel("training steps")
            ax.set_ylabel("training return per episode" + (" (rescaled to [0, 1])" if rescaled else ""))
            ax.set_title(
                f"{MODE_LABELS.get(mode, mode)}: mean training reward" + (", rescaled" if rescaled else "")
            )
            ax.grid(alpha=0.3)
            fig.tight_layout()
            path = out_dir / f"training_reward_{mode}{'_rescaled' if rescaled else ''}.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            written.append(path)
    second = (
        ("mean_forward_velocity", "forward velocity (m/s)", "forward_velocity.png", None)
        if kind.yardstick == "forward_velocity"
        else ("mean_time_balanced_s", "time balanced (s)", "time_balanced.png", None)
    )
    for key, ylabel, fname, line in (
        (
            "mean_return",
            "evaluation return (environment reward)",
            "evaluation_return.png",
            kind.solved_return,
        ),
        second,
    ):
        fig, ax = plt.subplots(figsize=(7, 4))
        for mode in modes:
            series = [r["evaluations"] for r in results["runs"] if r["mode"] == mode and r["evaluations"]]
            if not series:
                continue
            steps = sorted({e["step"] for s in series for e in s})
            table = np.full((len(series), len(steps)), np.nan)
            for i, s in enumerate(series):
                for e in s:
                    table[i, steps.index(e["step"])] = e.get(key, np.nan)
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, std = np.nanmean(table, axis=0), np.nanstd(table, axis=0)
            ax.plot(
                steps,
                mean,
                color=MODE_COLORS.get(mode),
                label=f"{MODE_LABELS.get(mode, mode)} ({len(series)} seeds)",
            )
            ax.fill_between(steps, mean - std, mean + std, color=MODE_COLORS.get(mode), alpha=0.2)
        if line is not None:
            ax.axhline(line, color="grey", linestyle="--", linewidth=1, label=f"{line:,.0f}")
        ax.set_xlabel("training steps")
        ax.set_ylabel(ylabel)
        ax.set_title("deterministic evaluation, mean ± std over seeds")
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
        fig.tight_layout()
        path = out_dir / fname
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written
