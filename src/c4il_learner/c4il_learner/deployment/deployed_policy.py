"""A trained policy on a robot: joint states by name in, a clipped, finite action out. ROS-free;
`c4il_learner.deployment.policy_node` wires it.

It loads a ``c4il train`` run folder or policy ``.zip`` (stable-baselines3, with its VecNormalize
statistics), or an ONNX file written by ``c4il export-policy`` (onnxruntime; no torch needed).
Either way it knows the same things (the ONNX file's metadata, see `c4il_learner.deployment.policy_export`):
the environment, its observation layout (`c4il_sim.env.observation_layout`), the actuated joint of
each action component and the action bounds.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from c4il_learner.errors import ConfigError
from c4il_sim.env.observation_layout import ObservationPart, build_observation


class DeployedPolicy:
    """A policy and what it needs to act on a robot.

    :param act: raw observation (float32, (observation_dim,)) -> action (action_dim,).
    :param metadata: `c4il_learner.deployment.policy_export`'s metadata of the policy.
    """

    def __init__(self, act: Any, metadata: Mapping[str, str], source: Path) -> None:
        self._act = act
        self.source = source
        self.env_id = metadata["c4il.env_id"]
        self.observation_dim = int(metadata["c4il.observation_dim"])
        self.action_joints: list[str] = json.loads(metadata["c4il.action_joints"])
        self.low = np.asarray(json.loads(metadata["c4il.action_low"]), dtype=np.float64)
        self.high = np.asarray(json.loads(metadata["c4il.action_high"]), dtype=np.float64)
        self.layout = tuple(ObservationPart(**{**p, "joints": tuple(p["joints"])})
                            for p in json.loads(metadata["c4il.observation_layout"]))  # fmt: skip
        self.positions_read = sorted({j for p in self.layout if p.kind not in ("velocity", "external")
                                      for j in p.joints})  # fmt: skip
        self.velocities_read = sorted({j for p in self.layout if p.kind == "velocity" for j in p.joints})

    @property
    def external(self) -> list[ObservationPart]:
        """The parts of the observation that joint states do not carry."""
        return [p for p in self.layout if p.kind == "external"]

    def observation(
        self,
        positions: Mapping[str, float],
        velocities: Mapping[str, float],
        external: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The policy's observation; ``external``: the external parts' values, in layout order.

        :raises ObservationError: a joint or an external part is missing, or a value not finite.
        """
        given: dict[str, NDArray[np.float64]] = {}
        if external is not None:
            start = 0
            for part in self.external:
                given[part.what] = np.asarray(external[start : start + part.size], dtype=np.float64)
                start += part.size
        return build_observation(self.layout, positions, velocities, given)

    def act(self, observation: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The action for ``observation``, clipped to the bounds; None if the policy gave a value
        that is not finite (the caller holds its last command)."""
        raw = np.asarray(self._act(np.asarray(observation, dtype=np.float32)), dtype=np.float64).ravel()
        if raw.shape != self.low.shape or not np.isfinite(raw).all():
            return None
        return np.clip(raw, self.low, self.high)


def load_deployed(path: str | Path, env_id: str | None = None) -> DeployedPolicy:
    """A run folder, a policy .zip (``env_id`` for one outside a run folder) or an exported .onnx.

    :raises ConfigError: the file is missing, unreadable, or not one of those.
    """
    p = Path(path)
    if p.suffix == ".onnx":
        if not p.is_file():
            raise ConfigError(f"no ONNX policy at {str(path)!r}")
        return _load_onnx(p, env_id)
    from c4il_learner.deployment.policy_export import policy_metadata, resolve_source
    from c4il_sim.env.policy import load_policy
    from c4il_sim.errors import SimError

    source = resolve_source(p, env_id)
    try:
        policy = load_policy(source.policy)
    except SimError as exc:
        raise ConfigError(str(exc)) from exc

    def act(observation: NDArray[np.float32]) -> NDArray[np.float64]:
        try:
            return policy(observation)
        except SimError:  # a non-finite action: act() says None
            return np.full(policy.action_dim, np.nan)

    return DeployedPolicy(act, policy_metadata(source, policy), source.policy)


def _load_onnx(path: Path, env_id: str | None) -> DeployedPolicy:
    import onnxruntime

    try:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for a bad file
        raise ConfigError(f"cannot load {str(path)!r} as ONNX: {type(exc).__name__}: {exc}") from exc
    metadata = dict(session.get_modelmeta().custom_metadata_map)
    if metadata.get("c4il.format") is None:
        raise ConfigError(f"{path.name} has no c4il metadata: export it with `c4il export-policy`")
    if env_id and env_id != metadata["c4il.env_id"]:
        raise ConfigError(f"env_id {env_id} disagrees with {path.name}'s {metadata['c4il.env_id']}")

    def act(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        out = session.run(["action"], {"observation": observation.reshape(1, -1)})[0]
        return np.asarray(out[0])

    return DeployedPolicy(act, metadata, path)
