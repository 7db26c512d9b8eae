"""The lock-step link between the learner and the ROS graph: steps, resets and outages over topics.

One `SimLink` talks to one ``sim_node`` (in lock-step mode) in its namespace, and to the matcher
that scores that simulator's learner states:

- ``step``: publish ``<ns>/action`` (c4il_msgs/Action, answering the current episode and step),
  then wait for the ``<ns>/step_result`` of the next step and, when the reward mode needs it, the
  ``CorrespondenceReward`` with the same episode and step ids. Results are keyed by
  (episode, step), so a late or duplicated message is never taken for another step's.
- ``reset``: call ``<ns>/reset`` (c4il_msgs/srv/Reset) and take its first observation.

A step whose result or reward does not come within ``step_timeout`` is an outage (a node was
killed, restarted or stalled): the learner says every ``step_timeout`` what it waits for, naming
the topic, and rides it out (`_ride_out`):

- it re-sends the step's action: a simulator that has taken the step already publishes it again
  (never steps twice), so a restarted matcher or expert source gets the step's joint state again
  and scores it;
- a simulator that went away and came back (or that stays silent to re-sent actions) has lost the
  episode, even when the step's StepResult came before it was killed (the matcher had not scored
  it yet): DDS announces the new simulator to the action publisher. The learner restores it
  (c4il_msgs/srv/Reset with the state of the step it is at, which every StepResult carries), then
  re-sends the action; the episode goes on exactly where it was, with the same ids.

Rewards are keyed by (episode, step), and restoring drops whatever was buffered beyond the
current step, so the learner never takes one step's reward for another's. It gives up (an error
naming what is missing) only after ``outage_timeout`` seconds.

`RosGraph` spins the node while the learner waits; `reset_links`, `handshake` and `run_step` drive
several links at once (all actions go out before any result is awaited). The Gymnasium and SB3
adapters over these links are in `c4il_learner.ros.ros_env`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, Final

import numpy as np
from c4il_msgs.msg import Action, CorrespondenceReward, StepResult
from c4il_msgs.srv import Reset
from numpy.typing import NDArray
from rclpy.event_handler import PublisherEventCallbacks, QoSPublisherMatchedInfo
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from c4il_learner.errors import LearnerError
from c4il_learner.training.settings import setting
from c4il_sim.nodes.runtime import STEP_QOS, make_executor, release, spin_once

# Results older than this many steps are dropped from the buffers (they can no longer be awaited).
_KEEP_STEPS: Final = 64

FloatArray = NDArray[np.float64]


class RosTimeoutError(LearnerError):
    """A simulator or matcher did not answer in time; the message names the topic or service."""


@dataclass(frozen=True)
class LinkConfig:
    """Where one simulator and its matcher are, and how long to wait for them (each field's
    `setting` is also the learner node's parameter of it: `c4il_learner.ros.learner_node`)."""

    # A table formatted by hand, as TrainConfig's.
    # fmt: off
    namespace: str = setting("/learner", doc=
        "Namespace of a lock-step sim_node: its action, step_result and reset live under it.")
    reward_topic: str = setting("/correspondence/reward", doc=
        "The matcher's CorrespondenceReward topic for that simulator.")
    num_envs: int = setting(1, low=1, doc=
        "Environments that sim_node steps (its num_envs); more than 1 speaks batches: action_batch, "
        "step_batch and the matcher's reward_batch_topic.")
    batch: bool = setting(False, doc=
        "Speak batches with a sim_node of one environment too (its batch:=true); always with num_envs > 1.")
    step_timeout: float = setting(5.0, above=0, doc=
        "Seconds to wait for a step's result (and its reward) before re-sending once and then failing.")
    service_timeout: float = setting(20.0, above=0, doc=
        "Seconds to wait for a simulator's reset service to appear and to answer.")
    auto_reset: bool = setting(False, doc=
        "The simulators start their next episode by themselves (sim_node auto_reset:=true): after a final "
        "step the learner takes the new episode's step 0 from step_result instead of calling reset.")
    outage_timeout: float = setting(600.0, low=0, doc=
        "Seconds to ride out a simulator or matcher that stopped answering (re-sending, restoring a "
        "restarted simulator) before failing; 0 = as long as it takes.")
    # fmt: on
    #: The matcher's CorrespondenceRewardBatch topic for a simulator of batches (its
    #: reward_batch_topic). Not a learner parameter: learner_node's reward_topics name it then.
    reward_batch_topic: str = "/correspondence/reward_batch"

    def topic(self, name: str) -> str:
        return f"{self.namespace.rstrip('/')}/{name}"

    @property
    def batched(self) -> bool:
        """True when the simulator speaks StepResultBatch and ActionBatch."""
        return self.batch or self.num_envs > 1


@dataclass
class StepData:
    """One step as the learner sees it."""

    observation: FloatArray
    r_env: float
    r_corr: float | None
    terminated: bool
    truncated: bool
    ids: tuple[int, int, int] = (0, 0, 0)
    """(episode_id, step_id, episode_index) of the step: which expert sample its reward used."""


class SimLink:
    """Publishers, subscriptions and the reset client for one simulator (see the module doc)."""

    def __init__(self, node: Node, config: LinkConfig, *, needs_reward: bool) -> None:
        self.node = node
        self.config = config
        self.needs_reward = needs_reward
        self.episode_id = 0
        self.step_id = 0
        # StepResults, or a batch's rows (`c4il_sim.env.batch.StepRow`: the same fields).
        self._results: dict[tuple[int, int], Any] = {}
        self._rewards: dict[tuple[int, int], Any] = {}  # anything with a ``reward``
        self._last_action: Any = None
        # The StepResult of the step the learner is at (its state restores a restarted simulator).
        self._anchor: Any = None
        self._resends = 0  # re-sent actions of this step that got no result
        self._sim_gone = False  # nobody subscribed to the actions during this outage
        # A simulator came (or went) after the first: it may have lost the episode, even when the
        # current step's result is already here (killed before the matcher scored it).
        self._sim_replaced = False
        self._sim_matched = False
        self.restores = 0
        self._connect()

    def _connect(self) -> None:
        """This simulator's publisher, subscriptions and reset client (a batch's slot shares its batch's)."""
        node, config = self.node, self.config
        self._action_pub: Any = node.create_publisher(
            Action,
            config.topic("action"),
            STEP_QOS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_action_matched),
        )
        self._subs = [
            node.create_subscription(StepResult, config.topic("step_result"), self._on_result, STEP_QOS)
        ]
        if self.needs_reward:
            self._subs.append(
                node.create_subscription(CorrespondenceReward, config.reward_topic, self._on_reward, STEP_QOS)
            )
        self._reset_client: Any = node.create_client(Reset, config.topic("reset"))

    def _reset_request(self, **fields: Any) -> Any:
        return Reset.Request(**fields)

    @property
    def step_topic(self) -> str:
        """Where this link's step results come from (for messages)."""
        return self.config.topic("step_result")

    def _on_action_matched(self, info: QoSPublisherMatchedInfo) -> None:
        # DDS sees a new simulator at once, a killed one only when its lease runs out (seconds).
        if info.current_count_change < 0 or (info.total_count_change > 0 and self._sim_matched):
            self._sim_replaced = True
        self._sim_matched = self._sim_matched or info.current_count > 0

    def _on_result(self, msg: StepResult) -> None:
        self._results[(int(msg.episode_id), int(msg.step_id))] = msg

    def _on_reward(self, msg: CorrespondenceReward) -> None:
        if np.isfinite(msg.reward):
            self._rewards[(int(msg.episode_id), int(msg.step_id))] = msg

    def _forget_old(self) -> None:
        # Only this episode's steps age by step count: a later episode's step 0 (a simulator that
        # reset itself) may arrive before this episode's last step is taken, and must stay.
        def old(key: tuple[int, int]) -> bool:
            episode, step = key
            return episode < self.episode_id or (
                episode == self.episode_id and step + _KEEP_STEPS < self.step_id
            )

        for buffer in (self._results, self._rewards):
            for key in [k for k in buffer if old(k)]:
                del buffer[key]

    # -- reset ---------------------------------------------------------------------------------

    def request_reset(self, seed: int | None, patient: bool = False) -> Any:
        """Send a reset request; returns the future (wait with `spin_until`).

        :param patient: wait for the service up to ``outage_timeout`` (during training: the
            simulator may be restarting), saying so every few seconds; else ``service_timeout``.
        """
        cfg = self.config
        limit = max(cfg.service_timeout, cfg.outage_timeout if cfg.outage_timeout > 0 else float("inf"))
        limit = limit if patient else cfg.service_timeout
        started = time.monotonic()
        while not self._reset_client.wait_for_service(timeout_sec=min(5.0, cfg.service_timeout)):
            if not self.node.context.ok():  # stopped (a signal): wait_for_service returns at once
                raise ExternalShutdownException()
            waited = time.monotonic() - started
            if waited >= limit:
                raise RosTimeoutError(
                    f"the reset service {cfg.topic('reset')} did not appear within {waited:.0f} s: "
                    f"is sim_node running in namespace {cfg.namespace}?"
                )
            if patient:
                self.node.get_logger().warning(
                    f"waiting {waited:.0f} s for the reset service {cfg.topic('reset')}"
                )
        return self._reset_client.call_async(self._reset_request(seed=-1 if seed is None else int(seed)))

    def finish_reset(self, future: Any) -> FloatArray:
        if not future.done():
            raise RosTimeoutError(
                f"the reset service {self.config.topic('reset')} did not answer within "
                f"{self.config.service_timeout:.0f} s"
            )
        response = future.result()
        if response is None or not response.success:
            reason = "no response" if response is None else response.message
            raise RosTimeoutError(f"reset on {self.config.topic('reset')} failed: {reason}")
        self.episode_id = int(response.episode_id)
        self.step_id = 0
        self._last_action = None
        self._sim_replaced = False  # the simulator that answered holds this episode
        self._anchor = None  # step 0's StepResult arrives on the topic (see `_current_result`)
        self._forget_old()
        return np.asarray(response.observation, dtype=np.float64)

    def _next_episode_key(self) -> tuple[int, int] | None:
        later = [key for key in self._results if key[1] == 0 and key[0] > self.episode_id]
        return min(later) if later else None

    def next_episode_ready(self) -> bool:
        """True when the step 0 of an episode after the current one has arrived (auto reset)."""
        return self._next_episode_key() is not None

    def take_next_episode(self) -> FloatArray:
        """Move on to the episode the simulator started by itself; its first observation."""
        key = self._next_episode_key()
        assert key is not None, "take_next_episode() before next_episode_ready()"
        result = self._results.pop(key)
        self.episode_id, self.step_id = key
        self._last_action = None
        self._anchor = result
        self._forget_old()
        return np.asarray(result.observation, dtype=np.float64)

    # -- step ----------------------------------------------------------------------------------

    def flush(self) -> None:
        """Send what `send_action` queued (a batch's slots queue; a simulator of one sends at once)."""

    def send_action(self, action: FloatArray) -> None:
        msg = Action()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.episode_id = self.episode_id
        msg.step_id = self.step_id
        msg.data = [float(a) for a in np.asarray(action, dtype=np.float64).ravel()]
        self._last_action = msg
        self._action_pub.publish(msg)

    def _awaited(self) -> tuple[int, int]:
        return (self.episode_id, self.step_id + 1)

    def step_ready(self) -> bool:
        key = self._awaited()
        return key in self._results and (not self.needs_reward or key in self._rewards)

    def resend(self) -> None:
        if self._last_action is not None:
            self._action_pub.publish(self._last_action)

    def missing(self) -> str:
        """What is still awaited for the current step, for an error message."""
        episode, step = self._awaited()
        if (episode, step) not in self._results:
            return (
                f"no StepResult on {self.step_topic} for episode {episode} step {step}: "
                f"is sim_node running in lockstep mode in namespace {self.config.namespace}?"
            )
        return (
            f"no CorrespondenceReward on {self.config.reward_topic} for episode {episode} step {step}: "
            "is matcher_node running, and does its expert source publish?"
        )

    def take_step(self) -> StepData:
        key = self._awaited()
        result = self._results.pop(key)
        reward = self._rewards.pop(key, None)
        self.step_id += 1
        self._anchor = result
        self._resends = 0
        self._sim_gone = False
        self._forget_old()
        return StepData(
            observation=np.asarray(result.observation, dtype=np.float64),
            r_env=float(result.reward),
            r_corr=None if reward is None else float(reward.reward),
            terminated=bool(result.terminated),
            truncated=bool(result.truncated),
            ids=(int(result.episode_id), int(result.step_id), int(result.episode_index)),
        )

    # -- outages -------------------------------------------------------------------------------

    def _current_result(self) -> Any:
        anchor = self._anchor
        if anchor is not None and (int(anchor.episode_id), int(anchor.step_id)) == (
            self.episode_id,
            self.step_id,
        ):
            return anchor
        return self._results.get((self.episode_id, self.step_id))

    def recover(self, graph: RosGraph) -> None:
        """One move against an outage of this link's step (see the module doc)."""
        if self._action_pub.get_subscription_count() == 0:
            self._sim_gone = True  # nobody to send to; wait for the simulator to come back
            return
        result_lost = self._awaited() not in self._results and (self._sim_gone or self._resends >= 2)
        if self._sim_replaced or result_lost:
            self.restore(graph)
        self.resend()
        self._resends += 1

    def restore(self, graph: RosGraph) -> bool:
        """Put the simulator back at the learner's current step; False when it cannot (yet)."""
        current = self._current_result()
        log = graph.node.get_logger()
        if current is None or not len(current.state):
            log.warning(f"cannot restore {self.config.namespace}: the state of the current step is unknown")
            return False
        if not self._reset_client.service_is_ready():
            return False
        request = self._reset_request(
            seed=-1, state=current.state, episode_id=self.episode_id, step_id=self.step_id
        )
        request.episode_index = current.episode_index
        # A request sent just as the new simulator appears can go unanswered (see _RESET_RETRY_S);
        # it is sent again, and only the newest counts: restoring twice gives the same state.
        deadline = time.monotonic() + self.config.service_timeout
        future = self._reset_client.call_async(request)
        while not graph.spin_until(future.done, min(_RESET_RETRY_S, max(deadline - time.monotonic(), 0.0))):
            if time.monotonic() >= deadline or not self.node.context.ok():
                break
            self._reset_client.remove_pending_request(future)
            future = self._reset_client.call_async(request)
        response = future.result() if future.done() else None
        if response is None or not response.success:
            why = "no answer" if response is None else response.message
            log.warning(f"restoring {self.config.namespace} failed ({why}); trying again")
            return False
        # Nothing buffered beyond this step may be taken for the steps that follow.
        for buffer in (self._results, self._rewards):
            for key in [k for k in buffer if k > (self.episode_id, self.step_id)]:
                del buffer[key]
        self.restores += 1
        self._sim_gone = False
        self._sim_replaced = False
        self._resends = 0
        log.warning(
            f"{self.config.namespace}: simulator restored at episode {self.episode_id} step "
            f"{self.step_id} ({self.restores} restore(s) so far)"
        )
        return True


class RosGraph:
    """A node and its executor, spun by the caller while it waits (no background thread).

    :param executor: the executor to spin (composed mode: the one that also runs the simulators
        and matchers of this process); default a new one (`c4il_sim.nodes.runtime.make_executor`).
    """

    def __init__(self, node: Node, executor: Executor | None = None) -> None:
        self.node = node
        self._owns_executor = executor is None
        self.executor = executor or make_executor(node.context)
        if node not in self.executor.get_nodes():
            self.executor.add_node(node)

    def close(self) -> None:
        """Release an executor made here (before the node goes); a given one stays its owner's."""
        if self._owns_executor:
            release(self.executor)

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Process callbacks until ``done()`` or ``timeout`` seconds passed; returns ``done()``."""
        deadline = time.monotonic() + timeout
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                return done()
            spin_once(self.executor, min(left, 0.05))
        return True

    def wait_for_subscribers(self, links: Sequence[SimLink], timeout: float) -> None:
        """Wait until every simulator subscribes to its action topic (DDS discovery takes ~1 s)."""

        def matched() -> bool:
            return all(link._action_pub.get_subscription_count() > 0 for link in links)

        if not self.spin_until(matched, timeout):
            lost = [
                link.config.topic("action")
                for link in links
                if link._action_pub.get_subscription_count() == 0
            ]
            raise RosTimeoutError(
                f"nobody subscribes to {', '.join(lost)} after {timeout:.0f} s: is sim_node running there?"
            )


# A request sent just after a sim_node appeared can go unanswered: Fast DDS drops the response when
# the server has not matched our response reader yet, and a restarted simulator was seen never to
# take one. An unanswered reset or restore is sent again after this many seconds (a repeated reset
# only starts one more episode, the response we get names it; a repeated restore changes nothing).
_RESET_RETRY_S: Final = 2.0


def reset_links(
    graph: RosGraph, links: Sequence[SimLink], seeds: Sequence[int | None], patient: bool = False
) -> list[FloatArray]:
    """Reset every link concurrently, re-sending unanswered requests; the first observations.

    :param patient: ride out simulators that are away (see `SimLink.request_reset`).
    """
    timeout = max(link.config.service_timeout for link in links)
    deadline = time.monotonic() + timeout
    futures = [link.request_reset(seed, patient) for link, seed in zip(links, seeds, strict=True)]
    while not all(f.done() for f in futures):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        if graph.spin_until(lambda: all(f.done() for f in futures), min(_RESET_RETRY_S, left)):
            break
        for i, (link, seed) in enumerate(zip(links, seeds, strict=True)):
            if not futures[i].done() and deadline - time.monotonic() > 0:
                futures[i] = link.request_reset(seed, patient)
    return [link.finish_reset(f) for link, f in zip(links, futures, strict=True)]


def _all_ready(links: Sequence[SimLink]) -> bool:
    return all(link.step_ready() for link in links)


def handshake(graph: RosGraph, links: Sequence[SimLink], action: FloatArray, timeout: float) -> None:
    """Prove the graph is connected before training: one probe step per simulator, answered by
    its StepResult and (when needed) its reward, retried with a new episode until ``timeout``.

    Every node discovers every other on its own (about a second after start): until the matcher
    and the expert source see the simulator, a step gets no reward. Waiting for a full round trip,
    rather than for publisher counts or a guessed time, is the one check that covers all of them.
    """
    deadline = time.monotonic() + timeout
    pending = list(links)
    while pending:
        reset_links(graph, pending, [None] * len(pending))
        for link in pending:
            link.send_action(action)
        for link in pending:
            link.flush()
        graph.spin_until(partial(_all_ready, list(pending)), 2.0)
        for link in pending:
            if link.step_ready():
                link.take_step()
        late = [link for link in pending if not link.step_ready() and link.step_id == 0]
        if late and time.monotonic() > deadline:
            raise RosTimeoutError(
                f"the graph did not answer a probe step within {timeout:.0f} s: "
                + "; ".join(link.missing() for link in late)
            )
        pending = late


def _ride_out(graph: RosGraph, links: Sequence[SimLink]) -> None:
    """Wait out an outage of some links' step (see the module doc), saying what is awaited."""
    period = max(link.config.step_timeout for link in links)
    limit = max(link.config.outage_timeout for link in links)
    log = graph.node.get_logger()
    started = time.monotonic()
    while True:
        late = [link for link in links if not link.step_ready()]
        if not late:
            break
        waited = time.monotonic() - started + period
        if limit > 0 and waited > limit:
            raise RosTimeoutError(
                f"step timed out after {waited:.0f} s: " + "; ".join(link.missing() for link in late)
            )
        log.warning(f"waiting {waited:.0f} s for the graph: " + "; ".join(link.missing() for link in late))
        for link in late:
            link.recover(graph)
        if graph.spin_until(partial(_all_ready, links), period):
            break
    log.info(f"the graph answers again after {time.monotonic() - started + period:.0f} s; training goes on")


def run_step(graph: RosGraph, links: Sequence[SimLink]) -> list[StepData]:
    """Wait for every link's step (riding out an outage) and take them."""
    timeout = max(link.config.step_timeout for link in links)
    if not graph.spin_until(partial(_all_ready, links), timeout):
        _ride_out(graph, links)
    return [link.take_step() for link in links]
