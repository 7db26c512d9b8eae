"""`c4il export-policy`: a trained policy as ONNX, run by onnxruntime, gives the SB3 policy's
actions to 1e-5 (normalisation and clipping inside the graph), and its metadata says what a robot
needs: the environment, the joints, the action order and bounds, the observation layout."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import onnxruntime
import pytest

from c4il_learner import cli
from c4il_learner.deployment.policy_export import compare, read_metadata, sample_observations
from c4il_sim.env.core import SimCore
from c4il_sim.env.policy import load_policy

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "inverted_pendulum_expert"
WALKER = ROOT / "bags" / "policies" / "cheetah2walker_correspondence.zip"
TINY = ["--n-steps", "64", "--batch-size", "64", "--n-epochs", "1", "--eval-episodes", "1"]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export") / "run"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    code = cli.main([
        "train", "--env", "InvertedDoublePendulum-v5", "--reward", "combined", "--expert-bag", str(BAG),
        "--timesteps", "256", "--seed", "1", "--out", str(out), "--eval-every", "256", *TINY,
    ])  # fmt: skip
    assert code == 0
    return out


def _session(path: Path) -> onnxruntime.InferenceSession:
    return onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def test_a_run_folder_exports_and_onnxruntime_agrees_with_sb3(
    run_folder: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "idp.onnx"
    assert cli.main(["export-policy", str(run_folder), "--onnx", str(out)]) == 0
    said = capsys.readouterr().out
    assert "InvertedDoublePendulum-v5, 9 observations -> 1 actions on slider, normalised true" in said
    assert "on 1000 observations: largest difference" in said

    meta = read_metadata(out)
    assert meta["c4il.env_id"] == "InvertedDoublePendulum-v5"
    assert json.loads(meta["c4il.joint_names"]) == ["slider", "hinge", "hinge2"]
    assert json.loads(meta["c4il.action_joints"]) == ["slider"]
    assert (json.loads(meta["c4il.action_low"]), json.loads(meta["c4il.action_high"])) == ([-1.0], [1.0])
    layout = json.loads(meta["c4il.observation_layout"])
    assert [p["kind"] for p in layout] == ["position", "sin", "cos", "velocity", "external"]
    assert sum(p["size"] for p in layout) == int(meta["c4il.observation_dim"]) == 9
    assert meta["c4il.source"] == "policy.zip" and meta["c4il.normalised"] == "true"

    policy = load_policy(run_folder / "policy.zip")
    assert compare(policy, out, sample_observations(policy, 1000)) <= 1e-5
    # and on the observations of a real episode, fed one at a time as a robot would
    core, session, worst = SimCore("InvertedDoublePendulum-v5", seed=0), _session(out), 0.0
    obs = core.reset()
    for _ in range(200):
        ours = session.run(["action"], {"observation": obs.astype(np.float32)[None]})[0][0]
        worst = max(worst, float(np.abs(ours - policy(obs)).max()))
        step = core.step(ours)
        obs = core.reset() if step.terminated or step.truncated else step.observation
    core.close()
    assert worst <= 1e-5


def test_the_actions_are_clipped_to_the_bounds_inside_the_graph(tmp_path: Path) -> None:
    out = tmp_path / "walker.onnx"
    assert cli.main(["export-policy", str(WALKER), "--env-id", "Walker2d-v5", "--onnx", str(out)]) == 0
    meta = read_metadata(out)
    assert json.loads(meta["c4il.action_joints"])[0] == "thigh_joint" and meta["c4il.normalised"] == "true"
    policy = load_policy(WALKER)
    far = sample_observations(policy, 1000, seed=5) * 50.0  # far outside: the actions saturate
    actions = _session(out).run(["action"], {"observation": far})[0]
    assert np.isin(actions, [-1.0, 1.0]).mean() > 0.2, "the test needs saturated actions to check the clip"
    assert actions.min() >= -1.0 and actions.max() <= 1.0
    assert compare(policy, out, far) <= 1e-5


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([str(ROOT / "bags" / "inverted_pendulum_expert.zip")], "not in a run folder.*--env-id"),
        (["/no/such/run"], "no policy at '/no/such/run': expected a `c4il train` run folder"),
        (
            [str(ROOT / "bags" / "policies" / "cheetah2ant_correspondence.zip"), "--env-id", "Ant-v5"],
            "takes 27 observations.*Ant-v5 has 105.*--no-contact-forces",
        ),
    ],
)
def test_what_cannot_be_exported_is_said_and_no_file_is_left(
    args: list[str], message: str, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "p.onnx"
    assert cli.main(["export-policy", *args, "--onnx", str(out)]) == 2
    assert __import__("re").search(message, capsys.readouterr().out)
    assert list(tmp_path.iterdir()) == []
