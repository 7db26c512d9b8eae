"""matcher_node's parameters: their table (names, defaults, descriptions, ranges), the read-only
configuration they give, and the matching parameters on top of a preset. The node only wires.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import rclpy.exceptions
from rclpy.node import Node
from rclpy.parameter import Parameter

from c4il_matcher.errors import MatcherError, ParameterError
from c4il_matcher.matching.params import (
    COMBINE_RULES,
    GRAPH_RULES,
    KERNELS,
    ROTATION_MODES,
    VELOCITY_FRAMES,
    MatchParams,
)
from c4il_matcher.matching.presets import DEFAULT_PRESET, PRESETS
from c4il_matcher.matching.solvers import SOLVERS
from c4il_matcher.reward.motion_expert import DEFAULT_WINDOW_SECONDS
from c4il_matcher.stream.reward_stream import ALIGNMENTS, StreamConfig
from c4il_sim.nodes.runtime import descriptor

#: Values of the ``joint_state_qos`` parameter.
JOINT_STATE_QOS = ("reliable", "sensor_data")

SIDES = ("learner", "expert")
#: Robot parameter values that mean "take the URDF from the description topic" (``topic`` is the
#: one to type: an empty value is hard to pass through a shell, ``-p learner_robot:=`` is refused).
FROM_TOPIC = ("topic", "")
#: Topic parameter values that mean "no such topic" (``none``, or an empty string).
NO_TOPIC = ("none", "")


def no_topic(value: str) -> bool:
    return value.strip().lower() in NO_TOPIC


# Parameters that define the correspondence or the reward: a change re-solves.
MATCH_PARAMETERS = (
    "graph",
    "w_rot",
    "rotation",
    "type_mask",
    "directed_edges",
    "sigma_e",
    "sigma_v",
    "sigma_s",
    "tau",
    "normalise",
    "base_offset",
    "scale_by_reach",
    "from_root",
    "learner_axes",
    "expert_axes",
    "learner_reference",
    "expert_reference",
    "expert_held",
    "solver",
    "fgw_alpha",
    "shape_weight",
    "chain_order_weight",
    "separate_base",
    "w_pose",
    "w_base_velocity",
    "w_base_pose",
    "w_end",
    "w_node_velocity",
    "w_heading",
    "tau_base_velocity",
    "tau_base_pose",
    "tau_end",
    "tau_node_velocity",
    "tau_heading",
    "gravity",
    "combine",
    "kernel",
    "base_velocity_frame",
)


class MatcherStartError(MatcherError):
    """The node cannot start (bad parameter, bad robot description, no description in time)."""


@dataclass(frozen=True)
class MatcherNodeConfig:
    """The node's read-only parameters, validated."""

    learner_robot: str
    """Built-in robot name or URDF/MJCF path; one of FROM_TOPIC = take learner_description_topic."""
    expert_robot: str
    """Built-in robot name or URDF/MJCF path; one of FROM_TOPIC = take expert_description_topic."""
    learner_description_topic: str
    expert_description_topic: str
    description_timeout: float
    """Seconds to wait for a robot_description before failing; 0 = wait as long as it takes."""
    expert_bag_joint_names: tuple[str, ...] | None
    """The joints of expert_bag's messages, for messages without names (None: their names)."""
    expert_bag: str
    """'' = expert samples from expert_topic; else the demonstration they come from."""
    expert_bag_topic: str
    learner_topic: str
    expert_topic: str
    learner_step_topic: str
    """'' = no step results (a real robot): ids 0 (``none`` on the command line is read as '')."""
    reward_topic: str
    learner_batch_topic: str
    """'' = none; else the learner's c4il_msgs/StepResultBatch (a simulator of n environments)."""
    reward_batch_topic: str
    matching_topic: str
    joint_state_qos: str
    """One of JOINT_STATE_QOS."""
    stream: StreamConfig
    status_period: float
    log_period: float
    markers_topic: str
    markers_period: float
    """Seconds between MarkerArrays; 0 = no markers."""
    markers_frame: str
    markers_offset: float
    """The expert skeleton is drawn this far along y from the learner's."""
    alignment_window: float
    """Half-width in expert seconds of the motion reward's ``window`` alignment."""
    expert_start: float
    """Where in each expert episode (expert seconds) the motion reward aligns the learner's step 0."""
    learner_dt: float
    """The learner's control period in seconds (the motion reward resamples the expert onto it)."""


def _floats(lo: float, hi: float) -> dict[str, Any]:
    return {"floats": (lo, hi)}


def _ints(lo: int, hi: int) -> dict[str, Any]:
    return {"ints": (lo, hi)}


def _array(value: Any) -> list[float] | None:
    """A DOUBLE_ARRAY parameter's value; None when not set (empty)."""
    if value is None:
        return None
    values = [float(v) for v in value]
    return values or None


def _value(node: Node, name: str) -> Any:
    """The current value of parameter ``name``; None for an array declared without a default and not set."""
    try:
        return node.get_parameter(name).value
    except rclpy.exceptions.ParameterUninitializedException:
        return None


def _width(value: Any) -> float | None:
    """A sigma parameter: 0 means "none" (MatchParams' None)."""
    return float(value) or None


def _names(value: Any) -> tuple[str, ...]:
    """A STRING_ARRAY of joint names, '' entries left out (its default for none is [''], typed)."""
    return tuple(n for n in (value or []) if n)


#: The MatcherNodeConfig fields that are their parameter's value as it is (the same name), and its type.
_CONFIG_FIELDS: dict[str, Callable[[Any], Any]] = {
    "expert_bag": str,
    "expert_bag_topic": str,
    "learner_robot": str,
    "expert_robot": str,
    "learner_description_topic": str,
    "expert_description_topic": str,
    "description_timeout": float,
    "learner_topic": str,
    "expert_topic": str,
    "reward_topic": str,
    "reward_batch_topic": str,
    "matching_topic": str,
    "status_period": float,
    "log_period": float,
    "markers_topic": str,
    "markers_period": float,
    "markers_frame": str,
    "markers_offset": float,
    "alignment_window": float,
    "expert_start": float,
    "learner_dt": float,
}

#: How each matching parameter but base_offset becomes its MatchParams field (the same name).
_MATCH_FIELDS: dict[str, Callable[[Any], Any]] = {
    "graph": str,
    "w_rot": float,
    "rotation": str,
    "type_mask": bool,
    "directed_edges": bool,
    "sigma_e": _width,
    "sigma_v": _width,
    "sigma_s": _width,
    "tau": float,
    "normalise": bool,
    "scale_by_reach": bool,
    "from_root": bool,
    "learner_axes": str,
    "expert_axes": str,
    "learner_reference": _array,
    "expert_reference": _array,
    "expert_held": _names,
    "solver": str,
    "fgw_alpha": float,
    "shape_weight": float,
    "chain_order_weight": float,
    "separate_base": bool,
    "w_pose": float,
    "w_base_velocity": float,
    "w_base_pose": float,
    "w_end": float,
    "w_node_velocity": float,
    "w_heading": float,
    "tau_base_velocity": float,
    "tau_base_pose": float,
    "tau_end": float,
    "tau_node_velocity": float,
    "tau_heading": float,
    "gravity": float,
    "combine": str,
    "kernel": str,
    "base_velocity_frame": str,
}


def declare_matcher_parameters(node: Node) -> tuple[MatcherNodeConfig, MatchParams]:
    """Declare every parameter of matcher_node on ``node``; its read-only configuration and the
    preset the matching parameters start from.

    :raises MatcherStartError: a parameter has a bad value or type.
    """
    D = Parameter.Type.DOUBLE_ARRAY
    ro, rw = True, False
    one_of = "one of "
    try:
        preset_name = node.declare_parameter(
            "preset",
            DEFAULT_PRESET,
            descriptor(
                "correspondence preset: the defaults of every matching parameter below",
                constraints=one_of + ", ".join(sorted(PRESETS)),
            ),
        ).value
    except rclpy.exceptions.ParameterException as exc:
        raise MatcherStartError(f"bad parameter: {exc}") from None
    if preset_name not in PRESETS:
        raise MatcherStartError(f"preset must be one of {', '.join(sorted(PRESETS))}; got {preset_name!r}")
    pre = PRESETS[preset_name]
    declared: list[tuple[str, Any, str, bool, dict[str, Any]]] = [
        ("learner_robot", "inverted_double_pendulum",
         "learner robot: built-in name, URDF or MJCF path; 'topic' = from learner_description_topic",
         ro, {}),
        ("expert_robot", "inverted_pendulum",
         "expert robot: built-in name, URDF or MJCF path; 'topic' = from expert_description_topic",
         ro, {}),
        ("learner_description_topic", "/robot_description",
         "learner URDF (std_msgs/String, transient local, as robot_state_publisher publishes it)",
         ro, {}),
        ("expert_description_topic", "/expert/robot_description",
         "expert URDF (std_msgs/String, transient local) when expert_robot is 'topic'", ro, {}),
        ("description_timeout", 0.0,
         "seconds to wait for a robot_description before exiting; 0 = wait (and say so) until it comes",
         ro, _floats(0.0, 86400.0)),
        ("expert_bag", "",
         "take expert samples from this demonstration bag (no expert topic); '' = from expert_topic",
         ro, {}),
        ("expert_bag_topic", "", "the JointState topic of expert_bag ('' = its only / recorded one)",
         ro, {}),
        ("expert_dataset", "",
         "take expert samples from this LeRobot dataset folder (v3.0; joint names from observation.state), "
         "in place of expert_bag; '' = none", ro, {}),
        ("expert_bag_joint_names", Parameter.Type.STRING_ARRAY,
         "the joints of expert_bag's messages in their order, for messages without names", ro, {}),
        ("learner_topic", "/learner/joint_states", "learner sensor_msgs/JointState topic", ro, {}),
        ("expert_topic", "/expert/joint_states", "expert sensor_msgs/JointState topic", ro, {}),
        ("learner_step_topic", "/learner/step_result",
         "learner c4il_msgs/StepResult, paired by stamp for the ids; none = no steps (a real robot)",
         ro, {}),
        ("reward_topic", "/correspondence/reward", "c4il_msgs/CorrespondenceReward output", ro, {}),
        ("learner_batch_topic", "",
         "the learner's c4il_msgs/StepResultBatch (sim_node num_envs > 1): states and steps in one "
         "message, rewards on reward_batch_topic; '' or none = the learner's JointState and StepResult",
         ro, {}),
        ("reward_batch_topic", "/correspondence/reward_batch",
         "c4il_msgs/CorrespondenceRewardBatch output, one per learner batch", ro, {}),
        ("matching_topic", "/correspondence/matching", "c4il_msgs/Correspondence (latched)", ro, {}),
        ("joint_state_qos", "reliable",
         "reliable: lossless, matches reliable publishers; sensor_data: best effort, matches all", ro,
         {"constraints": one_of + ", ".join(JOINT_STATE_QOS)}),
        ("alignment", "time",
         "time: expert sample stamped like the learner state; nearest: closest; latest: most recent; "
         "window: best within alignment_window of the step (motion reward)", ro,
         {"constraints": one_of + ", ".join(ALIGNMENTS)}),
        ("alignment_window", DEFAULT_WINDOW_SECONDS,
         "half-width in expert seconds of the window alignment (motion reward)", ro, _floats(0.0, 3600.0)),
        ("expert_start", 0.0,
         "expert seconds into each episode where the learner's step 0 is aligned (motion reward: time, "
         "window)", ro, _floats(0.0, 86400.0)),
        ("learner_dt", 0.0,
         "the learner's control period in seconds, needed by the motion reward (Walker2d-v5: 0.008)", ro,
         _floats(0.0, 3600.0)),
        ("max_pending", 1000, "learner stamps (and time-aligned expert samples) kept waiting", ro,
         _ints(1, 1_000_000)),
        ("stale_after", 10.0, "drop a waiting piece this many stamp seconds behind the newest learner",
         ro, _floats(0.001, 86400.0)),
        ("nearest_buffer", 10000, "expert samples searched by nearest alignment (the most recent)", ro,
         _ints(1, 10_000_000)),
        ("status_period", 1.0, "seconds between /diagnostics messages", ro, _floats(0.05, 3600.0)),
        ("log_period", 5.0, "seconds between one-line progress logs", ro, _floats(0.1, 86400.0)),
        # Matching and reward: may change at run time (re-solves).
        ("graph", pre.graph, "node rule: body (bends and end points) or joint (the thesis')", rw,
         {"constraints": one_of + ", ".join(GRAPH_RULES)}),
        ("w_rot", float(pre.w_rot), "rotation weight of d_R, length per radian (0 = positions only)", rw,
         _floats(0.0, 1000.0)),
        ("rotation", pre.rotation, "relative: rotations away from the reference posture; absolute", rw,
         {"constraints": one_of + ", ".join(ROTATION_MODES)}),
        ("type_mask", pre.type_mask, "pair roots, joints and end points each with their kind", rw, {}),
        ("directed_edges", pre.directed_edges, "K: edges parent -> child only (False: Eq. 3.4)", rw,
         {}),
        ("sigma_e", float(pre.sigma_e or 0.0),
         "edge affinity width of K^e (length^2); 0 = from the robots' scale", rw, _floats(0.0, 1e6)),
        ("sigma_v", float(pre.sigma_v or 0.0),
         "node affinity width of K^v (length^2); 0 = from the robots' scale", rw, _floats(0.0, 1e6)),
        ("sigma_s", float(pre.sigma_s or 0.0),
         "width of the structural (degree, depth) term of K^v; 0 = none", rw, _floats(0.0, 1e6)),
        ("tau", float(pre.tau), "reward temperature, r = exp(-d/tau)", rw, _floats(1e-9, 1e9)),
        ("normalise", pre.normalise, "d_C as the mean over pairs instead of their sum", rw, {}),
        ("scale_by_reach", pre.scale_by_reach, "divide positions by each robot's reach (shapes compared)",
         rw, {}),
        ("base_offset", list(pre.base_offset),
         "[x, y, z] of the expert's base in the learner's base frame", rw, {}),
        ("from_root", pre.from_root, "positions measured from each robot's root node", rw, {}),
        ("learner_axes", pre.learner_axes, "learner base frame's forward,up axes (x,z ...) or found", rw, {}),
        ("expert_axes", pre.expert_axes, "expert base frame's forward,up axes (x,z ...) or found", rw, {}),
        ("learner_reference", D, "learner reference configuration, joint order (unset = zeros)", rw, {}),
        ("expert_reference", D, "expert reference configuration, joint order (unset = zeros)", rw, {}),
        ("expert_held", list(pre.expert_held) or [""],
         "expert joints held at their reference value, e.g. [rootx] ('' = none)", rw, {}),
        ("solver", pre.solver, "graph matching solver", rw,
         {"constraints": one_of + ", ".join(sorted(SOLVERS))}),
        ("fgw_alpha", float(pre.fgw_alpha), "weight of structure against node costs in fgw/srfgw", rw,
         _floats(0.0, 1.0)),
        ("shape_weight", float(pre.shape_weight), "weight of tree shape in the fgw/srfgw node cost", rw,
         _floats(0.0, 1e6)),
        ("chain_order_weight", float(pre.chain_order_weight),
         "weight of chain order (joints from the base) in the fgw/srfgw node cost of two arms", rw,
         _floats(0.0, 1e6)),
        ("separate_base", pre.separate_base, "hold a planar base out of both graphs (base to base)", rw, {}),
        ("w_pose", float(pre.w_pose), "weight of the pose term of the reward", rw, _floats(0.0, 1.0)),
        ("w_base_velocity", float(pre.w_base_velocity), "weight of the base velocity term (motion)", rw,
         _floats(0.0, 1.0)),
        ("w_base_pose", float(pre.w_base_pose), "weight of the base height and tilt term (motion)", rw,
         _floats(0.0, 1.0)),
        ("w_end", float(pre.w_end), "weight of the end point term (motion)", rw, _floats(0.0, 1.0)),
        ("w_node_velocity", float(pre.w_node_velocity), "weight of the node velocity term (motion)", rw,
         _floats(0.0, 1.0)),
        ("w_heading", float(pre.w_heading), "weight of the heading term (where the base faces, motion)",
         rw, _floats(0.0, 1.0)),
        ("tau_base_velocity", float(pre.tau_base_velocity), "scale of the base velocity term", rw,
         _floats(1e-9, 1e9)),
        ("tau_base_pose", float(pre.tau_base_pose), "scale of the height and tilt term", rw,
         _floats(1e-9, 1e9)),
        ("tau_end", float(pre.tau_end), "scale of the end point term", rw, _floats(1e-9, 1e9)),
        ("tau_node_velocity", float(pre.tau_node_velocity), "scale of the node velocity term", rw,
         _floats(1e-9, 1e9)),
        ("tau_heading", float(pre.tau_heading), "scale of the heading term", rw, _floats(1e-9, 1e9)),
        ("gravity", float(pre.gravity), "g of the Froude units, m/s^2", rw, _floats(1e-9, 1e9)),
        ("combine", pre.combine, "how the reward's terms make r: weighted mean (sum) or geometric mean",
         rw, {"constraints": one_of + ", ".join(COMBINE_RULES)}),
        ("kernel", pre.kernel, "the shape of each term's reward: exp(-e / tau) (exp) or max(0, 1 - e / tau)",
         rw, {"constraints": one_of + ", ".join(KERNELS)}),
        ("base_velocity_frame", pre.base_velocity_frame,
         "frame of the base velocity term: the base's heading (heading) or the world's axes (world)", rw,
         {"constraints": one_of + ", ".join(VELOCITY_FRAMES)}),
        ("markers_topic", "/correspondence/markers",
         "visualization_msgs/MarkerArray of both skeletons and the pairs (RViz2, Foxglove)", ro, {}),
        ("markers_period", 0.2, "seconds between marker arrays (only after new samples); 0 = none", ro,
         _floats(0.0, 3600.0)),
        ("markers_frame", "world", "frame_id of the markers", ro, {}),
        ("markers_offset", 1.0, "metres along y between the learner's skeleton and the expert's", ro,
         _floats(-1000.0, 1000.0)),
    ]  # fmt: skip
    try:
        for name, default, description, read_only, extra in declared:
            node.declare_parameter(name, default, descriptor(description, read_only=read_only, **extra))
    except rclpy.exceptions.ParameterException as exc:
        raise MatcherStartError(f"bad parameter: {exc}") from None
    except rclpy.exceptions.InvalidParameterTypeException as exc:
        raise MatcherStartError(f"bad parameter type: {exc} (write arrays of floats as [0.0, 1.0])") from None

    def get(name: str) -> Any:
        return _value(node, name)

    qos = str(get("joint_state_qos"))
    if qos not in JOINT_STATE_QOS:
        raise MatcherStartError(f"joint_state_qos must be one of {', '.join(JOINT_STATE_QOS)}; got {qos!r}")
    stream = StreamConfig(
        alignment=str(get("alignment")),
        use_steps=not no_topic(str(get("learner_step_topic"))),
        max_pending=int(get("max_pending")),
        stale_after_ns=int(float(get("stale_after")) * 1e9),
        nearest_capacity=int(get("nearest_buffer")),
        expert_topic=node.resolve_topic_name(str(get("expert_topic"))),
        learner_topic=node.resolve_topic_name(str(get("learner_topic"))),
    )
    try:
        stream.validate()
    except MatcherError as exc:
        raise MatcherStartError(str(exc)) from None
    config = MatcherNodeConfig(
        **{name: convert(get(name)) for name, convert in _CONFIG_FIELDS.items()},
        expert_bag_joint_names=tuple(get("expert_bag_joint_names") or ()) or None,
        learner_step_topic="" if no_topic(str(get("learner_step_topic"))) else str(get("learner_step_topic")),
        learner_batch_topic=""
        if no_topic(str(get("learner_batch_topic")))
        else str(get("learner_batch_topic")),
        joint_state_qos=qos,
        stream=stream,
    )
    dataset = str(get("expert_dataset"))
    if dataset:
        from c4il_sim.demonstrations.lerobot_dataset import is_lerobot_dataset

        if config.expert_bag:
            raise MatcherStartError("give expert_bag or expert_dataset, not both")
        if not is_lerobot_dataset(dataset):
            raise MatcherStartError(f"expert_dataset:={dataset} is not a LeRobot dataset (no meta/info.json)")
        config = dataclasses.replace(config, expert_bag=dataset)
    if config.learner_batch_topic and not config.expert_bag and stream.alignment == "time":
        raise MatcherStartError(
            "time alignment pairs an expert topic's samples with one learner's stamps; a learner batch "
            "(learner_batch_topic) holds n environments: give expert_bag, or alignment nearest or latest"
        )
    return config, pre


def match_params(node: Node, preset: MatchParams, changed: dict[str, Any]) -> MatchParams:
    """MatchParams from the current parameters overlaid with ``changed`` (validated)."""

    def get(name: str) -> Any:
        return changed[name] if name in changed else _value(node, name)

    offset = _array(get("base_offset")) or [0.0, 0.0, 0.0]
    if len(offset) != 3:
        raise ParameterError(f"base_offset must be [x, y, z] (3 numbers); got {offset}")
    # On top of the preset: a field no parameter names keeps the preset's value.
    params = dataclasses.replace(
        preset,
        **{name: convert(get(name)) for name, convert in _MATCH_FIELDS.items()},
        base_offset=(offset[0], offset[1], offset[2]),
    )
    return params.validate()
