"""The cheetah -> ant correspondence under each choice it needs: which pairs it makes and how alike
the two bodies look at their reference poses. Writes the table of
docs/results/cheetah2ant/correspondence.md and the figures beside it.

    .venv/bin/python scripts/cheetah2ant_correspondence.py docs/results/cheetah2ant [BAG]

A pair is "right" when an ant leg's node lands on the cheetah leg on the same end of the body
(Ant-v5 runs along +x, so legs 1 and 4, at +x, are its front legs and 2 and 3 its back legs), and a
foot is "on a foot" when it lands on one of the cheetah's foot tips.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from c4il_learner.experiments.kinds import ANT_REST_POSE
from c4il_matcher.body.robots import load_robot
from c4il_matcher.matching.presets import preset_params
from c4il_matcher.plot import draw_correspondence
from c4il_matcher.reward.expert_alignment import ExpertTrajectories
from c4il_matcher.reward.model import CorrespondenceModel

FRONT, BACK = ("1", "4"), ("2", "3")
BAG = "bags/half_cheetah_expert"
DEFAULT: dict[str, Any] = {"learner_reference": ANT_REST_POSE, "expert_held": ["rootx"]}
CHOICES: list[tuple[str, str, dict[str, Any]]] = [
    ("body preset", "the preset as it is: both robots at q = 0 (the ant's legs flat)", {}),
    (
        "+ ant rest pose",
        "the ant's reference: its rest pose (ankles at ±0.524)",
        {"learner_reference": ANT_REST_POSE},
    ),
    ("+ rootx held (default)", "the cheetah's forward travel held at 0", DEFAULT),
    ("default, ant forward = y", "the ant's forward axis taken as +y", {**DEFAULT, "learner_axes": "y,z"}),
    (
        "default, metres",
        "positions in metres, not in each robot's reach",
        {**DEFAULT, "scale_by_reach": False},
    ),
    (
        "default, cheetah lowered",
        "the cheetah 0.6 reach lower (its torso near the ant's)",
        {**DEFAULT, "base_offset": (0.0, 0.0, -0.6)},
    ),
]


def _leg_score(pairs: list[tuple[str, str]], front: tuple[str, ...]) -> tuple[int, int]:
    right = feet = 0
    for learner, expert in pairs:
        leg = learner.rsplit("_", 1)[-1]
        if not leg.isdigit():
            continue
        side = "f" if leg in front else "b"
        right += expert.startswith(side)
        feet += learner.startswith("foot") and expert.endswith("_tip")
    return right, feet


def main(out: Path, bag: str) -> int:
    out.mkdir(parents=True, exist_ok=True)
    ant, cheetah = load_robot("ant"), load_robot("half_cheetah")
    demo = ExpertTrajectories.load(bag, list(cheetah.with_rule("body").chain.joint_names))
    samples = np.concatenate(demo.episodes)
    rows = [
        "| choice | what it changes | leg nodes on the right cheetah leg | feet on a foot "
        "| r at the references | r, ant at rest, over the demonstration (mean; last sample) | pairs |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, what, overrides in CHOICES:
        params = preset_params("body", **overrides)
        model = CorrespondenceModel.build(ant, cheetah, params)
        corr = model.correspondence
        pairs = [(corr.learner_nodes[i], corr.expert_nodes[a]) for i, a in corr.pairs]
        q_ant = ant.chain.as_array(
            np.zeros(ant.chain.n_joints) if params.learner_reference is None else params.learner_reference
        )
        reward = math.exp(-model.distance(q_ant, np.zeros(cheetah.chain.n_joints)) / params.tau)
        over_demo = model.reward_batch(q_ant, samples)
        front = ("1", "2") if overrides.get("learner_axes") == "y,z" else FRONT
        right, feet = _leg_score(pairs, front)
        legs = ", ".join(f"{a}->{b}" for a, b in pairs if a[-1].isdigit())
        rows.append(
            f"| {name} | {what} | {right}/12 | {feet}/4 | {reward:.3f} | {over_demo.mean():.3f}; "
            f"{over_demo[-1]:.3f} | {legs} |"
        )
        slug = name.split(" (")[0].strip("+ ").replace(", ", "_").replace(" = ", "_").replace(" ", "_")
        figure = "correspondence.png" if "(default)" in name else f"correspondence_{slug}.png"
        draw_correspondence(model, out / figure)
        print(f"{name}: {right}/12 right, {feet}/4 feet, r = {reward:.3f}", flush=True)
    (out / "correspondence_choices.md").write_text("\n".join(rows) + "\n")
    print(f"wrote {out / 'correspondence_choices.md'}")
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    sys.exit(main(Path(args[0] if args else "docs/results/cheetah2ant"), args[1] if len(args) > 1 else BAG))
