"""The thesis' correspondence figures, regenerated from the shipped robots by c4il_matcher's
model and its drawing (`c4il_matcher.plot.draw_correspondence`):

- ``fig3_2_pendulum_vs_double_pendulum.png``: InvertedDoublePendulum (learner) against
  InvertedPendulum (expert), the pair of the main experiment (thesis figure 3.2);
- ``fig4_3_pendulum_vs_cartpole.png``: a cart-pole against the single pendulum (figure 4.3);
- ``fig4_4_human_vs_dolphin.png``: a dolphin skeleton against a human skeleton (figure 4.4).

Each is drawn at the robots' reference configurations, with the settings of a correspondence
preset (``c4il_matcher.matching.presets``: ``body`` by default, ``thesis`` for the thesis' own).
"""

from __future__ import annotations

from pathlib import Path

from c4il_learner.errors import LearnerError

# (file stem, learner robot, expert robot, title)
FIGURES: tuple[tuple[str, str, str, str], ...] = (
    (
        "fig3_2_pendulum_vs_double_pendulum",
        "inverted_double_pendulum",
        "inverted_pendulum",
        "thesis fig. 3.2: double pendulum vs single pendulum",
    ),
    (
        "fig4_3_pendulum_vs_cartpole",
        "cartpole",
        "inverted_pendulum",
        "thesis fig. 4.3: cart-pole vs pendulum",
    ),
    ("fig4_4_human_vs_dolphin", "dolphin", "human", "thesis fig. 4.4: dolphin vs human skeleton"),
)


def write_correspondence_figures(out: Path, preset: str = "body") -> list[Path]:
    """Write the three figures of `FIGURES` into ``out`` under ``preset``; returns their paths.

    :raises LearnerError: c4il_matcher could not build or draw a correspondence (its message says why).
    """
    from c4il_matcher.errors import MatcherError
    from c4il_matcher.matching.presets import preset_params
    from c4il_matcher.plot import draw_correspondence
    from c4il_matcher.reward.model import model_for

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, learner, expert, title in FIGURES:
        path = out / f"{stem}.png"
        try:
            model = model_for(learner, expert, preset_params(preset))
            draw_correspondence(model, path, title=f"{title} (preset {preset})")
        except MatcherError as exc:
            raise LearnerError(f"correspondence {learner} <- {expert} failed: {exc}") from exc
        written.append(path)
    return written
