"""The gait figure of a locomotion experiment: foot heights over time, the expert's beside each mode's.

`c4il experiment gait --out DIR` reads the experiment's settings, takes each mode's policy of one
seed from its run folder (``runs/<mode>_s<seed>/policy.zip``, while the run folders are there),
runs one deterministic episode with the environment's own termination, and draws each foot's
height over time under the expert's, from its demonstration. Both bodies are drawn in Froude
units, heights over the reach and times over sqrt(reach / g), so that a learner that moves like the
expert draws the same curves at its own size. The feet are the end points of the body graph (the
toes of the cheetah and the walker, the ant's four feet). Output: ``gait.png`` and ``gait.json`` (the curves).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from c4il_learner.errors import ConfigError
from c4il_learner.experiments.results import MODE_LABELS
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import REWARD_MODES

FloatArray = NDArray[np.float64]

#: Gravity of every environment here (MuJoCo's default), for the Froude units.
GRAVITY = 9.81


def _rotvec_matrices(v: FloatArray) -> FloatArray:
    angle = np.linalg.norm(v, axis=1)
    axis = np.divide(v, angle[:, None], out=np.zeros_like(v), where=angle[:, None] > 0)
    k = np.zeros((len(v), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k -= np.swapaxes(k, 1, 2)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def foot_heights(robot: str, names: Sequence[str], positions: FloatArray) -> tuple[list[str], FloatArray]:
    """Each foot's world height (T, F) over joint states (T, len(names)), and the feet's names.

    :raises ConfigError: the states lack a joint of the robot (its base's included).
    """
    from c4il_matcher.body.robots import load_robot

    graph = load_robot(robot).with_rule("body")
    root = int(np.flatnonzero(graph.node_parents < 0)[0])
    feet = [k for k, kind in enumerate(graph.node_kinds) if kind == "end"]
    have = list(names)
    wanted = list(graph.joint_names)
    free = graph.base.kind == "free"
    if free:
        wanted += [f"{graph.base.joints[0]}_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]
    missing = [n for n in wanted if n not in have]
    if missing:
        raise ConfigError(f"the joint states of {robot!r} lack {missing}; they have {have}")
    q = np.asarray(positions, dtype=np.float64)[:, [have.index(n) for n in wanted]]
    poses = graph.poses(q[:, : len(graph.joint_names)])  # (T, n, 4, 4), in the base frame if free
    p = poses[:, feet][..., :3, 3]  # (T, F, 3)
    if free:
        base = q[:, len(graph.joint_names) :]
        rel = p - poses[:, [root]][..., :3, 3]
        p = np.einsum("tij,tfj->tfi", _rotvec_matrices(base[:, 3:6]), rel) + base[:, None, 0:3]
    return [graph.node_names[k] for k in feet], p[..., 2]


def _reach(robot: str) -> float:
    from c4il_matcher.body.robots import load_robot

    return float(load_robot(robot).with_rule("body").without_base().reach())


def _policy_episode(config: TrainConfig, policy: Path, seconds: float) -> tuple[list[str], FloatArray, float]:
    """Joint names, positions (T, n) and the time step of one deterministic episode of ``policy``."""
    from c4il_sim.env.core import SimCore
    from c4il_sim.env.policy import load_policy

    core = SimCore(config.env_id, seed=config.eval_seed, contact_forces=config.contact_forces)
    try:
        act = load_policy(policy, observation_dim=core.observation_dim, action_dim=core.action_dim)
        obs = core.reset(seed=config.eval_seed)
        rows = [np.asarray(core.joint_positions(), dtype=np.float64)]
        for _ in range(round(seconds / core.dt)):
            out = core.step(act(obs))
            obs = out.observation
            rows.append(np.asarray(core.joint_positions(), dtype=np.float64))
            if out.terminated or out.truncated:
                break
        return list(core.joint_names), np.stack(rows), float(core.dt)
    finally:
        core.close()


def write_gait_figure(out_dir: Path, seed: int = 0, seconds: float = 4.0) -> Path:
    """Draw ``gait.png`` (and write ``gait.json``) in the experiment folder ``out_dir``.

    :raises ConfigError: the folder holds no experiment settings or no run folder with a policy.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from c4il_sim.demonstrations.bags import read_demonstration

    settings_path = out_dir / "experiment.json"
    if not settings_path.is_file():
        raise ConfigError(f"{out_dir} holds no experiment.json: run `c4il experiment <name> --out {out_dir}`")
    settings = json.loads(settings_path.read_text())
    config = TrainConfig.from_dict(settings["base_config"])
    # every mode with a policy, not only the last part's (experiment.json holds the modes last run)
    modes = [m for m in REWARD_MODES if (out_dir / "runs" / f"{m}_s{seed}" / "policy.zip").is_file()]
    if not modes:
        raise ConfigError(f"no run of seed {seed} in {out_dir / 'runs'} has a policy.zip to draw")

    demo = read_demonstration(str(config.expert_bag), topic=config.expert_topic)
    episode = demo.episodes[0]
    expert_dt = float(np.median(np.diff(episode.stamps_ns))) / 1e9
    panels: list[dict[str, Any]] = []
    feet, heights = foot_heights(config.expert_robot, demo.joint_names, np.asarray(episode.positions))
    panels.append(_panel("expert", config.expert_robot, feet, heights, expert_dt, seconds))
    for mode in modes:
        names, q, dt = _policy_episode(config, out_dir / "runs" / f"{mode}_s{seed}" / "policy.zip", seconds)
        feet, heights = foot_heights(config.learner_robot, names, q)
        panels.append(_panel(mode, config.learner_robot, feet, heights, dt, seconds))

    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 1.8 * len(panels)), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        for foot, curve in panel["feet"].items():
            ax.plot(panel["time"], curve, lw=1.2, label=foot)
        label = "expert" if panel["mode"] == "expert" else MODE_LABELS.get(panel["mode"], panel["mode"])
        ax.set_ylabel("height / reach")
        ax.set_title(f"{label}: {panel['robot']}", fontsize=9, loc="left")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time / sqrt(reach / g)")
    fig.suptitle(f"Foot heights, seed {seed}, one deterministic episode (the expert's first)", fontsize=10)
    fig.tight_layout()
    path = out_dir / "gait.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    (out_dir / "gait.json").write_text(json.dumps({"seed": seed, "panels": panels}, indent=1) + "\n")
    return path


def _panel(
    mode: str, robot: str, feet: list[str], heights: FloatArray, dt: float, seconds: float
) -> dict[str, Any]:
    reach = _reach(robot)
    n = min(len(heights), round(seconds / dt) + 1)
    unit_t = math.sqrt(reach / GRAVITY)
    return {
        "mode": mode,
        "robot": robot,
        "reach": reach,
        "steps": len(heights),
        "time": (np.arange(n) * dt / unit_t).round(4).tolist(),
        "feet": {f: (heights[:n, i] / reach).round(4).tolist() for i, f in enumerate(feet)},
    }
