"""The gait figure's foot heights, against MuJoCo's own geometry (free and planar bases)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from c4il_learner.errors import ConfigError
from c4il_learner.experiments.gait import foot_heights, write_gait_figure
from c4il_sim.env.core import SimCore


def _capsule_end_heights(core: SimCore, geom_names: list[str]) -> list[float]:
    """The heights of both ends of each named capsule, as MuJoCo places them."""
    model, data = core._model, core._data
    mujoco.mj_kinematics(model, data)  # after mj_step, the frames are those of the qpos before it
    heights = []
    for name in geom_names:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
        half = model.geom_size[g][1]
        heights += [float((data.geom_xpos[g] + s * half * axis)[2]) for s in (1.0, -1.0)]
    return heights


@pytest.mark.parametrize(
    ("env_id", "robot", "geoms"),
    [
        # a free base: the rotation vector of root_rx..rz must be applied as MuJoCo does
        ("Ant-v5", "ant", ["left_ankle_geom", "right_ankle_geom", "third_ankle_geom", "fourth_ankle_geom"]),
        # a planar base: rootz and rooty with the joint's ref taken in
        ("Walker2d-v5", "walker2d", ["foot_geom", "foot_left_geom"]),
    ],
)
def test_foot_heights_are_where_mujoco_puts_the_feet(env_id: str, robot: str, geoms: list[str]) -> None:
    core = SimCore(env_id, seed=3)
    try:
        core.reset(seed=3)
        rng = np.random.default_rng(0)
        rows, truth = [], []
        for _ in range(20):  # a tilted, moving body, not the reset pose alone
            out = core.step(rng.uniform(-1, 1, core.action_dim))
            if out.terminated:
                break
            rows.append(np.asarray(core.joint_positions(), dtype=np.float64))
            truth.append(_capsule_end_heights(core, geoms))
        feet, heights = foot_heights(robot, list(core.joint_names), np.stack(rows))
    finally:
        core.close()
    assert len(feet) == len(geoms)
    # the graph's feet come in their own order; each must sit on a capsule's end (the toe)
    truth_arr = np.asarray(truth)
    for k in range(len(feet)):
        errors = np.abs(truth_arr - heights[:, [k]]).max(axis=0)
        assert errors.min() < 1e-6, (feet[k], errors)


def test_foot_heights_name_the_missing_joints() -> None:
    with pytest.raises(ConfigError, match=r"lack \['hip_1'"):
        foot_heights("ant", ["root_x"], np.zeros((2, 1)))


def test_the_figure_draws_every_mode_with_a_policy_not_only_the_last_parts(tmp_path: Path) -> None:
    """An experiment run in parts rewrites experiment.json with the modes of its last part; the
    figure must still draw the runs of the earlier parts."""
    import torch
    from stable_baselines3 import PPO

    from c4il_learner.training.config import TrainConfig

    torch.set_num_threads(1)
    base = TrainConfig(
        env_id="Walker2d-v5",
        expert_bag=str(Path(__file__).resolve().parents[1] / "bags" / "half_cheetah_runner"),
        expert_robot="half_cheetah",
        learner_robot="walker2d",
        preset="motion",
        alignment="window",
    )
    settings = {"experiment": "cheetah2walker", "modes": ["combined"], "base_config": base.to_dict()}
    (tmp_path / "experiment.json").write_text(json.dumps(settings))
    with SimCore("Walker2d-v5", seed=0) as core:
        model = PPO("MlpPolicy", core.env, n_steps=64, batch_size=32, seed=0, device="cpu")
    for mode in ("env", "combined"):  # env finished in an earlier part
        (tmp_path / "runs" / f"{mode}_s0").mkdir(parents=True)
        model.save(tmp_path / "runs" / f"{mode}_s0" / "policy.zip")
    write_gait_figure(tmp_path, seconds=0.5)
    gait = json.loads((tmp_path / "gait.json").read_text())
    assert [p["mode"] for p in gait["panels"]] == ["expert", "env", "combined"]
