"""`c4il experiment ip2idp` with a tiny budget: every file, a table row per mode, valid PNGs, and an
interrupted experiment finishing only the runs that were missing."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from c4il_learner.errors import ConfigError
from c4il_learner.experiments.runner import (
    ExperimentSettings,
    RunSpec,
    SubprocessRunner,
    is_finished,
    run_experiment,
)

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = {
    "total_timesteps": 768,
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 2,
    "eval_every": 256,
    "eval_episodes": 1,
    "checkpoint_every": 256,
    "progress_every": 0,
    "expert_bag": str(BAG),
}


class RecordingRunner(SubprocessRunner):
    """The real subprocess runner, remembering which runs it was asked to do."""

    def __init__(self) -> None:
        super().__init__()
        self.ran: list[str] = []

    def __call__(self, spec: RunSpec) -> int:
        self.ran.append(spec.name)
        return super().__call__(spec)


def _settings(out: Path, modes: tuple[str, ...]) -> ExperimentSettings:
    return ExperimentSettings(out_dir=out, modes=modes, seeds=(0, 1), base_config=dict(TINY), workers=2)


def test_experiment_files_table_plots_and_resume(tmp_path: Path) -> None:
    out = tmp_path / "exp"
    # An experiment interrupted after its first runs: here, the vanilla runs were done.
    first = RecordingRunner()
    run_experiment(_settings(out, ("env",)), runner=first, log=lambda _l: None)
    assert sorted(first.ran) == ["env_s0", "env_s1"]

    lines: list[str] = []
    runner = RecordingRunner()
    results = run_experiment(
        _settings(out, ("env", "correspondence", "combined")), runner=runner, log=lines.append
    )
    assert sorted(runner.ran) == ["combined_s0", "combined_s1", "correspondence_s0", "correspondence_s1"]
    assert any("2 finished already, 4 to run" in line for line in lines)

    for name in ("results.json", "results.md", "experiment.json"):
        assert (out / name).is_file(), name
    pngs = [
        *(
            f"training_reward_{m}{s}.png"
            for m in ("env", "correspondence", "combined")
            for s in ("", "_rescaled")
        ),
        "evaluation_return.png",
        "time_balanced.png",
    ]
    for name in pngs:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000, name

    stored = json.loads((out / "results.json").read_text())
    assert len(stored["runs"]) == 6 and all(r["finished"] for r in stored["runs"])
    for run in stored["runs"]:
        steps = [e["step"] for e in run["evaluations"]]
        assert steps[0] == 256 and steps[-1] >= 768 and steps == sorted(steps)
        config = json.loads((out / run["folder"] / "config.json").read_text())
        assert (config["reward_mode"], config["seed"]) == (run["mode"], run["seed"])
        assert config["total_timesteps"] == 768 and config["n_steps"] == 64  # same settings for every mode
    assert results["per_mode"]["combined"]["finished"] == 2

    table = (out / "results.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| ")]
    for label in ("vanilla RL (env)", "correspondence only", "combined"):
        assert sum(1 for r in rows if r.startswith(f"| {label} |")) == 1, label
        assert f"## {label}" in table

    # Everything finished: running it again starts nothing and rewrites the report.
    idle = RecordingRunner()
    run_experiment(_settings(out, ("env", "correspondence", "combined")), runner=idle, log=lambda _l: None)
    assert idle.ran == []

    # A fresh clone holds the kept records (finished/, committed) and no run folders (runs/, not):
    # the next part starts nothing either, and the report reads every run from its record.
    kept = sorted(p.name for p in (out / "finished").iterdir())
    assert kept == sorted(r["mode"] + f"_s{r['seed']}" for r in stored["runs"])
    assert all((out / "finished" / k / "evaluations.csv").is_file() for k in kept)
    shutil.rmtree(out / "runs")
    fresh = RecordingRunner()
    again = run_experiment(
        _settings(out, ("env", "correspondence", "combined")), runner=fresh, log=lambda _l: None
    )
    assert fresh.ran == []
    # (as JSON text: the pendulum's forward velocity is NaN, which is not equal to itself)
    assert json.dumps([r["evaluations"] for r in again["runs"]]) == json.dumps(
        [r["evaluations"] for r in stored["runs"]]
    )
    assert all(r["finished"] and r["folder"].startswith("finished/") for r in again["runs"])


def test_unfinished_run_is_not_counted_as_finished(tmp_path: Path) -> None:
    spec = _settings(tmp_path, ("env",)).specs()[0]
    assert not is_finished(spec)
    spec.out_dir.mkdir(parents=True)
    (spec.out_dir / "summary.json").write_text(json.dumps({"num_timesteps": 100}))
    assert not is_finished(spec)  # a smaller budget than asked for: resumed, not skipped
    (spec.out_dir / "summary.json").write_text(json.dumps({"num_timesteps": 768}))
    assert is_finished(spec)


def test_bad_settings_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="reward_mode 'bc'"):
        _settings(tmp_path, ("bc",)).specs()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "c4il_learner.cli",
            "experiment",
            "ip2idp",
            "--modes",
            "env,vanilla",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "--modes 'env,vanilla'" in proc.stderr


@pytest.mark.timeout(600)
def test_cheetah2walker_trains_the_walker_on_every_kind_of_reward_and_reports_its_scaled_speed(
    tmp_path: Path,
) -> None:
    out = tmp_path / "c2w"
    cmd = [sys.executable, "-m", "c4il_learner.cli", "experiment", "cheetah2walker", "--seeds", "1"]
    cmd += ["--modes", "env,combined,gw_combined", "--timesteps", "512", "--eval-every", "512"]
    cmd += ["--eval-episodes", "1", "--workers", "2", "--out", str(out), "--config", str(tmp_path / "c.json")]
    (tmp_path / "c.json").write_text(json.dumps({"n_steps": 256, "batch_size": 64, "n_epochs": 1}))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=540)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    stored = json.loads((out / "results.json").read_text())
    assert stored["experiment"] == "cheetah2walker" and all(r["finished"] for r in stored["runs"])
    for run in stored["runs"]:
        config = json.loads((out / run["folder"] / "config.json").read_text())
        assert (config["env_id"], config["expert_robot"], config["learner_robot"]) == (
            "Walker2d-v5",
            "half_cheetah",
            "walker2d",
        )
        # GWIL's setting and the motion reward, in every mode; the RL Zoo's network for Walker2d
        assert (config["preset"], config["alignment"], config["early_termination"]) == (
            "motion",
            "window",
            False,
        )
        assert config["net_arch"] == [64, 64] and config["expert_bag"] == "bags/half_cheetah_runner"
        final = run["evaluations"][-1]
        assert np.isfinite(final["mean_forward_velocity"]) and abs(final["mean_forward_velocity"]) < 5.0
    # the combined run's correspondence reward: finite, in (0, 1], per step of every episode
    episodes = (out / "runs" / "combined_s0" / "episodes.csv").read_text().splitlines()
    column = episodes[0].split(",").index("corr_return")
    lengths = episodes[0].split(",").index("length")
    for row in episodes[1:]:
        cells = row.split(",")
        assert 0.0 < float(cells[column]) <= int(cells[lengths])
    assert (out / "runs" / "gw_combined_s0" / "gw_episodes.csv").is_file()
    table = (out / "results.md").read_text()
    assert "forward velocity (final)" in table and "| GWIL + env (gw_combined) | 1/1 |" in table
    # the yardstick: the cheetah's 3.73 m/s scaled by sqrt(reach ratio) ~ 1.2, and each run's fraction
    target = stored["target_speed"]
    assert target["forward_joint"] == "rootx" and 4.0 < target["target"] < 5.0
    assert "of target (final)" in table and f"**{target['target']:.2f} m/s**" in table
    fraction = stored["per_mode"]["env"]["final_speed_fraction"]["mean"]
    speed = stored["per_mode"]["env"]["final_forward_velocity"]["mean"]
    assert fraction == pytest.approx(speed / target["target"])
    for name in ("evaluation_return.png", "forward_velocity.png", "training_reward_gw_combined.png"):
        assert (out / name).read_bytes()[:8] == PNG_MAGIC, name

    # the gait figure: the expert's two toes and the walker's, per mode, in Froude units
    cmd = [
        sys.executable,
        "-m",
        "c4il_learner.cli",
        "experiment",
        "gait",
        "--out",
        str(out),
        "--seconds",
        "1",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (out / "gait.png").read_bytes()[:8] == PNG_MAGIC
    gait = json.loads((out / "gait.json").read_text())
    assert [p["mode"] for p in gait["panels"]] == ["expert", "env", "combined", "gw_combined"]
    expert, walker = gait["panels"][0], gait["panels"][1]
    assert sorted(expert["feet"]) == ["bfoot_tip", "ffoot_tip"]
    assert sorted(walker["feet"]) == ["foot_left_tip", "foot_tip"]
    # 1 s of the walker (0.008 s steps, unless it fell), the expert's 1 s of 0.05 s samples
    assert 2 <= len(walker["time"]) <= 126 and len(expert["time"]) == 21
    toes = np.array(list(walker["feet"].values()))
    assert (
        np.isfinite(toes).all() and (toes > -0.1).all() and (toes < 1.0).all()
    )  # above ground, below the hip


def test_the_locomotion_pairs_share_gwils_setting_and_the_learners_own_ppo_set() -> None:
    from c4il_learner.experiments.kinds import ANT_REST_POSE, KINDS
    from c4il_learner.training.config import TrainConfig
    from c4il_learner.training.ppo_sets import ZOO_SETS

    for name, env_id in (("cheetah2ant", "Ant-v5"), ("cheetah2walker", "Walker2d-v5")):
        kind = KINDS[name]
        config = TrainConfig.from_dict({**kind.base_config, "expert_bag": kind.expert_bag})
        config.validate()
        assert (config.env_id, config.preset, config.alignment, config.early_termination) == (
            env_id,
            "motion",
            "window",
            False,
        )
        assert all(getattr(config, k) == v for k, v in ZOO_SETS[env_id].items()), name
        assert (kind.timesteps, kind.seeds, kind.yardstick) == (1_000_000, 3, "forward_velocity")
    assert KINDS["cheetah2ant"].base_config["match_overrides"] == {"learner_reference": ANT_REST_POSE}
