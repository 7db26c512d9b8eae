"""``matcher_node``: correspondence rewards on a topic, from bags, simulators or a real robot.

Run: ``ros2 run c4il_matcher matcher_node --ros-args -p alignment:=time`` (or ``.venv/bin/matcher_node``).

A thin rclpy adapter: messages become plain values for :class:`c4il_matcher.stream.reward_stream.RewardStream`
(pairing, alignment, skipping and counting) and :class:`c4il_matcher.reward.model.CorrespondenceModel`
(the correspondence and the reward); the parameter table is `c4il_matcher.node.config`, the
diagnostics `c4il_matcher.node.diagnostics`; this module wires topics to them.

Topics (parameters; absolute defaults, so ``-r /learner/joint_states:=/robot/joint_states`` works
as well as ``-p learner_topic:=...``):

- with ``expert_bag`` set, the node reads that demonstration itself and takes the expert sample
  of every learner step from it (`c4il_matcher.reward.expert_alignment`: ``time`` by the StepResult's
  ``episode_index`` and ``step_id``, ``nearest`` over the whole demonstration), the same samples
  ``c4il train`` uses in process; it then subscribes to no expert topic. ``expert_bag_topic``
  picks the JointState topic of a bag with several.
- subscribes ``expert_topic`` (``/expert/joint_states``) and ``learner_topic``
  (``/learner/joint_states``), sensor_msgs/JointState; and ``learner_step_topic``
  (``/learner/step_result``, c4il_msgs/StepResult; ``''`` for a robot without steps: the reward then
  carries ids 0 and the JointState's stamp; ``none`` says the same on a command line).
- with ``learner_batch_topic`` (``/learner/step_batch`` of a ``sim_node -p num_envs:=n``) it
  subscribes that c4il_msgs/StepResultBatch instead of the learner's JointState and StepResult:
  a row holds both. Each environment's rows go through a reward stream of their own
  (`c4il_matcher.stream.batch_rewards`), so each gets exactly the reward a simulator of one gets; one
  c4il_msgs/CorrespondenceRewardBatch per batch goes to ``reward_batch_topic``
  (``/correspondence/reward_batch``), stamped with the batch's stamp.
- publishes ``reward_topic`` (``/correspondence/reward``, c4il_msgs/CorrespondenceReward, reliable)
  for each learner state, stamped with that state's stamp and carrying its step's ids;
  ``matching_topic`` (``/correspondence/matching``, c4il_msgs/Correspondence, reliable + transient
  local: a late subscriber gets it) after every solve; ``/diagnostics``
  (diagnostic_msgs/DiagnosticArray) every ``status_period`` s with received / skipped / published
  counts per topic and the last solve; and a one-line log every ``log_period`` s.
- publishes ``markers_topic`` (``/correspondence/markers``, visualization_msgs/MarkerArray, reliable,
  depth 1) every ``markers_period`` s (0: never) when a new learner or expert sample came: both
  skeletons at the latest configurations, the expert's ``markers_offset`` m along y, and a line per
  matched pair coloured by its score, in frame ``markers_frame``
  (layout: `c4il_matcher.node.correspondence_markers`).
- with ``learner_robot:=topic`` (or ``expert_robot:=topic``) it takes the URDF from the robot's
  ``robot_description`` topic (std_msgs/String, reliable + transient local, as robot_state_publisher
  publishes it; the learner's default is a real robot's ``/robot_description``). It waits as long as
  it takes, saying so every 10 s; with ``description_timeout`` > 0 it exits (status 2) after that
  many seconds with an error naming the topic.

QoS of the joint states (``joint_state_qos``):

- ``reliable`` (default): RELIABLE, keep last 100. Lock-step training must not lose a state (a lost
  learner state is a step without a reward, which stalls a learner waiting for it). Matches every
  reliable publisher: our sim_node and bag_player, robot_state_publisher-style drivers.
- ``sensor_data``: BEST_EFFORT (rclpy's sensor-data profile). Needed for publishers that offer only
  best effort (many robot drivers): a reliable subscription does not match them (the node logs an
  incompatible-QoS warning naming this parameter). A best-effort subscription also receives from
  reliable publishers, but may drop under load.

``joint_state_qos`` picks the default profile; the ROS QoS overrides (rclpy's
``qos_overrides.<topic>.subscription.{history,depth,reliability}``, read-only: given at start)
apply on top of it, e.g. ``-p qos_overrides./expert/joint_states.subscription.reliability:=best_effort``
(the topic as resolved; the learner's likewise). The reward and markers publishers take
``qos_overrides.<topic>.publisher.*`` the same way (`c4il_matcher.node.qos`); a value rclpy
refuses fails the start (status 2). The rest is fixed: the StepResult subscription
is always reliable (lock-step protocol: it only ever comes from a simulator, and a lost step result
stalls the learner), and the latched topics (matching, robot_description) stay reliable + transient
local, which late joiners rely on.

Alignment (``alignment``; METHOD.md section 5): ``time`` pairs the learner state with the expert
sample of the identical stamp (bag_player in lock-step stamps expert sample t with learner step
t's stamp); ``nearest`` takes the closest of the last ``nearest_buffer`` expert samples;
``latest`` the most recent expert sample (a live expert or a real robot).

The motion reward (``preset:=motion``, or any motion weight ``w_base_velocity``, ``w_base_pose``,
``w_end``, ``w_node_velocity``, ``w_heading`` > 0): the node needs ``expert_bag`` and ``learner_dt`` (the
learner's control period), reads the learner's velocities from its JointStates, and scores each
step with `c4il_matcher.reward.motion_expert.MotionScorer` (``time``, ``window`` within
``alignment_window`` expert seconds, or ``nearest``), the scorer ``c4il train`` uses in process;
``expert_start`` aligns the learner's step 0 that many expert seconds into each expert episode.
Switching between the pose and the motion reward at run time is refused (restart the node).

Matching parameters start from the read-only ``preset`` (``body``, the default, or ``thesis``; see
``c4il_matcher.matching.presets``); each of them (``graph``, ``w_rot``, ``rotation``, ``type_mask``,
``directed_edges``, ``sigma_e``, ``sigma_v``, ``sigma_s``, ``tau``, ``normalise``,
``base_offset``, ``scale_by_reach``, ``from_root``, ``learner_axes``, ``expert_axes``, ``learner_reference``,
``expert_reference``, ``solver``, ``fgw_alpha``, ``shape_weight``, ``chain_order_weight``, ...) can be set
on top. They are validated at start and on every change; a change that is accepted re-solves the
correspondence and republishes it.
"""

from __future__ import annotations

import dataclasses
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

from c4il_msgs.msg import (
    Correspondence,
    CorrespondenceReward,
    CorrespondenceRewardBatch,
    NodePair,
    StepResult,
    StepResultBatch,
)
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (
    SetParametersResult,
)
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.task import Future
from sensor_msgs.msg import JointState

from c4il_matcher.errors import MatcherError
from c4il_matcher.matching.params import MatchParams
from c4il_matcher.node.config import (
    JOINT_STATE_QOS,
    MATCH_PARAMETERS,
    SIDES,
    MatcherNodeConfig,
    MatcherStartError,
    declare_matcher_parameters,
    match_params,
)
from c4il_matcher.node.diagnostics import MatcherDiagnostics
from c4il_matcher.node.markers import MatcherMarkers
from c4il_matcher.node.qos import RELIABLE_QOS
from c4il_matcher.node.robot_sources import MatcherRobots
from c4il_matcher.reward.expert_alignment import ExpertTrajectories
from c4il_matcher.reward.model import CorrespondenceModel
from c4il_matcher.reward.motion import MotionModel
from c4il_matcher.reward.motion_expert import ExpertMotion, MotionScorer
from c4il_matcher.stream.batch_rewards import BatchRewardStream, RowReward
from c4il_matcher.stream.joint_samples import SampleError
from c4il_matcher.stream.reward_stream import ModelScorer, RewardOut, RewardStream
from c4il_sim.conventions import stamp_ns, stamp_of
from c4il_sim.demonstrations.bags import Demonstration, read_demonstration
from c4il_sim.errors import SimError
from c4il_sim.nodes.batch_messages import BatchError, step_rows
from c4il_sim.nodes.runtime import LATCHED_QOS, retunable_publisher, retunable_subscription, run_node

__all__ = ["JOINT_STATE_QOS", "MatcherNode", "MatcherNodeConfig", "MatcherStartError", "main"]


class MatcherNode(Node):
    """The matcher node. Raises :class:`MatcherStartError` at construction for a bad configuration."""

    def __init__(self, node_name: str = "matcher_node", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self.config, self._preset = declare_matcher_parameters(self)
            self.params = match_params(self, self._preset, {})
        except BaseException:
            self.destroy_node()
            raise
        cfg = self.config
        self.demonstration: Demonstration | None = None
        if cfg.expert_bag:
            try:
                self.demonstration = read_demonstration(
                    cfg.expert_bag, topic=cfg.expert_bag_topic or None, joint_names=cfg.expert_bag_joint_names
                )
            except SimError as exc:
                self.destroy_node()
                raise MatcherStartError(f"cannot read expert_bag {cfg.expert_bag!r}: {exc}") from None
            self.get_logger().info(f"expert samples from {cfg.expert_bag}: {self.demonstration.summary()}")
            for note in self.demonstration.notes:
                self.get_logger().warning(f"{cfg.expert_bag}: {note}")
        self.model: CorrespondenceModel | None = None
        self.stream: RewardStream | None = None
        #: With learner_batch_topic: a stream per environment (``stream`` is then environment 0's).
        self.batch_stream: BatchRewardStream | None = None
        # Checked parameters and the model solved with them, installed once rclpy has set them.
        self._candidate: tuple[MatchParams, CorrespondenceModel | None, MotionScorer | None] | None = None
        self.errors: Counter[str] = Counter()
        self._last: RewardOut | None = None
        self._subscriptions_made = False
        self._diagnostics = MatcherDiagnostics(self.get_name(), self.get_fully_qualified_name())

        self._reward_msg = CorrespondenceReward()
        self._reward_batch_msg = CorrespondenceRewardBatch()
        # Every event handler is one more waitable the Python executor walks on every wake-up
        # (measurably fewer rewards/s): the reward publisher keeps rclpy's incompatible-QoS
        # warning, the others and the step subscription do without.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        # The sample callbacks only keep the newest message of each side, for the markers' timer.
        self._newest: dict[str, JointState | None] = dict.fromkeys(SIDES)
        self._markers: MatcherMarkers | None = None
        if cfg.markers_period > 0 and not cfg.markers_frame:
            self.destroy_node()
            raise MatcherStartError("markers_frame must name a frame (markers_period 0 turns markers off)")
        try:
            # The reward, the markers and the joint states may be retuned the ROS way (see the
            # module docstring): a bad override fails the start.
            if cfg.learner_batch_topic:  # rewards go out as batches only
                self._reward_batch_pub = self.create_publisher(
                    CorrespondenceRewardBatch, cfg.reward_batch_topic, RELIABLE_QOS, event_callbacks=quiet
                )
            else:
                self._reward_pub = retunable_publisher(
                    self, CorrespondenceReward, cfg.reward_topic, RELIABLE_QOS
                )
            # Latched, read once by late joiners: fixed.
            self._matching_pub = self.create_publisher(
                Correspondence, cfg.matching_topic, LATCHED_QOS, event_callbacks=quiet
            )
            self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10, event_callbacks=quiet)
            if cfg.markers_period > 0:
                self._markers = MatcherMarkers(
                    self, cfg, self._newest, self.errors, self.demonstration is not None
                )
            self.robots = MatcherRobots(self, cfg, self.errors, lambda: self.params.graph, self._install)
            self.graphs = self.robots.graphs
            if all(self.graphs.values()):
                self._install()
        except BaseException:
            self.destroy_node()
            raise
        #: Done with a MatcherStartError when the node must stop (no robot description in time).
        self.failure: Future = self.robots.failure
        self.robots.wait()
        self.create_timer(cfg.status_period, self._publish_diagnostics)
        self.create_timer(cfg.log_period, self._log_line)
        if self._markers is not None:
            self.create_timer(cfg.markers_period, self._publish_markers)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

    # -- configuration -----------------------------------------------------------------------

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # Ranges, types and read-only flags are enforced by rclpy before this runs. Here: the
        # method's own validation, and a trial solve, so that an accepted change always works.
        changed = {p.name: p.value for p in params if p.name in MATCH_PARAMETERS}
        # Parameters this node does not own pass: rclpy's qos_overrides.* are declared with their
        # subscription, after this callback is added when a robot comes from a description topic.
        if not changed:
            return SetParametersResult(successful=True)
        try:
            checked = match_params(self, self._preset, changed)
            if checked.uses_motion != self.params.uses_motion:
                # The stream reads velocities and follows steps for the one, not the other.
                raise MatcherStartError(
                    "switching between the pose reward and the motion reward (motion weights > 0) "
                    "needs a restart of the node"
                )
            ready = all(self.graphs.values())
            model = self._build(checked) if ready else None
            motion = self._motion_scorer(checked) if ready else None
        except MatcherError as exc:
            self.get_logger().warning(f"parameter change rejected: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self._candidate = (checked, model, motion)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if self._candidate is None:
            return
        (self.params, model, motion), self._candidate = self._candidate, None
        if model is not None:
            changed = ", ".join(f"{p.name}={p.value}" for p in params)
            self.get_logger().info(f"matching parameters changed ({changed}): re-solved")
            if motion is not None and self.stream is not None:
                self.stream.set_motion(motion)
            if motion is not None and self.batch_stream is not None:
                self.batch_stream.set_motion(motion)
            self._set_model(model)

    # -- robots and the correspondence ---------------------------------------------------------

    def _build(self, params: MatchParams) -> CorrespondenceModel:
        learner, expert = self.graphs["learner"], self.graphs["expert"]
        assert learner is not None and expert is not None
        try:
            return CorrespondenceModel.build(learner, expert, params)
        except MatcherError as exc:
            raise MatcherStartError(f"cannot match {learner.name!r} with {expert.name!r}: {exc}") from None

    def _motion_scorer(self, params: MatchParams) -> MotionScorer | None:
        """The motion reward's scorer for ``params`` (None for the pose reward): the same
        `MotionScorer` ``c4il train`` builds in process."""
        cfg = self.config
        if not params.uses_motion:
            if cfg.expert_start > 0:
                raise MatcherStartError(
                    f"expert_start {cfg.expert_start} needs the motion reward (preset motion, or a motion "
                    "weight > 0); the pose reward aligns each learner step with the expert's from the start"
                )
            return None
        if self.demonstration is None:
            raise MatcherStartError(
                "the motion reward (motion weights > 0) scores against a whole demonstration: set "
                "expert_bag (expert topics carry no episode to follow)"
            )
        if cfg.learner_dt <= 0:
            raise MatcherStartError(
                "the motion reward needs learner_dt, the learner's control period in seconds "
                "(Walker2d-v5: 0.008, Ant-v5 and HalfCheetah-v5: 0.05)"
            )
        learner, expert = self.graphs["learner"], self.graphs["expert"]
        assert learner is not None and expert is not None
        try:
            model = MotionModel.build(learner, expert, params)
            motion = ExpertMotion.from_demonstration(self.demonstration, model, cfg.learner_dt)
            return MotionScorer(model, motion, cfg.stream.alignment, cfg.alignment_window, cfg.expert_start)
        except MatcherError as exc:
            raise MatcherStartError(f"no motion reward from expert_bag {cfg.expert_bag!r}: {exc}") from None

    def _install(self) -> None:
        """Solve with both graphs and (re)create the reward stream and the subscriptions."""
        model = self._build(self.params)
        motion = self._motion_scorer(self.params)
        learner, expert = model.learner, model.expert
        demonstration = None
        config = self.config.stream
        if self.config.learner_batch_topic:
            config = dataclasses.replace(config, use_steps=True)  # a batch row holds its step

        scorer = ModelScorer(model)  # one for every environment's stream: a batch is scored in one call

        def make_stream() -> RewardStream:
            return RewardStream(learner.joint_names, expert.joint_names, scorer, config,
                                demonstration, motion)  # fmt: skip

        try:
            if self.demonstration is not None and motion is None:
                demonstration = ExpertTrajectories.from_demonstration(self.demonstration, expert.joint_names)
            stream = make_stream()
        except MatcherError as exc:
            raise MatcherStartError(str(exc)) from None
        if self.config.learner_batch_topic:
            self.batch_stream = BatchRewardStream(make_stream)
            self.batch_stream.streams[0] = stream
        elif self.stream is not None:
            # A new description: counters go on, waiting pieces of the old robots are gone.
            stream.counts = self.stream.counts
        self.stream = stream
        self._set_model(model)
        if not self._subscriptions_made:
            self._make_subscriptions()

    def _set_model(self, model: CorrespondenceModel) -> None:
        self.model = model
        if self.stream is not None:
            self.stream.set_scorer(ModelScorer(model))
        if self.batch_stream is not None:
            self.batch_stream.set_scorer(ModelScorer(model))
        corr = model.correspondence
        msg = Correspondence()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.learner_nodes = list(corr.learner_nodes)
        msg.expert_nodes = list(corr.expert_nodes)
        msg.pairs = [
            NodePair(learner_index=i, expert_index=a, score=float(s))
            for (i, a), s in zip(corr.pairs, corr.pair_scores, strict=True)
        ]
        msg.scores = [float(v) for v in corr.scores.reshape(-1)]
        msg.solver = corr.solver
        msg.solve_seconds = float(corr.solve_seconds)
        for side in ("learner", "expert"):
            rotation, cues = model.base_frame(side)
            setattr(msg, f"{side}_frame", [float(v) for v in rotation.reshape(-1)])
            setattr(msg, f"{side}_frame_cues", " ".join(f"{axis}={cue}" for axis, cue in cues.items()))
        self._matching_pub.publish(msg)
        if self._markers is not None:
            self._markers.reset()
        self.get_logger().info(
            f"correspondence ({corr.solver}, {corr.solve_seconds * 1e3:.2f} ms): "
            + ", ".join(f"{a}<->{b}" for a, b in corr.named_pairs())
        )

    def _make_subscriptions(self) -> None:
        cfg = self.config
        js_qos = RELIABLE_QOS if cfg.joint_state_qos == "reliable" else qos_profile_sensor_data
        inputs = [] if cfg.learner_batch_topic else [(cfg.learner_topic, self._on_learner)]
        if self.demonstration is None:
            inputs.insert(0, (cfg.expert_topic, self._on_expert))
        for topic, callback in inputs:
            events = SubscriptionEventCallbacks(
                incompatible_qos=lambda _ev, topic=topic: self._incompatible(topic)
            )
            # js_qos is the default profile; ROS overrides apply on top.
            retunable_subscription(self, JointState, topic, callback, js_qos, event_callbacks=events)
        # Lock-step protocol: a step result lost or dropped stalls the learner, so no override.
        if cfg.learner_batch_topic:
            self.create_subscription(
                StepResultBatch,
                cfg.learner_batch_topic,
                self._on_batch,
                RELIABLE_QOS,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
            )
        elif cfg.learner_step_topic:
            self.create_subscription(
                StepResult,
                cfg.learner_step_topic,
                self._on_step,
                RELIABLE_QOS,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
            )
        self._subscriptions_made = True
        learner = (
            f"batches {self.resolve_topic_name(cfg.learner_batch_topic)}"
            if cfg.learner_batch_topic
            else self.resolve_topic_name(cfg.learner_topic)
            + (f" + {self.resolve_topic_name(cfg.learner_step_topic)}" if cfg.learner_step_topic else "")
        )
        self.get_logger().info(
            f"alignment {cfg.stream.alignment}: learner {learner}"
            + (
                f", expert {cfg.expert_bag}"
                if self.demonstration is not None
                else f", expert {self.resolve_topic_name(cfg.expert_topic)} ({cfg.joint_state_qos})"
            )
            + " -> "
            + self.resolve_topic_name(cfg.reward_batch_topic if cfg.learner_batch_topic else cfg.reward_topic)
        )

    def _incompatible(self, topic: str) -> None:
        self.errors["incompatible_qos"] += 1
        self.get_logger().warning(
            f"a publisher on {topic} offers a QoS this reliable subscription cannot match (best effort?); "
            "start the matcher with -p joint_state_qos:=sensor_data to receive it",
            throttle_duration_sec=5.0,
        )

    # -- messages ----------------------------------------------------------------------------

    def _publish(self, outs: list[RewardOut]) -> None:
        msg = self._reward_msg
        for out in outs:
            msg.header.stamp = stamp_of(out.stamp_ns)
            msg.episode_id = out.episode_id
            msg.step_id = out.step_id
            msg.reward = out.reward
            msg.distance = out.distance
            msg.expert_episode = out.expert_episode
            msg.expert_sample = out.expert_sample
            self._reward_pub.publish(msg)
            self._last = out

    def _skipped(self, err: SampleError) -> None:
        assert self.stream is not None
        total = sum(c["skipped"] for c in self.stream.counts.values())
        self.get_logger().warning(f"sample skipped ({err.reason}): {err} [{total} skipped so far]",
                                  throttle_duration_sec=2.0)  # fmt: skip

    def _failed(self, where: str, exc: Exception) -> None:
        # A bug or a model error must not take the node down: count it and say what it was.
        self.errors[where] += 1
        self.get_logger().error(
            f"{where} message failed: {type(exc).__name__}: {exc}", throttle_duration_sec=2.0
        )

    def _feed(self, where: str, take: Callable[[], list[RewardOut]]) -> None:
        """Publish the rewards ``take`` (one stream input) completes; a skipped sample is logged, a
        failure counted under ``where`` (`_failed`)."""
        try:
            self._publish(take())
        except SampleError as err:
            self._skipped(err)
        except Exception as exc:
            self._failed(where, exc)

    def _publish_batch(self, stamp: Any, rewards: list[RowReward]) -> None:
        if not rewards:
            return
        msg = self._reward_batch_msg
        msg.header.stamp = stamp
        msg.env_index = [r.env_index for r in rewards]
        msg.episode_id = [r.out.episode_id for r in rewards]
        msg.step_id = [r.out.step_id for r in rewards]
        msg.reward = [r.out.reward for r in rewards]
        msg.distance = [r.out.distance for r in rewards]
        msg.expert_episode = [r.out.expert_episode for r in rewards]
        msg.expert_sample = [r.out.expert_sample for r in rewards]
        self._reward_batch_pub.publish(msg)
        self._last = rewards[-1].out

    def _on_batch(self, msg: StepResultBatch) -> None:
        batch = self.batch_stream
        assert batch is not None
        try:
            rows = step_rows(msg)
            rewards, skipped = batch.on_rows(stamp_ns(msg.header.stamp), msg.joint_names, rows)
            for err in skipped:
                self._skipped(err)
            self._publish_batch(msg.header.stamp, rewards)
        except BatchError as exc:
            self._failed("learner_batch", exc)
        except Exception as exc:
            self._failed("learner_batch", exc)

    def _on_expert(self, msg: JointState) -> None:
        stream = self.stream
        assert stream is not None
        self._newest["expert"] = msg
        if self.batch_stream is not None:
            batch = self.batch_stream
            stamp = msg.header.stamp
            self._feed_batch(
                lambda: batch.on_expert(stamp_ns(stamp), msg.name, msg.position, msg.header.frame_id), stamp
            )
            return
        self._feed(
            "expert",
            lambda: stream.on_expert(stamp_ns(msg.header.stamp), msg.name, msg.position, msg.header.frame_id),
        )

    def _feed_batch(self, take: Callable[[], list[RowReward]], stamp: Any) -> None:
        try:
            self._publish_batch(stamp, take())
        except SampleError as err:
            self._skipped(err)
        except Exception as exc:
            self._failed("expert", exc)

    def _on_learner(self, msg: JointState) -> None:
        stream = self.stream
        assert stream is not None
        self._newest["learner"] = msg
        self._feed(
            "learner",
            lambda: stream.on_learner_state(stamp_ns(msg.header.stamp), msg.name, msg.position, msg.velocity),
        )

    def _on_step(self, msg: StepResult) -> None:
        stream = self.stream
        assert stream is not None
        self._feed(
            "learner_step",
            lambda: stream.on_learner_step(
                stamp_ns(msg.header.stamp), msg.episode_id, msg.step_id, msg.episode_index
            ),
        )

    def _publish_markers(self) -> None:
        assert self._markers is not None
        self._markers.publish(self.model, self.stream, self._last)

    # -- status ------------------------------------------------------------------------------

    def counts(self) -> dict[str, dict[str, int]]:
        """Per role (expert, learner, learner_step, reward): the stream's counters."""
        stream = self.batch_stream or self.stream
        if stream is None:
            return {}
        return {role: dict(c) for role, c in stream.counts.items()}

    def _publish_diagnostics(self) -> None:
        cfg = self.config
        statuses = self._diagnostics.statuses(
            model=self.model,
            waiting_for=self.robots.missing(),
            alignment=cfg.stream.alignment,
            errors=self.errors,
            stream=self.batch_stream or self.stream,
            topics=self._diagnosed_topics(),
            last=self._last,
        )
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)

    def _diagnosed_topics(self) -> dict[str, str]:
        """Per role, the topic its counters are shown under ('' = not shown)."""
        cfg, resolve = self.config, self.resolve_topic_name
        expert = cfg.stream.expert_topic if self.demonstration is None else ""
        if cfg.learner_batch_topic:  # the rows are the learner's states and steps
            batches = resolve(cfg.learner_batch_topic)
            return {"expert": expert, "learner": batches, "learner_batch": batches,
                    "reward": resolve(cfg.reward_batch_topic)}  # fmt: skip
        return {
            "expert": expert,
            "learner": cfg.stream.learner_topic,
            "learner_step": resolve(cfg.learner_step_topic) if cfg.learner_step_topic else "",
            "reward": resolve(cfg.reward_topic),
        }

    def _log_line(self) -> None:
        stream = self.batch_stream or self.stream
        line = None if stream is None else self._diagnostics.progress_line(stream, self._last)
        if line is not None:
            self.get_logger().info(line)

    def close(self) -> None:
        """Log the final counters and destroy the node."""
        line = f"stopping: {self.counts()}"
        if self.context.ok():
            self.get_logger().info(line)
        else:
            # After SIGINT the context is shut down and the rosout publisher with it.
            print(f"[matcher_node] {line}", file=sys.stderr, flush=True)
        self.destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``matcher_node``: 0 on a clean shutdown (SIGINT/SIGTERM), 2 when it cannot start."""
    return run_node("matcher_node", MatcherNode, args, start_errors=(MatcherError,))


if __name__ == "__main__":
    sys.exit(main())
