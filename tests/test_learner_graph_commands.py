"""The command lines and params file of a training graph (`c4il_learner.commands.demo.graph_commands`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from c4il_learner.commands.demo import _trailing_mean, demo_commands, write_summary
from c4il_learner.errors import LearnerError
from c4il_learner.graph.commands import graph_commands, main_process

BAG = Path("bags/inverted_pendulum_expert")
BUDGET = {"timesteps": 1000, "eval_every": 1000, "eval_episodes": 1}


def _param(argv: list[str], name: str) -> str | None:
    values = [a.split(":=", 1)[1] for a in argv if a.startswith(f"{name}:=")]
    return values[-1] if values else None


def test_separate_graph_reads_the_bag_in_the_matcher_or_through_bag_player(tmp_path: Path) -> None:
    own = demo_commands(bag=BAG, out=tmp_path, reward="combined", seed=3, budget=BUDGET)
    assert sorted(own) == ["learner_node", "matcher_node", "sim_node"] and main_process(own) == "learner_node"
    assert _param(own["matcher_node"], "expert_bag") == str(BAG)
    assert (
        _param(own["sim_node"], "auto_reset") == "true"
        and _param(own["learner_node"], "sim_auto_reset") == "true"
    )
    assert _param(own["sim_node"], "seed") == "3"

    replayed = demo_commands(
        bag=BAG,
        out=tmp_path,
        reward="combined",
        seed=3,
        budget=BUDGET,
        expert_source="bag_player",
        auto_reset=False,
    )
    assert sorted(replayed) == ["bag_player", "learner_node", "matcher_node", "sim_node"]
    assert _param(replayed["matcher_node"], "expert_bag") is None
    assert _param(replayed["sim_node"], "auto_reset") == "false"


def test_composed_graph_is_one_process_with_a_section_per_node(tmp_path: Path) -> None:
    commands = demo_commands(
        bag=BAG, out=tmp_path, reward="combined", seed=0, budget=BUDGET, n_envs=2, mode="composed"
    )
    assert list(commands) == ["composed_graph"] and main_process(commands) == "composed_graph"
    argv = commands["composed_graph"]
    path = Path(argv[argv.index("--params-file") + 1])
    sections = json.loads(path.read_text())  # JSON is YAML: what rcl reads
    assert sorted(sections) == [
        "/learner_0/matcher_node",
        "/learner_0/sim_node",
        "/learner_1/matcher_node",
        "/learner_1/sim_node",
        "/learner_node",
    ]
    learner = sections["/learner_node"]["ros__parameters"]
    assert learner["namespaces"] == ["/learner_0", "/learner_1"] and learner["sim_auto_reset"] is True
    assert [sections[f"/learner_{i}/sim_node"]["ros__parameters"]["seed"] for i in (0, 1)] == [0, 1]
    assert sections["/learner_1/matcher_node"]["ros__parameters"]["expert_bag"] == str(BAG)


def test_bad_graph_options_are_refused(tmp_path: Path) -> None:
    base = {"bag": BAG, "learner_params": {}, "matcher_params": {}, "seed": 0}
    with pytest.raises(LearnerError, match="graph mode"):
        graph_commands(**base, mode="threads")  # type: ignore[arg-type]
    with pytest.raises(LearnerError, match="expert_source"):
        graph_commands(**base, expert_source="radio")  # type: ignore[arg-type]
    with pytest.raises(LearnerError, match="composed graph"):
        graph_commands(**base, mode="composed", expert_source="bag_player", params_dir=tmp_path)  # type: ignore[arg-type]


def test_without_an_expert_the_graph_is_the_simulator_and_the_learner(tmp_path: Path) -> None:
    learner = {"reward_mode": "env", "env_id": "HalfCheetah-v5"}
    commands = graph_commands(bag=None, learner_params=learner, matcher_params={}, seed=0)
    assert sorted(commands) == ["learner_node", "sim_node"]
    assert _param(commands["sim_node"], "env_id") == "HalfCheetah-v5"  # the learner's environment
    with pytest.raises(LearnerError, match="needs an expert demonstration"):
        graph_commands(bag=None, learner_params={"reward_mode": "combined"}, matcher_params={}, seed=0)


@pytest.mark.parametrize(("full", "balanced"), [(5, True), (4, True), (3, False), (0, False)])
def test_demo_summary_says_whether_the_pendulum_balances(tmp_path: Path, full: int, balanced: bool) -> None:
    # The learner's own summary.json, as training writes it, with `full` of 5 episodes held.
    final = {"mean_return": 9000.0, "mean_time_balanced_s": 45.0, "full_episodes": full, "episodes": 5}
    result = {"num_timesteps": 160_000, "final_evaluation": final, "best_mean_return": 9300.0}
    (tmp_path / "learner").mkdir()
    (tmp_path / "learner" / "summary.json").write_text(json.dumps(result | {"train_steps_per_s": 400.0}))
    before = {"mean_return": 80.0, "mean_time_balanced_s": 0.5, "full_episodes": 0, "episodes": 5}
    summary = write_summary(tmp_path, before, 540.0, "combined")
    assert summary["balanced"] is balanced and summary["full_episodes_after"] == full
    text = (tmp_path / "summary.md").read_text()
    assert f"{full} of 5 evaluation episodes held the full 50 s" in text
    assert ("The double pendulum balances" in text) is balanced
    assert ("does not balance yet" in text and "docs/performance.md" in text) is not balanced
    assert "0.5 r_env + 0.5 r_corr" in text and f"| 0 of 5 | {full} of 5 |" in text
    assert json.loads((tmp_path / "summary.json").read_text())["verdict"] == summary["verdict"]


def test_learning_curves_are_smoothed_over_training_steps_not_episodes() -> None:
    # Many short episodes, then a few long ones: the trailing mean follows the long ones at once.
    steps = [10 * (i + 1) for i in range(1000)] + [10_000 + 1000 * (i + 1) for i in range(5)]
    values = [1.0] * 1000 + [100.0] * 5
    values[3] = math.nan  # an episode without this return is skipped, not counted as 0
    smooth = _trailing_mean(steps, values, window=1500)
    assert smooth[0] == 1.0 and smooth[3] == 1.0
    assert smooth[-1] == 100.0  # only the long episodes of the last 1,500 steps
    assert smooth[1000] == pytest.approx((100.0 + 1.0 * 50) / 51)
