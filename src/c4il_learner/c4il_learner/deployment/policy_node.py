"""``policy_node``: a trained policy driving a robot through ros2_control.

Run: ``ros2 run c4il_learner policy_node --ros-args -p policy:=runs/one`` (a ``c4il train`` run
folder, a policy .zip with ``env_id``, or an .onnx from ``c4il export-policy``).

- subscribes ``joint_states`` (sensor_msgs/JointState, any QoS a robot publishes with): the
  observation is built from it by joint name, in the environment's layout
  (`c4il_sim.env.observation_layout`). Parts joint states do not carry (InvertedDoublePendulum's
  constraint force, Ant's contact forces) come from ``external_topic``
  (std_msgs/Float64MultiArray, the parts in layout order); without it such a policy does not start
  (exit status 2, naming the parts): nothing is made up. A free-floating base (Ant's torso) is
  read from the joint states sim_node publishes for it (``root_x`` ... ``root_rz``: position and
  rotation vector); a real robot publishes those from its state estimator under these names.
- publishes, every 1 / ``rate_hz`` s, the action clipped to the policy's bounds and never NaN:
  ``command_type:=forward`` a std_msgs/Float64MultiArray (a forward_command_controller's
  ``~/commands``), ``trajectory`` a trajectory_msgs/JointTrajectory of one point
  (joint_trajectory_controller's ``~/joint_trajectory``), on ``command_topic``, joints in
  ``command_joints`` order (default: the policy's action order).
- joint states older than ``stale_timeout`` s: ``on_stale:=hold`` repeats the last command,
  ``zero`` sends zeros; it warns and counts. Nothing is sent before the first joint state (it says
  it waits). A joint state without a needed joint, or with a value that is not finite, is refused
  and counted, and the last good one stays.
- ``/diagnostics`` every ``status_period`` s: commands sent, stale ticks, refused states, non-finite
  actions held.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from numpy.typing import NDArray
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from c4il_learner.deployment.deployed_policy import DeployedPolicy, load_deployed
from c4il_learner.errors import ConfigError
from c4il_sim.env.observation_layout import ObservationError
from c4il_sim.nodes.runtime import StartError, declare_all, descriptor, run_node

COMMAND_TYPES = ("forward", "trajectory")
ON_STALE = ("hold", "zero")


class PolicyNode(Node):
    def __init__(self, node_name: str = "policy_node", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self._configure()
        except BaseException:
            self.destroy_node()
            raise

    def _configure(self) -> None:
        declared = [
            ("policy", "", descriptor("a `c4il train` run folder, a policy .zip, or an .onnx (required)")),
            ("env_id", "", descriptor("the environment of a .zip outside a run folder ('' = the policy's)")),
            ("joint_states_topic", "joint_states", descriptor("the robot's sensor_msgs/JointState")),
            (
                "external_topic",
                "",
                descriptor("std_msgs/Float64MultiArray with the observation parts joint states lack"),
            ),
            ("command_type", "forward", descriptor("forward or trajectory", constraints="one of those")),
            ("command_topic", "/forward_command_controller/commands", descriptor("where the commands go")),
            (
                "command_joints",
                [""],
                descriptor("the controller's joints in its order (default: the policy's action order)"),
            ),
            ("rate_hz", 50.0, descriptor("commands per second", floats=(0.1, 10_000.0))),
            ("stale_timeout", 0.5, descriptor("seconds until a joint state is stale", floats=(0.001, 3600))),
            ("on_stale", "hold", descriptor("stale joint states: hold the last command, or zero")),
            ("status_period", 1.0, descriptor("seconds between /diagnostics", floats=(0.05, 3600.0))),
        ]  # fmt: skip
        get = declare_all(self, declared, StartError)

        path = str(get("policy"))
        if not path:
            raise StartError("policy is required: -p policy:=RUN_FOLDER, a .zip or an .onnx")
        self.command_type, self.on_stale = str(get("command_type")), str(get("on_stale"))
        if self.command_type not in COMMAND_TYPES:
            raise StartError(f"command_type:={self.command_type}: expected one of {', '.join(COMMAND_TYPES)}")
        if self.on_stale not in ON_STALE:
            raise StartError(f"on_stale:={self.on_stale}: expected one of {', '.join(ON_STALE)}")
        self.policy: DeployedPolicy = load_deployed(path, str(get("env_id")) or None)
        joints = [j for j in get("command_joints") if j]
        self.command_joints = joints or list(self.policy.action_joints)
        if sorted(self.command_joints) != sorted(self.policy.action_joints):
            raise StartError(
                f"command_joints {self.command_joints} are not the policy's actuated joints "
                f"{self.policy.action_joints} in some order"
            )
        self._order = np.array([self.policy.action_joints.index(j) for j in self.command_joints])
        self.stale_timeout = float(get("stale_timeout"))
        external_topic = str(get("external_topic"))
        if self.policy.external and not external_topic:
            raise StartError(
                f"{self.policy.env_id}'s observation needs what joint states do not carry: "
                + "; ".join(f"{p.what} ({p.size} value(s))" for p in self.policy.external)
                + ". Name a std_msgs/Float64MultiArray topic with them: -p external_topic:=TOPIC"
            )

        self.counts: Counter[str] = Counter()
        self._state: tuple[float, dict[str, float], dict[str, float]] | None = None
        self._external: tuple[float, NDArray[np.float64]] | None = None
        self._last_command = np.zeros(len(self.command_joints))
        self._said_stale = False
        self.create_subscription(JointState, str(get("joint_states_topic")), self._on_joint_state,
                                 qos_profile_sensor_data)  # fmt: skip
        if self.policy.external:
            self.create_subscription(
                Float64MultiArray, external_topic, self._on_external, qos_profile_sensor_data
            )
        topic = str(get("command_topic"))
        kind = Float64MultiArray if self.command_type == "forward" else JointTrajectory
        self._command_pub = self.create_publisher(kind, topic, 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0 / float(get("rate_hz")), self._tick)
        self.create_timer(float(get("status_period")), self._publish_diagnostics)
        self.get_logger().info(
            f"{self.policy.source.name} ({self.policy.env_id}): {self.command_type} commands for "
            f"{self.command_joints} on {topic} at {float(get('rate_hz')):g} Hz; waiting for the first "
            f"joint state on {self.resolve_topic_name(str(get('joint_states_topic')))}"
        )

    def _on_joint_state(self, msg: JointState) -> None:
        n = len(msg.name)
        if len(msg.position) != n or (msg.velocity and len(msg.velocity) != n):
            self._refuse(f"{n} names but {len(msg.position)} positions and {len(msg.velocity)} velocities")
            return
        positions = dict(zip(msg.name, msg.position, strict=True))
        velocities = dict(zip(msg.name, msg.velocity, strict=True)) if msg.velocity else {}
        policy = self.policy
        missing = [f"{j} (position)" for j in policy.positions_read if j not in positions]
        missing += [f"{j} (velocity)" for j in policy.velocities_read if j not in velocities]
        if missing:
            self._refuse(f"no value for {', '.join(missing)}")
            return
        needed = [positions[j] for j in policy.positions_read] + [
            velocities[j] for j in policy.velocities_read
        ]
        if not np.isfinite(needed).all():
            self._refuse("a value the policy reads is not finite")
            return
        if self._state is None:
            self.get_logger().info("first joint state: commanding")
        self._state = (time.monotonic(), positions, velocities)

    def _on_external(self, msg: Float64MultiArray) -> None:
        values = np.asarray(msg.data, dtype=np.float64)
        need = sum(p.size for p in self.policy.external)
        if values.shape != (need,) or not np.isfinite(values).all():
            self._refuse(f"external observation of {values.size} value(s) (need {need} finite ones)")
            return
        self._external = (time.monotonic(), values)

    def _refuse(self, why: str) -> None:
        self.counts["refused_states"] += 1
        self.get_logger().warning(f"joint state refused: {why} [{self.counts['refused_states']} so far]",
                                  throttle_duration_sec=2.0)  # fmt: skip

    def _tick(self) -> None:
        if self._state is None:
            return
        now = time.monotonic()
        stamp, positions, velocities = self._state
        stale = now - stamp > self.stale_timeout
        if self.policy.external:
            stale = stale or self._external is None or now - self._external[0] > self.stale_timeout
        if stale:
            self.counts["stale_ticks"] += 1
            if not self._said_stale:
                self.get_logger().warning(
                    f"joint states older than {self.stale_timeout:g} s: "
                    + ("holding the last command" if self.on_stale == "hold" else "commanding zeros")
                )
                self._said_stale = True
            if self.on_stale == "zero":
                self._last_command = np.zeros(len(self.command_joints))
            self._send(self._last_command)
            return
        if self._said_stale:
            self.get_logger().info("joint states fresh again: commanding")
            self._said_stale = False
        try:
            external = self._external[1] if self._external is not None else None
            action = self.policy.act(self.policy.observation(positions, velocities, external))
        except ObservationError as exc:  # checked on arrival already; kept so that no tick can fail
            self._refuse(str(exc))
            self._send(self._last_command)
            return
        if action is None:
            self.counts["non_finite_actions"] += 1
        else:
            self._last_command = action[self._order]
        self._send(self._last_command)

    def _send(self, command: NDArray[np.float64]) -> None:
        values = [float(v) for v in command]
        if self.command_type == "forward":
            msg: Any = Float64MultiArray(data=values)
        else:
            msg = JointTrajectory(joint_names=list(self.command_joints))
            msg.points = [JointTrajectoryPoint(positions=values)]
        self._command_pub.publish(msg)
        self.counts["commands_sent"] += 1

    def _publish_diagnostics(self) -> None:
        trouble = (
            self.counts["stale_ticks"] or self.counts["refused_states"] or self.counts["non_finite_actions"]
        )
        state = "stale" if self._said_stale else "ok"
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if trouble else DiagnosticStatus.OK,
            name=f"{self.get_name()}: policy",
            message="waiting for joint states" if self._state is None else state,
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=str(self.counts[k]))
                    for k in ("commands_sent", "stale_ticks", "refused_states", "non_finite_actions")],
        )  # fmt: skip
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run c4il_learner policy_node`` (exit status 2 when it cannot start)."""
    return run_node("policy_node", PolicyNode, args, start_errors=(ConfigError, ObservationError))


if __name__ == "__main__":
    sys.exit(main())
