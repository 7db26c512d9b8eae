"""`c4il score-reward` (c4il_learner.commands.score_reward): policies' episodes scored under reward variants.

Real MuJoCo, the real cheetah demonstration and a real (untrained) PPO policy file. The known
answer: a weighted geometric mean never exceeds the weighted arithmetic mean of the same kernels,
so the same episode scores no more under ``combine: product`` than under ``sum``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from c4il_learner.cli import main
from c4il_learner.commands.score_reward import ZERO_POLICY, parse_variant, probe
from c4il_learner.errors import ConfigError
from c4il_learner.training.config import TrainConfig
from c4il_matcher.matching.presets import preset_params
from c4il_matcher.reward.motion import MOTION_TERMS

BAG = Path(__file__).resolve().parents[1] / "bags" / "half_cheetah_runner"


def _config() -> TrainConfig:
    return TrainConfig(
        env_id="Walker2d-v5",
        reward_mode="env",  # the probe scores the correspondence reward whatever the run trained on
        expert_bag=str(BAG),
        expert_robot="half_cheetah",
        learner_robot="walker2d",
        preset="motion",
        alignment="window",
        early_termination=False,
    )


@pytest.fixture(scope="module")
def untrained_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import torch
    from stable_baselines3 import PPO

    from c4il_sim.env.core import SimCore

    torch.set_num_threads(1)
    folder = tmp_path_factory.mktemp("policy")
    with SimCore("Walker2d-v5", seed=0) as core:
        PPO("MlpPolicy", core.env, n_steps=64, batch_size=32, seed=0, device="cpu").save(
            folder / "policy.zip"
        )
    return folder / "policy.zip"


def test_product_never_scores_above_sum_and_rows_cover_every_pair(untrained_policy: Path) -> None:
    rows = probe(
        _config(),
        [("ppo", str(untrained_policy)), (ZERO_POLICY, ZERO_POLICY)],
        [("sum", {}), ("product", {"combine": "product"})],
        steps=60,
        seed=3,
    )
    assert [(r.variant, r.policy) for r in rows] == [
        ("sum", "ppo"),
        ("sum", ZERO_POLICY),
        ("product", "ppo"),
        ("product", ZERO_POLICY),
    ]
    by = {(r.variant, r.policy): r for r in rows}
    for policy in ("ppo", ZERO_POLICY):
        s, p = by["sum", policy], by["product", policy]
        assert s.steps == p.steps == 60  # no early termination: the episode runs to the step limit
        assert 0.0 < p.mean_reward < s.mean_reward <= 1.0
    # the term kernels are those at the sample r was scored on: under the sum, r is their weighted mean
    weights = preset_params("motion").term_weights
    for policy in ("ppo", ZERO_POLICY):
        row = by["sum", policy]
        assert sorted(row.terms) == sorted(MOTION_TERMS)
        rebuilt = sum(weights[t] * row.terms[t] for t in MOTION_TERMS) / sum(weights.values())
        assert rebuilt == pytest.approx(row.mean_reward, rel=1e-9)
    assert by["sum", "ppo"].ratio_to_first == 1.0
    assert by["sum", ZERO_POLICY].ratio_to_first == pytest.approx(
        by["sum", ZERO_POLICY].mean_reward / by["sum", "ppo"].mean_reward
    )


def test_the_command_writes_its_table(untrained_policy: Path, tmp_path: Path) -> None:
    config = tmp_path / "config.json"
    config.write_text(json.dumps(_config().to_dict()))
    out = tmp_path / "probe.md"
    argv = ["score-reward", "--config", str(config), "--policy", f"ppo={untrained_policy}"]
    assert main([*argv, "--policy", "zero", "--steps", "20", "--out", str(out)]) == 0
    table = out.read_text()
    assert (
        "| run | ppo | 20 |" in table and "| run | zero | 20 |" in table and "base_velocity kernel" in table
    )
    rows = json.loads(out.with_suffix(".json").read_text())
    assert [r["policy"] for r in rows] == ["ppo", "zero"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policy", "walk=nowhere.zip"], "no file 'nowhere.zip'"),
        (["--policy", "zero", "--variant", "bad={not json"], "JSON object"),
        (["--policy", "zero", "--variant", 'w={"w_pose": 2}'], "w_pose"),
        (["--policy", "nameonly"], "NAME=VALUE"),
    ],
)
def test_bad_arguments_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    config = tmp_path / "config.json"
    config.write_text(json.dumps(_config().to_dict()))
    assert main(["score-reward", "--config", str(config), *extra, "--steps", "5"]) == 2
    assert message in capsys.readouterr().err


def test_a_run_without_an_expert_is_refused() -> None:
    with pytest.raises(ConfigError, match="no expert_bag"):
        probe(TrainConfig(env_id="Walker2d-v5"), [(ZERO_POLICY, ZERO_POLICY)], [("run", {})], 5, 0)
    with pytest.raises(ConfigError, match="JSON object"):
        parse_variant("x=[1, 2]")
