"""What `c4il bench-correspondence` reports: each pair's result, a row per pair set, the table and
the failure lines (the JSON output is the rows' dictionaries)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from typing import Any

from c4il_matcher.bench.truth import Score

#: Mistakes listed per failing pair (the rest are counted).
MAX_MISTAKES = 4


@dataclass
class PairResult:
    """One pair's outcome: its score, r at the reference poses, the solve time, M*'s pairs or an error."""

    learner: str
    expert: str
    score: Score
    reward: float | None = None
    solve_seconds: float | None = None
    n_pairs: int = 0
    error: str | None = None
    named_pairs: list[tuple[str, str]] = field(default_factory=list)

    def failed(self) -> bool:
        if self.error is not None or self.score.correct < self.score.total:
            return True
        return self.score.extra.get("tips_paired") is False

    def as_dict(self) -> dict[str, Any]:
        s = self.score
        return {
            "learner": self.learner,
            "expert": self.expert,
            "correct": s.correct,
            "total": s.total,
            "accuracy": 100.0 * s.correct / s.total if s.total else None,
            "solve_ms": None if self.solve_seconds is None else 1e3 * self.solve_seconds,
            "reward": self.reward,
            "n_pairs": self.n_pairs,
            "error": self.error,
            "mistakes": s.mistakes,
            "pairs": [list(p) for p in self.named_pairs],
            **s.extra,
        }


@dataclass
class Row:
    """One line of the table: a pair set under one preset and solver, with every pair's result."""

    set: str
    preset: str
    solver: str
    results: list[PairResult]

    def as_dict(self) -> dict[str, Any]:
        correct = sum(r.score.correct for r in self.results)
        total = sum(r.score.total for r in self.results)
        solve = [1e3 * r.solve_seconds for r in self.results if r.solve_seconds is not None]
        rewards = [r.reward for r in self.results if r.reward is not None]
        return {
            "set": self.set,
            "preset": self.preset,
            "solver": self.solver,
            "pairs": len(self.results),
            "correct": correct,
            "total": total,
            "accuracy": 100.0 * correct / total if total else None,
            "solve_ms_median": statistics.median(solve) if solve else None,
            "r_min": min(rewards) if rewards else None,
            "r_median": statistics.median(rewards) if rewards else None,
            "failed": sum(r.failed() for r in self.results),
            "errors": sum(r.error is not None for r in self.results),
            "results": [r.as_dict() for r in self.results],
        }


# -------------------------------------------------------------------- output
def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def print_table(rows: list[dict[str, Any]], header: str) -> None:
    print(header)
    print()
    head = (
        f"{'pair set':<19} {'preset':<8} {'solver':<9} {'pairs':>5} {'failing':>7} {'accuracy':>9} "
        f"{'solve ms':>9} {'r min':>8} {'r median':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        acc = "-" if r["accuracy"] is None else f"{r['accuracy']:7.1f} %"
        print(
            f"{r['set']:<19} {r['preset']:<8} {r['solver']:<9} {r['pairs']:>5} {r['failed']:>7} {acc:>9} "
            f"{_fmt(r['solve_ms_median'], '.2f'):>9} {_fmt(r['r_min'], '.3g'):>8} "
            f"{_fmt(r['r_median'], '.3g'):>9}"
        )
    shown = [
        (r, p)
        for r in rows
        if r["set"] in ("pendulums", "human-dolphin")
        for p in r["results"]
        if not p["error"]
    ]
    if shown:
        print()
        print("pairs of the thesis' examples (learner node=expert node)")
        for r, p in shown:
            tips = "" if "tips_paired" not in p else f", tips paired: {'yes' if p['tips_paired'] else 'NO'}"
            pairs = ", ".join(f"{a}={b}" for a, b in p["pairs"])
            print(
                f"  {p['learner']} -> {p['expert']} [{r['preset']}/{r['solver']}] "
                f"r = {p['reward']:.3g}{tips}: {pairs}"
            )
    failing = [line for r in rows for line in failure_lines(r)]
    print()
    if failing:
        print(f"failing pairs ({len(failing)})")
        for line in failing:
            print(f"  {line}")
    else:
        print("failing pairs: none")


def failure_lines(row: dict[str, Any]) -> list[str]:
    """One line per failing pair of a row: what was wrong."""
    out = []
    where = row["set"] if row["set"] == "loads" else f"{row['set']} [{row['preset']}/{row['solver']}]"
    for p in row["results"]:
        name = p["learner"] if row["set"] == "loads" else f"{p['learner']} -> {p['expert']}"
        if p["error"]:
            out.append(f"{where} {name}: {p['error']}")
        elif p.get("tips_paired") is False:
            out.append(f"{where} {name}: tips not paired; pairs {p['pairs']}")
        elif p["total"] and p["correct"] < p["total"]:
            wrong = p["total"] - p["correct"]
            listed = "; ".join(p["mistakes"][:MAX_MISTAKES])
            more = f"; and {wrong - MAX_MISTAKES} more" if wrong > MAX_MISTAKES else ""
            out.append(f"{where} {name}: {wrong}/{p['total']} wrong: {listed}{more}")
    return out
