"""Drawings of a correspondence: both skeletons side by side, matched joints joined by lines.

As in the thesis' figures 3.2, 4.3 and 4.4. Each skeleton is drawn in the frame in which the
reward compares it (:meth:`CorrespondenceModel.common_poses`: from its root, base axes turned to
the body's frame, in units of its reach under ``scale_by_reach``), so two robots of different size
or base height are drawn alike; each body's axes are drawn at its root, and what its file called
them is written below. matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from c4il_matcher.body.body_frame import axes_text, cues_text
from c4il_matcher.body.kinematics import Configuration

if TYPE_CHECKING:
    from c4il_matcher.reward.model import CorrespondenceModel

FloatArray = NDArray[np.float64]


def _plane(points: FloatArray) -> tuple[int, int]:
    """(horizontal, vertical) axes to draw: a side view (x or y against z), or a top view for flat robots."""
    spread = points.max(axis=0) - points.min(axis=0)
    horizontal = 0 if spread[0] >= spread[1] else 1
    if spread[2] < 0.1 * max(spread[0], spread[1]):  # flat (the ant): look from above
        return 0, 1
    return horizontal, 2


def _label(name: str) -> str:
    """A merged node's label: its first joint and how many more (``hip_z +2``)."""
    parts = name.split("+")
    return name if len(parts) == 1 else f"{parts[0]} +{len(parts) - 1}"


def draw_correspondence(
    model: CorrespondenceModel,
    path: str | os.PathLike[str],
    q_learner: Configuration | None = None,
    q_expert: Configuration | None = None,
    title: str | None = None,
) -> None:
    """Write a PNG of both skeletons (learner left, expert right) with the matched pairs joined.

    :param model: a built correspondence model.
    :param path: output file (PNG).
    :param q_learner: learner configuration to draw (default: the reference configuration).
    :param q_expert: expert configuration to draw (default: the reference configuration).
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    p = model.params
    ql = q_learner if q_learner is not None else p.learner_reference
    qe = q_expert if q_expert is not None else p.expert_reference
    zeros_l, zeros_e = np.zeros(model.learner.chain.n_joints), np.zeros(model.expert.chain.n_joints)
    pl = model.common_poses("learner", zeros_l if ql is None else ql)[:, :3, 3]
    pe = model.common_poses("expert", zeros_e if qe is None else qe)[:, :3, 3]
    h, v = _plane(np.vstack([pl, pe]))
    xl, yl = pl[:, h], pl[:, v]
    xe, ye = pe[:, h], pe[:, v]
    # Side by side: shift the expert right of the learner with a gap of a quarter of the width.
    width = max(float(np.ptp(xl)), float(np.ptp(xe)), float(np.ptp(yl)), float(np.ptp(ye)), 1e-3)
    shift = float(xl.max() - xe.min()) + 0.6 * width
    xe = xe + shift

    fig, ax = plt.subplots(figsize=(8, 6), dpi=100)
    corr = model.correspondence
    cmap = plt.get_cmap("viridis")
    for (i, a), score in zip(corr.pairs, corr.pair_scores, strict=True):
        ax.plot(
            [xl[i], xe[a]], [yl[i], ye[a]], "--", color=cmap(0.2 + 0.7 * score), lw=1.0, alpha=0.8, zorder=1
        )
    for graph, xs, ys, colour in ((model.learner, xl, yl, "tab:blue"), (model.expert, xe, ye, "tab:orange")):
        for a, b in graph.edges:
            ax.plot([xs[a], xs[b]], [ys[a], ys[b]], "-", color=colour, lw=3, zorder=2)
        ax.scatter(xs, ys, s=40, color=colour, edgecolor="black", zorder=3, label=graph.name)
        for k, name in enumerate(graph.node_names):
            ax.annotate(_label(name), (xs[k], ys[k]), textcoords="offset points", xytext=(4, 4), fontsize=7)
    # Each body's found frame: its axes in the drawing's plane at its root, and what its file said.
    names = {0: "forward", 1: "left", 2: "up"}
    arrow = 0.15 * width
    notes = []
    for side, graph, xs, ys, colour in (
        ("learner", model.learner, xl, yl, "tab:blue"),
        ("expert", model.expert, xe, ye, "tab:orange"),
    ):
        root = int(np.flatnonzero(graph.node_parents < 0)[0])
        for axis, (dx, dy) in ((h, (arrow, 0.0)), (v, (0.0, arrow))):
            ax.annotate(
                names[axis],
                xy=(xs[root] + dx, ys[root] + dy),
                xytext=(xs[root], ys[root]),
                arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.5},
                fontsize=7,
                color=colour,
                zorder=4,
            )
        rotation, cues = model.base_frame(side)
        notes.append(f"{graph.name}: {axes_text(rotation)} of its file ({cues_text(cues)})")
    fig.text(0.01, 0.01, "\n".join(notes), fontsize=7, va="bottom")
    axes = "xyz"
    unit = "reach" if p.scale_by_reach else "m"
    ax.set_xlabel(f"{axes[h]} ({unit}; expert shifted by {shift:.2f})")
    ax.set_ylabel(f"{axes[v]} ({unit})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    reward = model.reward(
        model.learner.chain.as_array(np.zeros(model.learner.chain.n_joints) if ql is None else ql),
        model.expert.chain.as_array(np.zeros(model.expert.chain.n_joints) if qe is None else qe),
    )
    ax.set_title(
        title or f"{model.learner.name} vs {model.expert.name}: {len(corr.pairs)} pairs, r = {reward:.3f}"
    )
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(os.fspath(path), format="png")
    plt.close(fig)
