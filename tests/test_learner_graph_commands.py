"""The command lines and params file of a training graph (`c4il_learner.demo.graph_commands`)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from c4il_learner.demo import demo_commands, graph_commands, main_process
from c4il_learner.errors import LearnerError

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
