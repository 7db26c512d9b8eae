"""The thesis' correspondence figures, regenerated from the shipped robots and c4il_matcher's model.

- ``fig3_2_pendulum_vs_double_pendulum.png``: InvertedPendulum (expert) against
  InvertedDoublePendulum (learner), the pair of the main experiment (thesis figure 3.2);
- ``fig4_3_pendulum_vs_cartpole.png``: the single pendulum against a cart-pole (figure 4.3);
- ``fig4_4_human_vs_dolphin.png``: a human skeleton against a dolphin skeleton (figure 4.4).

Each figure draws both embodiment graphs at their reference configuration (nodes at the joint
origins, edges along the links), side by side in the plane where the robots extend most, and a
dashed line for every pair of the bidirectional correspondence M*, labelled with its score.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from c4il_learner.errors import LearnerError

# (file stem, expert robot, learner robot, title)
FIGURES: tuple[tuple[str, str, str, str], ...] = (
    (
        "fig3_2_pendulum_vs_double_pendulum",
        "inverted_pendulum",
        "inverted_double_pendulum",
        "thesis fig. 3.2",
    ),
    ("fig4_3_pendulum_vs_cartpole", "inverted_pendulum", "cartpole", "thesis fig. 4.3"),
    ("fig4_4_human_vs_dolphin", "human", "dolphin", "thesis fig. 4.4"),
)


def _plane(points: np.ndarray) -> tuple[int, int]:
    """The two coordinate axes along which ``points`` (N, 3) spread most (horizontal, vertical)."""
    spread = points.max(axis=0) - points.min(axis=0)
    # Sorted, so that z (axis 2), when it is one of the two, is the vertical: robots stand along z.
    a, b = sorted(int(i) for i in np.argsort(spread)[-2:])
    return a, b


def draw_correspondence(model: Any, path: Path, title: str) -> Path:
    """Draw one `c4il_matcher.reward.CorrespondenceModel` to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    expert, learner = model.expert, model.learner
    pe = expert.poses()[:, :3, 3]
    pl = learner.poses()[:, :3, 3]
    h, v = _plane(np.concatenate([pe, pl]))
    xe, ye = pe[:, h] - pe[:, h].min(), pe[:, v]
    xl, yl = pl[:, h] - pl[:, h].min(), pl[:, v]
    gap = 0.6 * max(float(np.ptp(xe)), float(np.ptp(xl)), float(np.ptp(ye)), float(np.ptp(yl)), 0.3)
    xl = xl + float(xe.max()) + gap
    fig, ax = plt.subplots(figsize=(8, 5))
    for xs, ys, graph, color, label in (
        (xe, ye, expert, "tab:blue", f"expert: {expert.name}"),
        (xl, yl, learner, "tab:red", f"learner: {learner.name}"),
    ):
        for a, b in graph.edges:
            ax.plot([xs[a], xs[b]], [ys[a], ys[b]], color=color, linewidth=2.5, alpha=0.8)
        ax.scatter(xs, ys, color=color, s=45, zorder=3, label=label)
        for k, name in enumerate(graph.node_names):
            ax.annotate(
                name, (xs[k], ys[k]), textcoords="offset points", xytext=(4, 4), fontsize=7, color=color
            )
    corr = model.correspondence
    m = np.asarray(corr.M)
    scores = np.asarray(corr.scores)
    for i, a in zip(*np.nonzero(m), strict=True):
        ax.plot([xl[i], xe[a]], [yl[i], ye[a]], color="grey", linestyle="--", linewidth=0.9, alpha=0.8)
        mid = (0.5 * (xl[i] + xe[a]), 0.5 * (yl[i] + ye[a]))
        ax.annotate(f"{scores[i, a]:.2f}", mid, fontsize=6, color="dimgrey")
    ax.set_aspect("equal", adjustable="datalim")
    axes = "xyz"
    ax.set_xlabel(f"{axes[h]} (m, graphs side by side)")
    ax.set_ylabel(f"{axes[v]} (m)")
    ax.set_title(f"{title}: correspondence M* ({len(corr.pairs)} pairs, solver {corr.solver})")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_correspondence_figures(out: Path) -> list[Path]:
    """Write the three figures of `FIGURES` into ``out``; returns their paths.

    :raises LearnerError: c4il_matcher could not build a correspondence (the message says which).
    """
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.reward import model_for

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, expert, learner, title in FIGURES:
        try:
            model = model_for(learner, expert)
        except MatcherError as exc:
            raise LearnerError(f"correspondence {expert} -> {learner} failed: {exc}") from exc
        written.append(draw_correspondence(model, out / f"{stem}.png", title))
    return written
