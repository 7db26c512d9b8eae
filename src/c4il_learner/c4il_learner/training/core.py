"""The training core: stable-baselines3 PPO on any Gymnasium environment or VecEnv.

ROS-free. `train(config, make_env)` is shared by the in-process `c4il train` (``make_env`` builds
MuJoCo environments in this process) and by the ROS learner (``make_env`` builds the adapter whose
steps travel over topics): same PPO set-up, callbacks, logs, checkpoints and evaluation.

What an environment must provide (a contract, not a base class):

- Gymnasium's API (``reset(seed=...)``, ``step(action)``), or SB3's VecEnv API.
- The reward ``step`` returns is the training reward (whatever the mode).
- ``info["r_env"]``: the environment's own reward of that step, ``info["r_corr"]``: the
  correspondence reward (when it is computed). Missing ``r_env`` means the training reward *is*
  the environment's reward; missing ``r_corr`` leaves that column empty. See `c4il_learner.training.rewards`.

Modules of the core: `c4il_learner.training.evaluation` (deterministic evaluation),
`c4il_learner.training.run_folder` (the output folder: logs, checkpoints, resume; its docstring
shows the folder's layout) and `c4il_learner.training.callbacks` (what happens at SB3's callback
points). This module sets PPO up and runs it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor, VecNormalize

from c4il_learner.training.callbacks import (
    CheckpointCallback,
    EpisodeLogCallback,
    EvaluationCallback,
    ProgressCallback,
    RecentEpisodes,
    Run,
    RunClock,
    StopWhenInterrupted,
)
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.evaluation import (
    EVALUATIONS_HEADER,
    EvalRecord,
    fmt,
    read_evaluations,
    steps_to_solved,
)
from c4il_learner.training.rewards import GW_MODES
from c4il_learner.training.run_folder import (
    EPISODES_HEADER,
    CsvLog,
    TrainResult,
    atomic_write_text,
    check_resumable,
    discard_unfinished,
    latest_checkpoint,
    load_finished,
)

EnvLike = Any  # gym.Env or stable_baselines3 VecEnv (SB3's types are not typed for mypy here)
EnvFactory = Callable[[], EnvLike]
"""Builds the training environment(s): a Gymnasium env or an SB3 VecEnv, called once per session."""
EvalEnvFactory = Callable[[], gym.Env]
"""Builds one Gymnasium env for deterministic evaluation (its own reward or ``info['r_env']``)."""


@dataclass
class _Session:
    """What one session of `train` works with (see `_setup`)."""

    model: Any  # stable_baselines3.PPO
    venv: Any  # the training VecEnv (VecNormalize on top when normalising)
    eval_env: gym.Env
    episodes_log: CsvLog
    evals_log: CsvLog
    evaluations: list[EvalRecord]
    state: dict[str, Any]
    resumed_from: int | None


def policy_kwargs_of(config: TrainConfig) -> dict[str, Any]:
    """SB3's ``policy_kwargs`` of ``config``: the networks, and only what differs from SB3's
    defaults, so that a thesis-set policy is built exactly as before."""
    kwargs: dict[str, Any] = {"net_arch": {"pi": list(config.net_arch), "vf": list(config.net_arch)}}
    if config.activation != "tanh":
        kwargs["activation_fn"] = {"relu": torch.nn.ReLU}[config.activation]
    if config.log_std_init != 0.0:
        kwargs["log_std_init"] = config.log_std_init
    if not config.ortho_init:
        kwargs["ortho_init"] = False
    return kwargs


def _setup(
    config: TrainConfig,
    out: Path,
    built: EnvLike,
    found: tuple[Path, dict[str, Any]] | None,
    make_eval_env: EvalEnvFactory | None,
    say: Callable[[str], None],
) -> _Session:
    """The PPO model (new, or loaded from the checkpoint ``found``) on the training env, the eval
    env, the CSV logs (cut back to the checkpoint) and the checkpoint state."""
    venv = built if isinstance(built, VecEnv) else DummyVecEnv([lambda: built])
    venv = VecMonitor(venv)
    policy_kwargs = policy_kwargs_of(config)
    ppo_kwargs: dict[str, Any] = {
        "learning_rate": config.learning_rate,
        "n_steps": config.n_steps,
        "batch_size": config.batch_size,
        "n_epochs": config.n_epochs,
        "gamma": config.gamma,
        "gae_lambda": config.gae_lambda,
        "clip_range": config.clip_range,
        "ent_coef": config.ent_coef,
        "vf_coef": config.vf_coef,
        "max_grad_norm": config.max_grad_norm,
    }
    state: dict[str, Any]
    if found is None:
        resumed_from = None
        if config.normalize:
            # In the gw modes the reward is scaled after GWIL's part is in (c4il_learner.training.gw_relabel).
            venv = VecNormalize(venv, gamma=config.gamma, norm_reward=config.reward_mode not in GW_MODES)
        model = PPO(
            "MlpPolicy",
            venv,
            policy_kwargs=policy_kwargs,
            seed=config.seed,
            device=config.device,
            verbose=0,
            **ppo_kwargs,
        )
        state = {"num_timesteps": 0, "episodes_rows": 0, "evaluations_rows": 0, "wall_s": 0.0, "train_s": 0.0}
        discard_unfinished(out)
    else:
        folder, state = found
        resumed_from = int(state["num_timesteps"])
        if config.normalize:
            venv = VecNormalize.load(str(folder / "vecnormalize.pkl"), venv)
            venv.training = True
        model = PPO.load(str(folder / "model.zip"), env=venv, device=config.device)
        # Fresh but reproducible randomness after a resumption (not a replay of the first session).
        model.set_random_seed(config.seed + resumed_from)
        say(f"[train] {out}: resuming from the checkpoint at step {resumed_from}")

    episodes_log = CsvLog(out / "episodes.csv", EPISODES_HEADER, state["episodes_rows"] if found else None)
    evals_log = CsvLog(
        out / "evaluations.csv", EVALUATIONS_HEADER, state["evaluations_rows"] if found else None
    )
    evaluations = read_evaluations(out / "evaluations.csv")

    model.set_logger(configure(str(out / "tb"), ["tensorboard"]))
    eval_env = (make_eval_env or (lambda: gym.make(config.env_id)))()
    return _Session(model, venv, eval_env, episodes_log, evals_log, evaluations, state, resumed_from)


def train(
    config: TrainConfig,
    make_env: EnvFactory,
    *,
    make_eval_env: EvalEnvFactory | None = None,
    log: Callable[[str], None] | None = print,
) -> TrainResult:
    """Train PPO with ``config`` on the environment(s) ``make_env`` builds; resume if interrupted.

    :param config: settings; ``config.out_dir`` receives every output
        (see `c4il_learner.training.run_folder`).
    :param make_env: called once; returns a Gymnasium env or an SB3 VecEnv whose step reward is the
        training reward and whose infos carry ``r_env`` / ``r_corr`` (see `c4il_learner.training.rewards`).
        The in-process factory is `c4il_learner.training.sim_env.make_env_factory`; the ROS learner passes
        its topic adapter here.
    :param make_eval_env: builds the evaluation env (default: ``gymnasium.make(config.env_id)``, the
        plain environment in this process). Evaluation always scores the environment's own return.
    :param log: where progress lines go (None: silent).
    :return: the run's result; a run already finished in ``out_dir`` is returned as it is.
    :raises ConfigError: invalid settings. :raises ResumeError: ``out_dir`` holds another run.
    """
    config.validate()
    torch.set_num_threads(1)
    say = log or (lambda _line: None)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config_path = out / "config.json"
    if config_path.exists():
        check_resumable(json.loads(config_path.read_text()), config, out)
    if (out / "summary.json").exists():
        done = load_finished(out, config)
        if done.num_timesteps >= config.total_timesteps:
            say(f"[train] {out}: already finished ({done.num_timesteps} steps)")
            return done
    found = latest_checkpoint(out)
    # Built before anything is written: a bad expert or robot leaves the folder as it was.
    gw_expert = _gw_expert(config)
    built = make_env()
    atomic_write_text(config_path, json.dumps(config.to_dict(), indent=2) + "\n")
    try:
        session = _setup(config, out, built, found, make_eval_env, say)
    except BaseException:
        built.close()  # an adapter over processes or topics must not be left open
        raise
    model, episodes_log, evals_log = session.model, session.episodes_log, session.evals_log
    vecnorm = model.get_vec_normalize_env()

    def predict(obs: np.ndarray) -> np.ndarray:
        x = vecnorm.normalize_obs(obs) if vecnorm is not None else obs
        action, _ = model.predict(x, deterministic=True)
        return np.asarray(action)

    relabel = None
    if gw_expert is not None:
        from c4il_learner.training.gw_relabel import GWRelabel

        relabel = GWRelabel(
            gw_expert,
            weight=config.w_corr if config.reward_mode == "gw_combined" else 1.0,
            offset=config.gw_offset,
            gamma=config.gamma,
            normalise=config.normalize,
            solver=config.gw_solver,
            max_states=config.gw_max_states,
            log_path=out / "gw_episodes.csv",
            state=found[1].get("gw") if found else None,
        )
    run = Run(
        config=config,
        out=out,
        episodes_log=episodes_log,
        evals_log=evals_log,
        evaluations=session.evaluations,
        clock=RunClock(session.state),
        say=say,
    )
    recent = RecentEpisodes()
    evaluation = EvaluationCallback(run, session.eval_env, predict)
    checkpoint = CheckpointCallback(run, (lambda: {"gw": relabel.state()}) if relabel is not None else None)
    # In the order the callbacks act at each step and rollout start (see c4il_learner.training.callbacks).
    callbacks: list[BaseCallback] = [
        StopWhenInterrupted(),
        EpisodeLogCallback(run, recent),
        evaluation,
        ProgressCallback(run, recent),
        checkpoint,
    ]
    if relabel is not None:
        callbacks.append(relabel)
    remaining = config.total_timesteps - int(session.state["num_timesteps"])
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=CallbackList(callbacks),
                reset_num_timesteps=found is None,
                progress_bar=False,
            )
        # Final evaluation (unless one ran at this very step) and a last checkpoint.
        if not run.evaluations or run.evaluations[-1].step != evaluation.model.num_timesteps:
            evaluation.evaluate_now()
        checkpoint.save()
    finally:
        episodes_log.close()
        evals_log.close()
        if relabel is not None:
            relabel.close()
        session.venv.close()
        session.eval_env.close()

    policy_path = out / "policy.zip"
    model.save(str(policy_path))
    if vecnorm is not None:
        vecnorm.save(str(out / "policy_vecnormalize.pkl"))
    result = TrainResult(
        out_dir=out,
        num_timesteps=int(model.num_timesteps),
        wall_time_s=run.clock.wall_total(),
        train_steps_per_s=run.clock.train_rate(int(model.num_timesteps)),
        evaluations=list(run.evaluations),
        policy_path=policy_path,
        resumed_from_step=session.resumed_from,
        episodes=episodes_log.rows,
        steps_to_solved=steps_to_solved(run.evaluations),
        config=config.to_dict(),
    )
    atomic_write_text(out / "summary.json", json.dumps(result.to_dict(), indent=2) + "\n")
    final = result.final
    say(
        f"[train] done: {result.num_timesteps} steps in {result.wall_time_s:.0f} s "
        f"({result.train_steps_per_s:.0f} training steps/s); final evaluation return "
        f"{fmt(final.mean_return) if final else 'n/a'}; results in {out}"
    )
    return result


def _gw_expert(config: TrainConfig) -> list[np.ndarray] | None:
    """The expert's states for GWIL's reward (None unless the mode needs them)."""
    if config.reward_mode not in GW_MODES or not config.expert_bag:
        return None
    from c4il_learner.training.gw_relabel import expert_states

    return expert_states(
        config.expert_bag,
        topic=config.expert_topic,
        bag_joint_names=config.expert_joint_names,
        drop_positions=config.gw_drop_positions,
    )
