"""A trained policy as an ONNX file, for a robot computer without torch or stable-baselines3.

The graph takes raw observations, ``observation`` float32 (batch, observation_dim), and gives
``action`` float32 (batch, action_dim): the action `c4il_sim.env.policy.Policy` gives (the Gaussian's
mean, as ``c4il train`` evaluates). Inside it:

1. VecNormalize's frozen statistics, in float64 as stable-baselines3 applies them:
   ``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)`` (left out for a policy trained
   without them);
2. the actor: SB3's features extractor, the policy MLP and the action head;
3. clipped to the action bounds, as SB3's ``predict`` clips.

The file's metadata (ONNX ``metadata_props``, all strings; lists and the layout as JSON) says
what a deployment needs: ``c4il.env_id``, ``c4il.observation_dim``, ``c4il.action_dim``,
``c4il.joint_names`` (the joint states the environment publishes), ``c4il.action_joints`` (the
actuated joint of each action component, in action order), ``c4il.action_low`` /
``c4il.action_high``, ``c4il.observation_layout`` (`c4il_sim.env.observation_layout`'s parts),
``c4il.normalised`` and ``c4il.source`` (the policy file's name).
"""

from __future__ import annotations

import dataclasses
import io
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from c4il_learner.errors import ConfigError

FORMAT = "c4il-policy/1"


@dataclass(frozen=True)
class PolicySource:
    """A policy file and the environment it acts in."""

    policy: Path
    env_id: str
    contact_forces: bool


def resolve_source(
    path: str | Path, env_id: str | None = None, contact_forces: bool | None = None
) -> PolicySource:
    """The policy of a ``c4il train`` run folder (its ``policy.zip``), or a policy ``.zip``.

    The environment comes from the run's ``config.json`` (beside the policy, or above a
    checkpoint's ``model.zip``); ``env_id`` names it for a zip outside a run folder, and must agree
    with the run's where both are known. ``contact_forces`` (Ant) likewise: from the run, else
    given, else Gymnasium's default (observed).

    :raises ConfigError: nothing to export there, or no environment known.
    """
    p = Path(path)
    policy = p / "policy.zip" if p.is_dir() else p
    if not policy.is_file():
        raise ConfigError(
            f"no policy at {str(path)!r}: expected a `c4il train` run folder (with policy.zip) "
            "or a policy .zip"
        )
    candidates = [policy.parent / "config.json"]
    if policy.name == "model.zip" and policy.parent.parent.name == "checkpoints":
        candidates.append(policy.parent.parent.parent / "config.json")
    config = next((c for c in candidates if c.is_file()), None)
    run_contact_forces = None
    if config is not None:
        try:
            data = json.loads(config.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read the run's settings {str(config)!r}: {exc}") from exc
        run_env = str(data.get("env_id", ""))
        if env_id is not None and run_env and env_id != run_env:
            raise ConfigError(f"--env-id {env_id} disagrees with the run's env_id {run_env} ({config.name})")
        env_id = env_id or run_env or None
        run_contact_forces = bool(data.get("contact_forces", True))
    if env_id is None:
        raise ConfigError(
            f"{policy.name} is not in a run folder (no config.json beside it): "
            "name its environment (--env-id; policy_node: -p env_id:=ENV)"
        )
    if contact_forces is not None and run_contact_forces is not None and contact_forces != run_contact_forces:
        raise ConfigError(f"--no-contact-forces disagrees with the run's contact_forces ({config})")
    chosen = run_contact_forces if run_contact_forces is not None else contact_forces
    return PolicySource(policy, env_id, True if chosen is None else chosen)


def _deployable(policy: Any) -> Any:
    """The torch module: raw observation -> clipped deterministic action."""
    import torch

    model = policy.model
    sb3 = model.policy
    norm = policy.normaliser
    low = torch.as_tensor(model.action_space.low, dtype=torch.float32)
    high = torch.as_tensor(model.action_space.high, dtype=torch.float32)

    class Deployed(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.sb3 = sb3
            self.normalised = norm is not None
            if norm is not None:
                self.register_buffer("mean", torch.as_tensor(norm.mean, dtype=torch.float64))
                self.register_buffer("scale", torch.as_tensor(norm.scale, dtype=torch.float64))
                self.clip_obs = float(norm.clip_obs)
            self.register_buffer("low", low)
            self.register_buffer("high", high)

        def forward(self, observation: Any) -> Any:
            x = observation
            if self.normalised:
                x = ((x.double() - self.mean) / self.scale).clamp(-self.clip_obs, self.clip_obs).float()
            features = self.sb3.extract_features(x, self.sb3.pi_features_extractor)
            latent = self.sb3.mlp_extractor.forward_actor(features)
            return torch.maximum(torch.minimum(self.sb3.action_net(latent), self.high), self.low)

    return Deployed().eval()


def policy_metadata(source: PolicySource, policy: Any) -> dict[str, str]:
    import mujoco

    from c4il_sim.env.core import SimCore
    from c4il_sim.env.observation_layout import observation_layout

    kwargs = {"contact_forces": source.contact_forces} if source.env_id == "Ant-v5" else {}
    core = SimCore(source.env_id, **kwargs)
    try:
        if core.observation_dim != policy.observation_dim or core.action_dim != policy.action_dim:
            hint = " (a policy trained without contact forces: --no-contact-forces)"
            raise ConfigError(
                f"{source.policy.name} takes {policy.observation_dim} observations and gives "
                f"{policy.action_dim} actions; {source.env_id} has {core.observation_dim} and "
                f"{core.action_dim}" + (hint if source.env_id == "Ant-v5" else "")
            )
        m = core.env.unwrapped.model
        action_joints = [
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.actuator_trnid[a, 0])) for a in range(m.nu)
        ]
        joint_names = list(core.joint_names)
    finally:
        core.close()
    layout = observation_layout(source.env_id, source.contact_forces)
    space = policy.model.action_space
    return {
        "c4il.format": FORMAT,
        "c4il.env_id": source.env_id,
        "c4il.observation_dim": str(policy.observation_dim),
        "c4il.action_dim": str(policy.action_dim),
        "c4il.joint_names": json.dumps(joint_names),
        "c4il.action_joints": json.dumps(action_joints),
        "c4il.action_low": json.dumps([float(v) for v in space.low]),
        "c4il.action_high": json.dumps([float(v) for v in space.high]),
        "c4il.observation_layout": json.dumps([dataclasses.asdict(p) for p in layout]),
        "c4il.normalised": json.dumps(policy.normaliser is not None),
        "c4il.source": source.policy.name,
    }


def export_onnx(source: PolicySource, out: str | Path) -> dict[str, str]:
    """Write ``source``'s policy to ``out`` as ONNX (written to a temporary name, then renamed, so
    a failed export leaves no half file); returns the metadata written."""
    import onnx
    import torch

    from c4il_sim.env.policy import load_policy

    policy = load_policy(source.policy)
    metadata = policy_metadata(source, policy)
    module = _deployable(policy)
    example = torch.zeros(1, policy.observation_dim, dtype=torch.float32)
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        # torch's legacy (TorchScript) exporter needs only torch; the newer one needs onnxscript,
        # one more dependency for a graph of a few matrix products.
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            (example,),
            buffer,
            dynamo=False,
            input_names=["observation"],
            output_names=["action"],
            dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
            opset_version=17,
        )
    graph = onnx.load_from_string(buffer.getvalue())
    for key, value in metadata.items():
        graph.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(graph)
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    partial = out_path.with_name(out_path.name + ".partial")
    partial.write_bytes(graph.SerializeToString())
    partial.replace(out_path)
    return metadata


def read_metadata(path: str | Path) -> dict[str, str]:
    """The c4il metadata of an exported ONNX policy."""
    import onnx

    graph = onnx.load(str(path), load_external_data=False)
    return {p.key: p.value for p in graph.metadata_props}


def sample_observations(policy: Any, n: int, seed: int = 0) -> np.ndarray:
    """``n`` raw observations about where the policy was trained: around VecNormalize's mean, up to
    a few of its standard deviations (past its clip too), or standard normal without statistics."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, policy.observation_dim)) * rng.choice([0.5, 2.0, 8.0], size=(n, 1))
    norm = policy.normaliser
    obs = z if norm is None else norm.mean + norm.scale * z
    return np.asarray(obs, dtype=np.float32)


def compare(policy: Any, onnx_path: str | Path, observations: np.ndarray) -> float:
    """The largest difference between onnxruntime's actions and `Policy`'s (one observation at a
    time, as SB3's ``predict``) on ``observations``."""
    import onnxruntime

    session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    ours = session.run(["action"], {"observation": observations})[0]
    reference = np.stack([policy(o) for o in observations])
    return float(np.max(np.abs(ours.astype(np.float64) - reference)))


def configure(parser: Any) -> None:
    parser.add_argument("source", metavar="RUN_OR_ZIP", help="a `c4il train` run folder, or a policy .zip")
    parser.add_argument("--onnx", required=True, metavar="OUT", help="the ONNX file to write")
    parser.add_argument("--env-id", default=None, help="the environment, for a .zip outside a run folder")
    parser.add_argument(
        "--no-contact-forces", dest="contact_forces", action="store_const", const=False, default=None,
        help="Ant: the policy observes no contact forces (for a .zip outside a run folder)",
    )  # fmt: skip
    parser.add_argument(
        "--check", type=int, default=1000, metavar="N",
        help="compare onnxruntime with the SB3 policy on N observations (0: skip; default 1000)",
    )  # fmt: skip


def run(args: Any) -> int:
    from c4il_sim.env.policy import load_policy
    from c4il_sim.errors import SimError

    try:
        source = resolve_source(args.source, args.env_id, args.contact_forces)
        metadata = export_onnx(source, args.onnx)
    except (ConfigError, SimError) as exc:
        print(f"c4il export-policy: {exc}", flush=True)
        return 2
    joints = ", ".join(json.loads(metadata["c4il.action_joints"]))
    print(
        f"[export-policy] {source.policy.name} ({metadata['c4il.env_id']}, "
        f"{metadata['c4il.observation_dim']} observations -> {metadata['c4il.action_dim']} actions on "
        f"{joints}, normalised {metadata['c4il.normalised']}) -> {args.onnx}",
        flush=True,
    )
    if args.check > 0:
        policy = load_policy(source.policy)
        worst = compare(policy, args.onnx, sample_observations(policy, args.check))
        print(f"[export-policy] onnxruntime against the SB3 policy on {args.check} observations: "
              f"largest difference {worst:.2e}", flush=True)  # fmt: skip
        if not worst <= 1e-5:
            print("c4il export-policy: the exported policy differs from the trained one by more than 1e-5",
                  flush=True)  # fmt: skip
            return 1
    return 0
