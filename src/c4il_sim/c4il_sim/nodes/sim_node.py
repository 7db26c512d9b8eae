"""``sim_node``: a thin rclpy node over :class:`c4il_sim.env.core.SimCore`.

Run: ``ros2 run c4il_sim sim_node --ros-args -p env_id:=InvertedDoublePendulum-v5 -r __ns:=/learner``

Interface (all names relative, so ``__ns`` namespaces them):

- publishes ``joint_states`` (sensor_msgs/JointState: the model's joint names, positions,
  velocities) and ``step_result`` (c4il_msgs/StepResult) after every step and every reset. The two
  messages of one step carry the identical ``header.stamp`` (node clock, strictly increasing), so a
  consumer pairs them by stamp; joint_states is published first.
- subscribes ``action`` (c4il_msgs/Action).
- serves ``reset`` (c4il_msgs/srv/Reset; a negative seed continues the random stream).
- publishes ``~/status`` (std_msgs/String, JSON, latched): ids, step and episode counts, accepted
  and rejected actions by reason, divergences.

With ``num_envs:=n`` (n > 1, or ``batch:=true``) the node steps n environments
(`c4il_sim.env.batch.SimBatch`, environment i seeded with seed + i) and speaks batches instead:
it publishes ``step_batch`` (c4il_msgs/StepResultBatch: one row per result, joint states
included, one message per vector step) and takes ``action_batch`` (c4il_msgs/ActionBatch: a row
per environment, each checked on its own as an Action is); ``reset`` takes the ``env_index``.
``joint_states`` then carries environment 0's latest state (with an auto reset, its new episode's
step 0), for RViz and a look; every environment's every step is in ``step_batch``.

QoS: joint_states, step_result and action are RELIABLE, KEEP_LAST depth 100, VOLATILE. Lock-step
training must not lose a single message, and a reliable publisher also serves best-effort
(sensor-data) subscribers, so every consumer can match. ``~/status`` is reliable, transient local,
depth 1. joint_states' history, depth and reliability may be retuned the ROS way
(``-p qos_overrides./<ns>/joint_states.publisher.reliability:=best_effort``); the other topics are
the lock-step protocol and keep theirs.

Modes:

- ``lockstep``: steps only when an action arrives whose (episode_id, step_id) is the step the
  simulator is at; anything else is rejected, logged (throttled) and counted. After an episode ends
  it waits for the ``reset`` service, or with ``auto_reset`` starts the next episode at once
  (unseeded, as a vectorised Gymnasium env does) and publishes its step 0 right after the last
  step of the one that ended.
- ``realtime``: steps on a timer every dt / realtime_factor seconds, holding the last valid action
  (zeros at the start of each episode, whose first step comes one period after its step 0; action
  ids are not checked) or, with ``policy``, the policy's action, and resets by itself when an
  episode ends. With a policy the node drives itself (the expert); a
  policy needs realtime mode. With ``command_topic:=/NAME/commands`` it also takes actions as
  std_msgs/Float64MultiArray there (in action order), as a ros2_control forward command controller
  does: a robot for `policy_node`. It then publishes ``external_observation``
  (std_msgs/Float64MultiArray) after each joint state: the parts of the observation that joint
  states do not carry (`c4il_sim.env.observation_layout`; InvertedDoublePendulum's constraint force,
  Ant's contact forces), for environments that have any.

The node resets once at start (episode 1). Clients in lock-step call ``reset`` before their first
action and answer the StepResult they got.

Its parameters, their table and their validation are `c4il_sim.nodes.sim_config`.
"""

from __future__ import annotations

import json
import sys
import time
from array import array
from collections import Counter, deque
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
import rclpy.exceptions
import rclpy.logging
from builtin_interfaces.msg import Time
from c4il_msgs.msg import Action, ActionBatch, StepResult, StepResultBatch
from c4il_msgs.srv import Reset
from numpy.typing import NDArray
from rcl_interfaces.msg import (
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, String

from c4il_sim.conventions import episode_tag
from c4il_sim.env.batch import SimBatch, StepRow
from c4il_sim.env.core import SimCore, StepOutcome
from c4il_sim.env.ids import CONTACT_FORCE_ENVS
from c4il_sim.env.observation_layout import observation_layout
from c4il_sim.env.policy import Policy, load_policy
from c4il_sim.errors import PolicyError, SimError
from c4il_sim.nodes.batch_messages import BatchError, action_rows, step_batch
from c4il_sim.nodes.runtime import LATCHED_QOS, STEP_QOS, retunable_publisher, run_node
from c4il_sim.nodes.sim_config import SimNodeConfig, declare_sim_parameters

__all__ = ["STEP_QOS", "SimNode", "SimNodeConfig", "main"]

REJECT_LOG_PERIOD = 1.0  # seconds between two log lines about the same kind of rejected action

STATUS_QOS = LATCHED_QOS


class SimNode(Node):
    """The simulator node. Raises :class:`SimError` at construction for a bad configuration."""

    def __init__(self, node_name: str = "sim_node", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self.config: SimNodeConfig = declare_sim_parameters(self)
            config = self.config
            self.batch: SimBatch | None = None
            body: dict[str, Any] = {
                "max_episode_steps": config.max_episode_steps,
                "early_termination": config.early_termination,
                "start_speed": config.start_speed,
                "contact_forces": config.contact_forces,
            }
            if config.batched:
                self.batch = SimBatch(
                    config.env_id, config.num_envs, config.seed, auto_reset=config.auto_reset,
                    threads=config.threads, **body,
                )  # fmt: skip
                self.core = self.batch.cores[0]  # names, dims and joint_states are environment 0's
            else:
                self.core = SimCore(config.env_id, config.seed, **body)
            self.policy: Policy | None = None
            if self.config.policy:
                self.policy = self._load_policy(self.config.policy)
        except BaseException:
            self.destroy_node()
            raise
        core = self.core
        self.counts: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self._held_action = np.zeros(core.action_dim, dtype=np.float64)
        self._last_stamp_ns = 0
        self._last_reject_log: dict[str, float] = {}

        # Messages are reused: publish() serialises at once, so only the changing fields are set.
        self._joint_msg = JointState()
        self._joint_msg.name = list(core.joint_names)
        self._step_msg = StepResult()
        # The last published steps, to publish again when their action is re-sent (a learner that
        # lost a result, or whose matcher restarted and needs the step's joint state once more).
        # Two: the last step, and with auto reset the next episode's step 0 it was followed by.
        # Kept as the fields of the two messages (cheap per step); messages are built only to resend.
        self._recent: deque[tuple[Any, ...]] = deque(maxlen=2)

        # A user may retune joint_states (qos_overrides, e.g. best effort to a visualiser only).
        # step_result, action and reset are the lock-step protocol the learner depends on (nothing
        # lost, nothing stale): their profile is fixed.
        self._joint_pub = retunable_publisher(self, JointState, "joint_states", STEP_QOS)
        self._status_pub = self.create_publisher(String, "~/status", STATUS_QOS)
        if self.batch is None:
            self._step_pub = self.create_publisher(StepResult, "step_result", STEP_QOS)
            self.create_subscription(Action, "action", self._on_action, STEP_QOS)
        else:
            self._batch_msg = StepResultBatch()
            self._batch_pub = self.create_publisher(StepResultBatch, "step_batch", STEP_QOS)
            self.create_subscription(ActionBatch, "action_batch", self._on_action_batch, STEP_QOS)
        self._external_pub = None
        if self.config.command_topic:
            self.create_subscription(Float64MultiArray, self.config.command_topic, self._on_command, STEP_QOS)
            layout, offset, self._external_slices = (
                observation_layout(core.env_id, core.contact_forces),
                0,
                [],
            )
            for part in layout:
                if part.kind == "external":
                    self._external_slices.append(slice(offset, offset + part.size))
                offset += part.size
            if self._external_slices:
                self._external_pub = self.create_publisher(
                    Float64MultiArray, "external_observation", STEP_QOS
                )
        self.create_service(Reset, "reset", self._on_reset)
        self.create_timer(self.config.status_period, self._publish_status)
        self._timer = None
        if self.config.mode == "realtime":
            self._timer = self.create_timer(core.dt / self.config.realtime_factor, self._tick)
            self.add_post_set_parameters_callback(self._on_parameters_set)
        self.add_on_set_parameters_callback(self._check_parameters)

        if self.batch is None:
            self._reset(self.config.seed)
        else:
            self._publish_rows(self.batch.reset_all())
        envs = ""
        if self.batch is not None:
            on = f" on {self.batch.threads} threads" if self.batch.threads > 1 else ""
            envs = f", {self.config.num_envs} environments{on} (step_batch)"
        self.get_logger().info(
            f"{core.env_id} in {self.config.mode} mode{envs}, dt={core.dt:g}s, action_dim={core.action_dim}, "
            f"joints={core.joint_names}" + (f", policy={self.config.policy}" if self.policy else "")
        )
        self._publish_status()

    # -- configuration -----------------------------------------------------------------------

    def _load_policy(self, path: str) -> Policy:
        try:
            policy = load_policy(
                path, observation_dim=self.core.observation_dim, action_dim=self.core.action_dim
            )
        except PolicyError as exc:
            if self.core.env_id not in CONTACT_FORCE_ENVS:
                raise
            raise PolicyError(
                f"{exc}; {self.core.env_id}'s observation holds its contact forces with contact_forces:=true "
                "and leaves them out with false"
            ) from None
        import torch  # loaded by load_policy already

        torch.set_num_threads(1)  # tiny MLPs: more threads only add overhead
        return policy

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # Ranges and read-only flags are enforced by rclpy; only realtime_factor may change, and
        # changing it only makes sense in realtime mode.
        for p in params:
            if p.name == "realtime_factor" and self.config.mode != "realtime":
                return SetParametersResult(
                    successful=False, reason="realtime_factor only applies to realtime mode"
                )
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name == "realtime_factor" and self._timer is not None:
                self._timer.timer_period_ns = int(self.core.dt / float(p.value) * 1e9)

    # -- stepping ----------------------------------------------------------------------------

    def _stamp(self) -> Time:
        """The node clock's now, made strictly increasing so that a stamp names one step."""
        now = self.get_clock().now().nanoseconds
        if now <= self._last_stamp_ns:
            now = self._last_stamp_ns + 1
        self._last_stamp_ns = now
        return Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)

    def _publish_step(
        self, observation: NDArray[np.float64], reward: float, terminated: bool, truncated: bool
    ) -> None:
        if not self.context.ok():  # shutting down (signal): nothing can be published any more
            return
        stamp = self._stamp()
        core = self.core
        js = self._joint_msg
        js.header.stamp = stamp
        # The episode in the frame id (a JointState names no TF frame): a plain `ros2 bag record`
        # of this topic keeps its episode boundaries (c4il_sim.demonstrations.reader reads them back).
        js.header.frame_id = episode_tag(core.episode_id)
        # array('d', bytes) takes the buffer as is: no per-element conversion by the message setter.
        js.position = array("d", core.joint_positions().tobytes())
        js.velocity = array("d", core.joint_velocities().tobytes())
        self._joint_pub.publish(js)
        if self._external_pub is not None:
            extra = Float64MultiArray()
            extra.data = array("d", np.concatenate([observation[s] for s in self._external_slices]).tobytes())
            self._external_pub.publish(extra)
        sr = self._step_msg
        sr.header.stamp = stamp
        sr.episode_id = core.episode_id
        sr.step_id = core.step_id
        sr.episode_index = core.episode_index
        sr.observation = array("d", observation.tobytes())
        sr.reward = reward
        sr.terminated = terminated
        sr.truncated = truncated
        sr.state = array("d", core.state().tobytes())
        self._step_pub.publish(sr)
        # The arrays were made for this step only, so they are kept as they are (no copy).
        self._recent.append(
            (stamp, js.header.frame_id, js.position, js.velocity, core.episode_id, core.step_id,
             core.episode_index, sr.observation, reward, terminated, truncated, sr.state)
        )  # fmt: skip

    def _reset(self, seed: int | None) -> NDArray[np.float64]:
        obs = self.core.reset(seed)
        self.counts["episodes"] += 1
        # In real time, a new episode starts as the first did: commands at zero, and its first step
        # one period after step 0 is out, so a controller answers the new state, not the last
        # episode's. (The command held from the last episode, one step long, fells the double
        # pendulum in 6 steps: a balancing policy commands +-1 most of the time.)
        self._held_action = np.zeros(self.core.action_dim, dtype=np.float64)
        if self._timer is not None:
            self._timer.reset()
        self._publish_step(obs, 0.0, False, False)
        return obs

    def _restore(self, request: Reset.Request) -> NDArray[np.float64]:
        """Continue a learner's episode where another simulator left it (see c4il_msgs/srv/Reset)."""
        if self.config.mode != "lockstep":
            raise SimError("restoring a state is for lock-step mode (a learner's episode)")
        obs = self.core.restore(
            request.state, int(request.episode_id), int(request.step_id), int(request.episode_index)
        )
        self.counts["restored"] += 1
        self._recent.clear()
        self._publish_step(obs, 0.0, False, False)
        self.get_logger().info(
            f"restored episode {request.episode_id} at step {request.step_id} for the learner "
            f"({self.counts['restored']} restore(s) so far)"
        )
        return obs

    def _apply(self, action: NDArray[np.float64]) -> StepOutcome:
        out = self.core.step(action)
        self.counts["steps"] += 1
        if out.diverged:
            self.counts["diverged"] += 1
            self.get_logger().warning(
                f"simulation diverged at episode {self.core.episode_id} step {self.core.step_id} "
                f"({out.info.get('diverged')}); episode truncated, "
                + ("resetting" if self.config.mode == "realtime" else "waiting for reset"),
                throttle_duration_sec=1.0,
            )
        self._publish_step(out.observation, out.reward, out.terminated, out.truncated)
        return out

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        # Throttled per reason (rclpy's throttle is per call site), so every kind of bad input shows.
        now = time.monotonic()
        if now - self._last_reject_log.get(reason, -np.inf) >= REJECT_LOG_PERIOD:
            self._last_reject_log[reason] = now
            self.get_logger().warning(
                f"action rejected ({reason}): {detail} [{self.rejected[reason]} rejected for this reason, "
                f"{sum(self.rejected.values())} in all]"
            )

    def _on_action(self, msg: Action) -> None:
        core = self.core
        self.counts["actions_received"] += 1
        if self.policy is not None:
            self._reject("policy_driven", "this simulator is driven by its policy")
            return
        action = np.asarray(msg.data, dtype=np.float64)
        if action.shape != (core.action_dim,):
            self._reject("wrong_length", f"expected {core.action_dim} component(s), got {action.size}")
            return
        if not np.isfinite(action).all():
            self._reject("non_finite", f"components must be finite, got {action.tolist()}")
            return
        if self.config.mode == "realtime":
            self._held_action = action.copy()
            self.counts["actions_accepted"] += 1
            return
        ids = (msg.episode_id, msg.step_id)
        if ids != (core.episode_id, core.step_id) and self._publish_again(ids):
            return
        if ids != (core.episode_id, core.step_id):
            self._reject(
                "stale_ids",
                f"answers episode {ids[0]} step {ids[1]}, simulator is at episode {core.episode_id} "
                f"step {core.step_id}",
            )
            return
        if core.done:
            self._reject(
                "episode_over", f"episode {core.episode_id} ended at step {core.step_id}; call reset"
            )
            return
        try:
            self._apply(action)
        except SimError as exc:  # checked above already; kept so that no message can stop the node
            self._reject("invalid", str(exc))
            return
        self.counts["actions_accepted"] += 1
        if core.done and self.config.auto_reset:
            # Saves the learner a service round trip per episode; the random stream continues.
            try:
                self._reset(None)
            except SimError as exc:
                self.get_logger().error(f"auto reset failed: {exc}; waiting for a reset call")

    def _publish_again(self, ids: tuple[int, int]) -> bool:
        """Publish again the step this action already caused (and what followed); False if it
        is not one of the last steps."""
        keys = [(kept[4], kept[5]) for kept in self._recent]
        answer = (ids[0], ids[1] + 1)
        if answer not in keys:
            return False
        for kept in list(self._recent)[keys.index(answer) :]:
            (
                stamp,
                frame_id,
                position,
                velocity,
                episode_id,
                step_id,
                index,
                obs,
                reward,
                term,
                trunc,
                state,
            ) = kept
            js = JointState(header=Header(stamp=stamp, frame_id=frame_id), name=self._joint_msg.name)
            js.position, js.velocity = position, velocity
            sr = StepResult(header=Header(stamp=stamp), episode_id=episode_id, step_id=step_id)
            sr.episode_index, sr.observation, sr.reward = index, obs, reward
            sr.terminated, sr.truncated, sr.state = term, trunc, state
            self._joint_pub.publish(js)
            self._step_pub.publish(sr)
        self.counts["republished"] += 1
        self.get_logger().info(
            f"action for episode {ids[0]} step {ids[1]} again: its result published again "
            f"({self.counts['republished']} so far)",
            throttle_duration_sec=5.0,
        )
        return True

    # -- batches (num_envs > 1, or batch:=true) ----------------------------------------------

    def _publish_rows(self, rows: list[StepRow]) -> None:
        """One StepResultBatch for ``rows``, after a JointState of environment 0's latest row."""
        if not rows or not self.context.ok():
            return
        assert self.batch is not None
        stamp = self._stamp()
        own = [r for r in rows if r.env_index == 0]
        if own:
            js = self._joint_msg
            js.header.stamp = stamp
            js.header.frame_id = episode_tag(own[-1].episode_id)
            js.position = array("d", own[-1].position.tobytes())
            js.velocity = array("d", own[-1].velocity.tobytes())
            self._joint_pub.publish(js)
        msg = step_batch(self._batch_msg, rows, self.batch.num_envs, self.core.joint_names)
        msg.header.stamp = stamp
        self._batch_pub.publish(msg)

    def _on_action_batch(self, msg: ActionBatch) -> None:
        assert self.batch is not None
        try:
            rows = action_rows(msg)
        except BatchError as exc:
            self.counts["actions_received"] += 1
            self._reject("malformed", str(exc))
            return
        self.counts["actions_received"] += len(rows)
        out, refused = self.batch.step(rows)
        for refusal in refused:
            self._reject(refusal.reason, refusal.detail)
        self.counts["actions_accepted"] += len(rows) - len(refused)
        self._publish_rows(out)

    def _on_reset_batch(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        assert self.batch is not None
        i = int(request.env_index)
        try:
            if len(request.state):
                row = self.batch.restore(
                    i,
                    request.state,
                    int(request.episode_id),
                    int(request.step_id),
                    int(request.episode_index),
                )
                self.get_logger().info(
                    f"restored environment {i}'s episode {request.episode_id} at step {request.step_id}"
                )
            else:
                row = self.batch.reset(i, None if request.seed < 0 else int(request.seed))
        except SimError as exc:
            response.success = False
            response.message = str(exc)
            return response
        self._publish_rows([row])
        response.success = True
        restored = f" restored at step {row.step_id}" if len(request.state) else " started"
        response.message = f"environment {i}: episode {row.episode_id}{restored}"
        response.episode_id = row.episode_id
        response.observation = array("d", row.observation.tobytes())
        return response

    def _on_command(self, msg: Float64MultiArray) -> None:
        """A forward command controller's command: the action to hold from the next step on."""
        self.counts["commands_received"] += 1
        action = np.asarray(msg.data, dtype=np.float64)
        if self.policy is not None:
            self._reject("policy_driven", "this simulator is driven by its policy")
        elif action.shape != (self.core.action_dim,):
            self._reject(
                "wrong_length", f"a command needs {self.core.action_dim} value(s), got {action.size}"
            )
        elif not np.isfinite(action).all():
            self._reject("non_finite", f"command values must be finite, got {action.tolist()}")
        else:
            self._held_action = action.copy()
            self.counts["actions_accepted"] += 1

    def _tick(self) -> None:
        core = self.core
        if core.done:
            self._reset(None)
            return
        try:
            action = self.policy(core.observation) if self.policy is not None else self._held_action
            self._apply(action)
        except SimError as exc:
            self.counts["policy_errors"] += 1
            self.get_logger().error(f"step failed: {exc}", throttle_duration_sec=1.0)

    def _on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        if self.batch is not None:
            return self._on_reset_batch(request, response)
        if request.env_index != 0:
            response.success = False
            response.message = f"env_index {request.env_index}: this simulator has one environment (0)"
            return response
        try:
            if len(request.state):
                obs = self._restore(request)
            else:
                obs = self._reset(None if request.seed < 0 else int(request.seed))
        except SimError as exc:
            response.success = False
            response.message = str(exc)
            return response
        response.success = True
        restored = f" restored at step {self.core.step_id}" if len(request.state) else " started"
        response.message = f"episode {self.core.episode_id}{restored}"
        response.episode_id = self.core.episode_id
        response.observation = array("d", obs.tobytes())
        return response

    # -- status ------------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        """The node's counters and state (what ~/status publishes as JSON)."""
        core = self.core
        counts = self.counts + self.batch.counts if self.batch is not None else self.counts
        return {
            "env_id": core.env_id,
            "num_envs": self.config.num_envs,
            "mode": self.config.mode,
            "policy": self.config.policy,
            "episode_id": core.episode_id,
            "step_id": core.step_id,
            "waiting_for_reset": core.done and self.config.mode == "lockstep",
            "episodes": counts["episodes"],
            "steps": counts["steps"],
            "actions_received": counts["actions_received"],
            "actions_accepted": counts["actions_accepted"],
            "rejected": dict(self.rejected),
            "rejected_total": sum(self.rejected.values()),
            "diverged": counts["diverged"],
            "policy_errors": counts["policy_errors"],
            "republished": counts["republished"],
            "restored": counts["restored"],
        }

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=json.dumps(self.status(), sort_keys=True)))

    def close(self) -> None:
        """Release the environment, destroy the node, then log the final counters."""
        summary = json.dumps(self.status(), sort_keys=True)
        logger_name = self.get_logger().name
        (self.batch or self.core).close()
        self.destroy_node()
        # Logged after destroy_node: on a signal the context is already shut down, and the node's
        # logger would fail to publish the line to /rosout.
        rclpy.logging.get_logger(logger_name).info(f"stopped: {summary}")


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``sim_node``: 0 on a clean shutdown (SIGINT/SIGTERM), 2 on a bad configuration."""
    return run_node("sim_node", SimNode, args, start_errors=(SimError,))


if __name__ == "__main__":
    sys.exit(main())
