"""`TrainConfig`: every setting of one training run, importable without torch or SB3 (so that
command lines can check their arguments before the heavy imports).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from c4il_learner.errors import ConfigError
from c4il_learner.training.rewards import ALIGNMENTS, REWARD_MODES
from c4il_learner.training.settings import check_ranges, int_list, json_object, names, setting

# Environment return a double pendulum episode needs to count as "balanced" in the thesis' sense
# (a full 1000-step episode earns about 9,350); the experiment reports the steps to reach it.
SOLVED_RETURN = 9000.0

#: Hidden-layer activations a policy may use (torch.nn names in `c4il_learner.training.core`).
ACTIVATIONS = ("tanh", "relu")

# Settings that define what is learned: a resumed run must match them. Budget, evaluation and
# logging settings may change between a run and its resumption (e.g. to extend the budget).
IDENTITY_FIELDS = (
    "env_id",
    "reward_mode",
    "w_env",
    "w_corr",
    "alignment",
    "alignment_window",
    "expert_start",
    "early_termination",
    "start_speed",
    "contact_forces",
    "preset",
    "tau",
    "match_overrides",
    "seed",
    "n_envs",
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "net_arch",
    "activation",
    "log_std_init",
    "ortho_init",
    "normalize",
    "gw_solver",
    "gw_max_states",
    "gw_drop_positions",
    "gw_offset",
)


@dataclass
class TrainConfig:
    """Everything one training run needs. Defaults learn InvertedDoublePendulum-v5 in 2e5-3e5 steps.

    PPO defaults: the thesis' set (section 4.1.4: lr 3e-4, gamma 0.99, GAE 0.95, clip 0.2, 10
    epochs, minibatch 64, one hidden layer of 128 for the policy and the value network, no entropy
    bonus, value coefficient 0.5) with SB3's 2048-step rollouts, plus rl-zoo's observation and
    reward normalisation (VecNormalize). Measured here, seed 0, 3e5 steps: this set held 9,330
    (5/5 full 1000-step episodes) in every evaluation from 130k steps on; rl-zoo's tuned
    InvertedDoublePendulum set (n_steps 128, gamma 0.98, GAE 0.8, clip 0.4, lr 1.55e-4) with the
    same [128] network reached 9,358 only at 290k and fell back to about 4,000 by 300k. The thesis
    set costs more updates per step (about 800 against 1,250 training steps/s here) but needs
    fewer steps, and it is the thesis' own.
    """

    # A table, formatted by hand: each setting's default, flag and range on its first line, its
    # description (the --help text and the ROS parameter's) under it.
    # fmt: off
    env_id: str = setting("InvertedDoublePendulum-v5", "--env", doc=
        "Gymnasium id of the learner environment (the in-process factory builds it).")
    reward_mode: str = setting("env", "--reward", doc=
        "Training reward: ``env`` (vanilla RL), ``correspondence`` (r_corr only), ``combined``, or GWIL's "
        "baseline, ``gw`` (its Gromov-Wasserstein reward only) or ``gw_combined`` (with r_env).")
    w_env: float = setting(0.5, "--w-env", doc=
        "Weight of the environment reward in ``combined`` mode (thesis: 0.5, on the raw reward).")
    w_corr: float = setting(0.5, "--w-corr", doc=
        "Weight of the correspondence reward in ``combined`` mode (thesis: 0.5, on r_corr in (0,1]), and of "
        "GWIL's reward (in [-1, 0]) in ``gw_combined``.")
    expert_bag: str | None = setting(None, "--expert-bag", parse=str, doc=
        "rosbag2 folder of the expert demonstration (needed unless ``reward_mode`` is ``env``; with ``env`` "
        "it is optional and only adds the correspondence return to the logs).")
    expert_topic: str | None = setting(None, "--expert-topic", parse=str, doc=
        "The demonstration's JointState topic, when its bag has several (None: the only one).")
    expert_joint_names: tuple[str, ...] | None = setting(None, "--expert-joint-names", parse=names, doc=
        "The demonstration's joints in its messages' order, for bags whose JointState messages carry no "
        "names (None: the names in the messages).")
    expert_robot: str = setting("inverted_pendulum", "--expert-robot", doc=
        "Expert embodiment for c4il_matcher's ``load_robot`` (a shipped name or a file path).")
    learner_robot: str = setting("inverted_double_pendulum", "--learner-robot", doc=
        "Learner embodiment for c4il_matcher's ``load_robot``.")
    alignment: str = setting("time", "--alignment", doc=
        "Which expert sample a learner step is compared with: ``time`` (sample t of the current expert "
        "episode) or ``nearest`` (the expert sample with the highest reward); with the motion reward "
        "(preset ``motion``) also ``window`` (the best sample within ``alignment_window`` of the learner's "
        "time, on its clock: ``c4il_matcher.reward.motion_expert``).")
    alignment_window: float = setting(0.2, "--alignment-window", low=0, doc=
        "Half-width of the ``window`` alignment in expert seconds (0.2: about half a stride of the "
        "HalfCheetah expert).")
    expert_start: float = setting(0.0, "--expert-start", low=0, doc=
        "Motion reward: where in each expert episode, in expert seconds, the learner's first step is "
        "aligned (``time`` and ``window``). A demonstration that speeds up from rest asks the learner's "
        "first steps to stand still; 2.5 puts them in the HalfCheetah runner's steady gait.")
    early_termination: bool = setting(True, "--no-early-termination", doc=
        "End a training episode when the body falls, as Gymnasium does (Walker2d, Ant). Off: every "
        "episode runs to the time limit, GWIL's setting. Evaluations keep the environment's own "
        "termination, so their episode length says how long the body stays up.")
    start_speed: float = setting(0.0, "--start-speed", low=0, doc=
        "Training episodes start with the base moving forward at a speed drawn from [0, start_speed] "
        "m/s (a cross-body reference state initialisation: the expert's scaled speed is the one part "
        "of its state every body shares). 0: Gymnasium's resting start. Evaluations start at rest.")
    contact_forces: bool = setting(True, "--no-contact-forces", doc=
        "The observation holds the external contact forces of the bodies (Ant-v5, Gymnasium's default: "
        "78 of its 105 numbers). Off: its 27 positions and velocities, the observation Ant-v3 gave in "
        "effect (its contact forces read zero under MuJoCo 2), on which the RL Zoo's Ant level was "
        "measured. The reward still charges the forces; training and evaluation observe alike.")
    preset: str = setting("body", "--preset", doc=
        "Correspondence preset of c4il_matcher (graph rule, matching, reward): ``body`` (the default: graphs "
        "of the body, fused Gromov-Wasserstein, a reward normalised by reach and pairs) or ``thesis`` (the "
        "thesis' setting); see ``c4il_matcher.matching.presets``.")
    tau: float | None = setting(None, "--tau", parse=float, above=0, doc=
        "Temperature of r = exp(-d / tau); None: the preset's (``body`` 0.5, ``thesis`` 1).")
    match_overrides: dict[str, Any] = setting(flag="--match", factory=dict, parse=json_object, doc=
        "Fields of c4il_matcher's ``MatchParams`` set on top of the preset, e.g. reference poses "
        "(``learner_reference``: {joint: value}), ``base_offset``, ``scale_by_reach``, ``learner_axes``.")
    total_timesteps: int = setting(300_000, "--timesteps", above=0, doc=
        "Training budget in environment steps (all environments together).")
    seed: int = setting(0, "--seed", doc="Seed of the policy, PPO's sampling and the training environments.")
    out_dir: str = setting("runs/train", "--out", doc=
        "Output folder (created; an unfinished run found there is resumed).")
    n_envs: int = setting(1, "--n-envs", above=0, doc=
        "Number of training environments (the in-process factory's DummyVecEnv size).")
    learning_rate: float = setting(3e-4, "--lr", doc=
        "Adam step size, constant (thesis 3e-4; rl-zoo 1.55e-4).")
    n_steps: int = setting(2048, "--n-steps", above=0, doc=
        "Rollout length per environment between updates (SB3's default; the thesis' 64-frame batches were "
        "TorchRL collector batches; rl-zoo 128).")
    batch_size: int = setting(64, "--batch-size", above=0, doc=
        "Minibatch size (thesis 64; rl-zoo 128 in effect).")
    n_epochs: int = setting(10, "--n-epochs", above=0, doc=
        "Passes over each rollout (thesis and rl-zoo: 10).")
    gamma: float = setting(0.99, "--gamma", above=0, high=1, doc=
        "Discount factor (thesis 0.99; rl-zoo 0.98).")
    gae_lambda: float = setting(0.95, "--gae-lambda", low=0, high=1, doc=
        "GAE lambda (thesis 0.95; rl-zoo 0.8).")
    clip_range: float = setting(0.2, "--clip-range", doc="PPO clip range (thesis 0.2; rl-zoo 0.4).")
    ent_coef: float = setting(0.0, "--ent-coef", doc="Entropy bonus coefficient (thesis 0; rl-zoo 1.05e-6).")
    vf_coef: float = setting(0.5, "--vf-coef", doc=
        "Value loss coefficient (thesis critic_coef 0.5; rl-zoo 0.696).")
    max_grad_norm: float = setting(0.5, "--max-grad-norm", doc=
        "Gradient clipping norm (SB3's default and rl-zoo's: 0.5).")
    net_arch: tuple[int, ...] = setting((128,), "--net-arch", parse=int_list, doc=
        "Hidden layers of the policy and the value networks (thesis: one layer of 128).")
    activation: str = setting("tanh", "--activation", doc=
        "Activation of the hidden layers: ``tanh`` (SB3's default, the thesis') or ``relu`` (the RL Zoo's "
        "tuned locomotion sets).")
    log_std_init: float = setting(0.0, "--log-std-init", parse=float, doc=
        "Initial log standard deviation of the Gaussian policy (SB3: 0; the RL Zoo's locomotion sets: -2).")
    ortho_init: bool = setting(True, "--no-ortho-init", doc=
        "Orthogonal initialisation of the networks (SB3's default; the RL Zoo's locomotion sets turn it "
        "off).")
    normalize: bool = setting(True, "--no-normalize", doc=
        "Normalise observations and training rewards with running statistics (VecNormalize), as rl-zoo does "
        "for this task; it also puts the three reward modes on a comparable scale for PPO (only the ratio of "
        "w_env to w_corr inside ``combined`` matters, not the overall scale).")
    eval_every: int = setting(10_000, "--eval-every", above=0, doc=
        "Evaluate every this many training steps (and once at the end).")
    eval_episodes: int = setting(5, "--eval-episodes", low=0, doc=
        "Deterministic evaluation episodes per evaluation.")
    eval_seed: int = setting(1_000_000, doc=
        "Seed of the first evaluation episode (episode i uses eval_seed + i); kept apart from the training "
        "seeds so that no mode is tuned on the evaluation episodes.")
    checkpoint_every: int = setting(20_000, "--checkpoint-every", above=0, doc=
        "Write a checkpoint every this many steps (at the next rollout boundary).")
    progress_every: int = setting(5_000, "--progress-every", low=0, doc=
        "Print a progress line every this many steps (0: quiet).")
    gw_solver: str = setting("exact", "--gw-solver", doc=
        "GWIL's coupling in the ``gw`` modes: ``exact`` (POT's conditional gradient) or ``entropic``.")
    gw_max_states: int = setting(200, "--gw-max-states", low=0, doc=
        "Most states of each trajectory in one GWIL coupling, evenly spaced (0: every state).")
    gw_drop_positions: tuple[str, ...] = setting(("rootx",), "--gw-drop-positions", parse=names, doc=
        "Expert joints whose position GWIL's expert state leaves out: unbounded root translations, as "
        "Gymnasium's observations do (HalfCheetah's ``rootx``); names not in the bag are ignored.")
    gw_offset: float = setting(0.0, "--gw-offset", doc=
        "Added to every r_GW, in [-1, 0] (GWIL: 0). A reward that is never positive pays a learner to end "
        "its episodes early where falling ends them (both experiments here); 1 puts r_GW in [0, 1], the "
        "range of r_corr.")
    device: str = setting("cpu", doc=
        "Torch device; the small MLPs of this task run fastest on one CPU thread.")
    # fmt: on

    def validate(self) -> None:
        """Raise `ConfigError` naming the first invalid setting."""
        if self.reward_mode not in REWARD_MODES:
            raise ConfigError(f"reward_mode {self.reward_mode!r} is not one of {list(REWARD_MODES)}")
        if self.alignment not in ALIGNMENTS:
            raise ConfigError(f"alignment {self.alignment!r} is not one of {list(ALIGNMENTS)}")
        if self.reward_mode != "env" and not self.expert_bag:
            raise ConfigError(
                f"reward_mode {self.reward_mode!r} needs an expert demonstration (expert_bag); got none"
            )
        check_ranges(self)  # every bound a field declares (the same bounds its ROS parameter has)
        for name, value in (("w_env", self.w_env), ("w_corr", self.w_corr), ("gw_offset", self.gw_offset)):
            if not math.isfinite(value):
                raise ConfigError(f"{name} must be finite; got {value}")
        from c4il_matcher.matching.presets import PRESETS

        if self.preset not in PRESETS:
            raise ConfigError(f"preset {self.preset!r} is not one of {sorted(PRESETS)}")
        if self.match_overrides:
            from c4il_matcher.errors import MatcherError
            from c4il_matcher.matching.presets import preset_params

            try:
                preset_params(self.preset, **self.match_overrides)
            except MatcherError as exc:
                raise ConfigError(f"match_overrides: {exc}") from exc
        from c4il_learner.training.gw_reward import GW_SOLVERS

        if self.gw_solver not in GW_SOLVERS:
            raise ConfigError(f"gw_solver {self.gw_solver!r} is not one of {list(GW_SOLVERS)}")
        if self.gw_max_states == 1:
            raise ConfigError(f"gw_max_states must be 0 (every state) or >= 2; got {self.gw_max_states}")
        if self.activation not in ACTIVATIONS:
            raise ConfigError(f"activation {self.activation!r} is not one of {list(ACTIVATIONS)}")
        if not math.isfinite(self.log_std_init):
            raise ConfigError(f"log_std_init must be finite; got {self.log_std_init}")
        if not self.net_arch or any(n <= 0 for n in self.net_arch):
            raise ConfigError(f"net_arch must list positive layer sizes; got {self.net_arch}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (net_arch as a list)."""
        data = dataclasses.asdict(self)
        data["net_arch"] = list(self.net_arch)
        if self.expert_joint_names is not None:
            data["expert_joint_names"] = list(self.expert_joint_names)
        data["gw_drop_positions"] = list(self.gw_drop_positions)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of `to_dict`; unknown keys are an error (a typo must not pass silently)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown training settings {unknown}; known: {sorted(known)}")
        values = dict(data)
        if "net_arch" in values:
            values["net_arch"] = tuple(int(n) for n in values["net_arch"])
        if values.get("expert_joint_names") is not None:
            values["expert_joint_names"] = tuple(str(n) for n in values["expert_joint_names"])
        if "gw_drop_positions" in values:
            values["gw_drop_positions"] = tuple(str(n) for n in values["gw_drop_positions"])
        return cls(**values)


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The TrainConfig fields of a ``--config`` JSON file (an object of field: value).

    :raises ConfigError: the file cannot be read, is not JSON, or holds no JSON object.
    """
    try:
        values = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read --config {path}: {exc}") from exc
    if not isinstance(values, dict):
        raise ConfigError(f"--config {path} must hold a JSON object of TrainConfig fields")
    return values
