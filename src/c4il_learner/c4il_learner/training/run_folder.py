"""The run folder: its CSV logs, checkpoints, resume checks and the finished run's summary.

Layout of a run's output folder (``TrainConfig.out_dir``)::

    config.json        the settings of the run
    episodes.csv       one row per finished training episode (returns kept apart)
    evaluations.csv    one row per evaluation (deterministic, environment return)
    tb/                TensorBoard event files (SB3's training statistics and ours)
    checkpoints/       step_<N>/{model.zip, vecnormalize.pkl, state.json} and latest.json
    policy.zip         final policy (+ policy_vecnormalize.pkl when observations are normalised)
    summary.json       written last: its presence means the run is finished

A checkpoint records how many rows each CSV log held when it was taken; a resumed run cuts the logs
back to them (`CsvLog`), so rows written after the checkpoint (whose steps are redone) never
appear twice.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from c4il_learner.errors import ResumeError
from c4il_learner.training.config import IDENTITY_FIELDS, SOLVED_RETURN, TrainConfig
from c4il_learner.training.evaluation import EvalRecord, read_evaluations

EPISODES_HEADER = (
    "episode",
    "step",
    "env_return",
    "corr_return",
    "train_return",
    "length",
    "truncated",
    "wall_s",
)


@dataclass
class TrainResult:
    """What `train` returns (also written to ``summary.json``)."""

    out_dir: Path
    num_timesteps: int
    wall_time_s: float
    """Wall time of all sessions of this run together (resumptions included)."""
    train_steps_per_s: float
    """Training steps per second of wall time without evaluations, over all sessions."""
    evaluations: list[EvalRecord]
    policy_path: Path
    resumed_from_step: int | None = None
    """The checkpoint step this session started from (None: started fresh or already finished)."""
    episodes: int = 0
    steps_to_solved: int | None = None
    """First evaluation step whose mean return reached `SOLVED_RETURN` (None: never)."""
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def final(self) -> EvalRecord | None:
        return self.evaluations[-1] if self.evaluations else None

    def to_dict(self) -> dict[str, Any]:
        final = self.final
        return {
            "out_dir": str(self.out_dir),
            "num_timesteps": self.num_timesteps,
            "wall_time_s": self.wall_time_s,
            "train_steps_per_s": self.train_steps_per_s,
            "episodes": self.episodes,
            "steps_to_solved": self.steps_to_solved,
            "solved_return": SOLVED_RETURN,
            "final_evaluation": dataclasses.asdict(final) if final else None,
            "best_mean_return": max((e.mean_return for e in self.evaluations), default=None),
            "policy": self.policy_path.name,
            "config": self.config,
        }


def atomic_write_text(path: Path, text: str) -> None:
    """Replace ``path``'s text in one move: a kill leaves the old text or the new, never half."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class CsvLog:
    """An append-only CSV file that is flushed per row and can be cut back to N rows on resume."""

    def __init__(self, path: Path, header: Sequence[str], keep_rows: int | None) -> None:
        self.path = path
        self.header = list(header)
        rows: list[list[str]] = []
        if keep_rows is not None and path.exists():
            with path.open(newline="") as f:
                reader = csv.reader(f)
                found = next(reader, None)
                if found != self.header:
                    raise ResumeError(f"{path} has header {found}; expected {self.header}")
                # A row cut short by a kill is dropped with everything after the checkpoint.
                rows = [r for r in reader if len(r) == len(self.header)][:keep_rows]
            if len(rows) < keep_rows:
                raise ResumeError(
                    f"{path} holds {len(rows)} complete rows; the checkpoint expects {keep_rows}"
                )
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(self.header)
            writer.writerows(rows)
        os.replace(tmp, path)
        self.rows = len(rows)
        self._file: TextIO = path.open("a", newline="")
        self._writer = csv.writer(self._file)

    def append(self, row: Sequence[Any]) -> None:
        self._writer.writerow(row)
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        self._file.close()


def check_resumable(saved: dict[str, Any], config: TrainConfig, where: Path) -> None:
    now = config.to_dict()
    # A setting added after the run was saved counts as its default (what that run used).
    defaults = TrainConfig().to_dict()
    saved = {k: saved.get(k, defaults.get(k)) for k in IDENTITY_FIELDS}
    differ = [k for k in IDENTITY_FIELDS if saved.get(k) != now.get(k)]
    if differ:
        detail = ", ".join(f"{k}: saved {saved.get(k)!r}, now {now.get(k)!r}" for k in differ)
        raise ResumeError(
            f"{where} holds a run with other settings ({detail}); use another --out or the same settings"
        )


def latest_checkpoint(out: Path) -> tuple[Path, dict[str, Any]] | None:
    pointer = out / "checkpoints" / "latest.json"
    if not pointer.exists():
        return None
    state = json.loads(pointer.read_text())
    folder = out / "checkpoints" / state["folder"]
    if not (folder / "model.zip").exists():
        raise ResumeError(f"{pointer} points to {folder}, which has no model.zip")
    return folder, state


def load_finished(out: Path, config: TrainConfig) -> TrainResult:
    summary = json.loads((out / "summary.json").read_text())
    evals = read_evaluations(out / "evaluations.csv")
    return TrainResult(
        out_dir=out,
        num_timesteps=int(summary["num_timesteps"]),
        wall_time_s=float(summary["wall_time_s"]),
        train_steps_per_s=float(summary["train_steps_per_s"]),
        evaluations=evals,
        policy_path=out / summary["policy"],
        episodes=int(summary["episodes"]),
        steps_to_solved=summary["steps_to_solved"],
        config=config.to_dict(),
    )


def save_checkpoint(out: Path, model: Any, run_state: Callable[[], dict[str, Any]]) -> int:
    """Save ``model`` (and its VecNormalize) as the checkpoint of its current step; returns the step.

    Its ``state.json`` holds the step and what ``run_state()`` gives, called once the model is
    saved (the logs' row counts and the clocks: what a resumed run needs). ``checkpoints/latest.json``
    then points to it, and every checkpoint but this one and the one before it is deleted.
    """
    step = int(model.num_timesteps)
    folder_name = f"step_{step:09d}"
    root = out / "checkpoints"
    folder = root / folder_name
    folder.mkdir(parents=True, exist_ok=True)
    model.save(str(folder / "model.zip"))
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        vecnorm.save(str(folder / "vecnormalize.pkl"))
    state = {"folder": folder_name, "num_timesteps": step, **run_state()}
    (folder / "state.json").write_text(json.dumps(state, indent=2) + "\n")
    # The pointer is replaced last and atomically: a kill at any moment leaves a usable one.
    atomic_write_text(root / "latest.json", json.dumps(state, indent=2) + "\n")
    for old in sorted(p for p in root.iterdir() if p.is_dir() and p.name != folder_name)[:-1]:
        shutil.rmtree(old, ignore_errors=True)  # keep this one and the one before it
    return step


def discard_unfinished(out: Path) -> None:
    """Delete the leftovers of a session killed before its first checkpoint: that run starts over."""
    for stale in ("episodes.csv", "evaluations.csv", "summary.json"):
        (out / stale).unlink(missing_ok=True)
    for folder_name in ("tb", "checkpoints"):
        shutil.rmtree(out / folder_name, ignore_errors=True)
