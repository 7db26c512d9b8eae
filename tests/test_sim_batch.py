"""A simulator of n environments (`SimBatch`, ``sim_node -p num_envs:=n``): each environment is
what a simulator of one is, step for step, and a batch of rows is checked row by row."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from c4il_msgs.msg import ActionBatch, StepResultBatch
from c4il_msgs.srv import Reset
from std_msgs.msg import String

from c4il_sim.env.batch import ActionRow, SimBatch, StepRow
from c4il_sim.env.core import SimCore
from c4il_sim.errors import SimError
from c4il_sim.nodes.batch_messages import BatchError, action_batch, action_rows, step_batch, step_rows
from c4il_sim.nodes.sim_node import STATUS_QOS, STEP_QOS
from ros_procs import NodeProcess, RosClient, ros_client, start_node

ENV = "InvertedDoublePendulum-v5"
STEPS = 20  # a short time limit, so that episodes end (and auto reset) within a test


def _single(core: SimCore, obs: np.ndarray, reward: float, term: bool, trunc: bool) -> tuple[Any, ...]:
    """What a simulator of one gives for its step: the fields a StepRow holds, env_index aside."""
    joints = core.joint_positions().tolist(), core.joint_velocities().tolist()
    return (core.episode_id, core.step_id, core.episode_index, obs.tolist(), reward, term, trunc,
            core.state().tolist(), *joints)  # fmt: skip


def _fields(row: StepRow) -> tuple[Any, ...]:
    joints = row.position.tolist(), row.velocity.tolist()
    return (row.episode_id, row.step_id, row.episode_index, row.observation.tolist(), row.reward,
            row.terminated, row.truncated, row.state.tolist(), *joints)  # fmt: skip


def test_each_environment_of_a_batch_is_a_simulator_of_one() -> None:
    n, seed = 3, 11
    batch = SimBatch(ENV, n, seed, auto_reset=True, max_episode_steps=STEPS)
    singles = [SimCore(ENV, seed + i, max_episode_steps=STEPS) for i in range(n)]
    try:
        first = batch.reset_all()
        assert [r.env_index for r in first] == list(range(n))
        for row, core in zip(first, singles, strict=True):
            obs = core.reset(core_seed := seed + row.env_index)
            assert core_seed == seed + row.env_index and _fields(row) == _single(core, obs, 0.0, False, False)
        rows = {r.env_index: r for r in first}
        rng = np.random.default_rng(0)
        auto_resets = 0
        for _ in range(3 * STEPS):
            actions = [
                ActionRow(i, rows[i].episode_id, rows[i].step_id, rng.uniform(-1, 1, 1)) for i in range(n)
            ]
            out, refused = batch.step(actions)
            assert refused == []
            expected = []
            for i, core in enumerate(singles):
                result = core.step(actions[i].action)
                expected.append(
                    (i, _single(core, result.observation, result.reward, result.terminated, result.truncated))
                )
                if core.done:  # a vectorised env's auto reset: unseeded, the random stream goes on
                    obs = core.reset(None)
                    expected.append((i, _single(core, obs, 0.0, False, False)))
                    auto_resets += 1
            assert [(r.env_index, _fields(r)) for r in out] == expected
            rows = {r.env_index: r for r in out}  # the latest row of each environment
        assert auto_resets >= n  # every environment ended an episode and went on
        assert batch.counts["episodes"] == n + auto_resets
    finally:
        batch.close()
        for core in singles:
            core.close()


def test_a_batch_is_checked_row_by_row() -> None:
    batch = SimBatch(ENV, 3, 0, max_episode_steps=STEPS)
    try:
        first = batch.reset_all()
        ok = ActionRow(0, first[0].episode_id, 0, np.zeros(1))
        out, refused = batch.step(
            [
                ok,
                ActionRow(1, first[1].episode_id, 5, np.zeros(1)),  # a step it is not at
                ActionRow(2, first[2].episode_id, 0, np.array([np.nan])),
                ActionRow(0, first[0].episode_id, 0, np.zeros(1)),  # environment 0 again
                ActionRow(7, 1, 0, np.zeros(1)),
            ]
        )
        assert [(r.env_index, r.step_id) for r in out] == [(0, 1)]
        assert [(r.env_index, r.reason) for r in refused] == [
            (1, "stale_ids"), (2, "non_finite"), (0, "duplicate_env"), (7, "bad_env_index"),
        ]  # fmt: skip
        assert all(np.isfinite(r.observation).all() for r in out)
        # The same action again (its result was lost): the same result again, nothing stepped.
        again, refused = batch.step([ok, ActionRow(1, first[1].episode_id, 0, np.zeros(2))])
        assert [_fields(r) for r in again] == [_fields(out[0])] and batch.counts["steps"] == 1
        assert [(r.env_index, r.reason) for r in refused] == [(1, "wrong_length")]
        with pytest.raises(SimError, match="env_index 3 is out of range: this simulator has 3"):
            batch.reset(3)
        with pytest.raises(SimError, match=r"num_envs must be an integer in \[1, 1024\]; got 0"):
            SimBatch(ENV, 0)
    finally:
        batch.close()


def test_a_batch_stepped_on_threads_gives_the_same_rows_as_on_one() -> None:
    """``threads``: each share of the environments on a thread of its own; every row (observations,
    rewards, states, ends and auto resets, refusals, rows given again) is the one thread's, exactly."""
    rng = np.random.default_rng(5)
    batches = [SimBatch(ENV, 7, 11, auto_reset=True, max_episode_steps=STEPS, threads=k) for k in (1, 3)]
    try:
        assert batches[1].threads == 3
        latest = [{r.env_index: r for r in b.reset_all()} for b in batches]
        for t in range(3 * STEPS):
            actions = rng.uniform(-1, 1, (7, 1))
            outcomes = []
            for b, last in zip(batches, latest, strict=True):
                rows = [ActionRow(i, r.episode_id, r.step_id, actions[i]) for i, r in sorted(last.items())]
                if t % 9 == 4:  # one environment's action sent again, one stale, one not finite
                    rows[1] = ActionRow(1, rows[1].episode_id, rows[1].step_id - 1, actions[1])
                    rows[2] = ActionRow(2, rows[2].episode_id + 5, 0, actions[2])
                    rows[3] = ActionRow(3, rows[3].episode_id, rows[3].step_id, np.array([np.nan]))
                out, refused = b.step(rows)
                last.update({r.env_index: r for r in out if r.env_index not in (1, 2, 3) or t % 9 != 4})
                outcomes.append(([(r.env_index, _fields(r)) for r in out], refused))
            assert outcomes[0] == outcomes[1]
        counts = batches[0].counts
        assert counts == batches[1].counts and counts["episodes"] > 7 and counts["republished"] > 0
    finally:
        for b in batches:
            b.close()
    with pytest.raises(SimError, match=r"threads must be an integer in \[1, 64\]; got 0"):
        SimBatch(ENV, 2, 0, threads=0)


def test_batch_messages_round_trip_and_refuse_arrays_that_disagree() -> None:
    batch = SimBatch(ENV, 2, 4)
    try:
        rows = batch.reset_all()
        msg = step_batch(StepResultBatch(), rows, 2, batch.joint_names)
        assert [_fields(r) for r in step_rows(msg)] == [_fields(r) for r in rows]
        msg.position = msg.position[:-1]
        with pytest.raises(BatchError, match=r"position has 5 values; 2 row\(s\) of 3 need 6"):
            step_rows(msg)
        actions = [ActionRow(1, 1, 0, np.array([0.25])), ActionRow(0, 1, 0, np.array([-0.5]))]
        back = action_rows(action_batch(ActionBatch(), actions, 1))
        assert [(a.env_index, a.episode_id, a.step_id, a.action.tolist()) for a in back] == [
            (1, 1, 0, [0.25]), (0, 1, 0, [-0.5]),
        ]  # fmt: skip
        short = action_batch(ActionBatch(), actions, 1)
        short.step_id = [0]
        with pytest.raises(BatchError, match=r"step_id has 1 entries for 2 row\(s\)"):
            action_rows(short)
    finally:
        batch.close()


def _wait_for_batches(client: RosClient, got: list[StepResultBatch], count: int, proc: NodeProcess) -> None:
    client.spin_until(lambda: len(got) >= count, 20.0, f"the batch of vector step {count}", proc)


@pytest.fixture(scope="module")
def batched_node() -> Iterator[tuple[NodeProcess, RosClient]]:
    # On two threads: every row below is compared with a SimBatch on one.
    params = {"env_id": ENV, "num_envs": 3, "seed": 21, "auto_reset": True,
              "max_episode_steps": STEPS, "status_period": 0.1, "threads": 2}  # fmt: skip
    with start_node("sim_node", ns="/b1", params=params) as proc, ros_client("batch_probe") as client:
        yield proc, client
        assert proc.alive(), f"sim_node died:\n{proc.output()}"


@pytest.mark.ros
def test_sim_node_with_num_envs_steps_them_all_in_one_message(
    batched_node: tuple[NodeProcess, RosClient],
) -> None:
    proc, client = batched_node
    node = client.node
    got: list[StepResultBatch] = []
    status: list[dict[str, Any]] = []
    sub = node.create_subscription(StepResultBatch, "/b1/step_batch", got.append, STEP_QOS)
    node.create_subscription(
        String, "/b1/sim_node/status", lambda m: status.append(json.loads(m.data)), STATUS_QOS
    )
    pub = node.create_publisher(ActionBatch, "/b1/action_batch", STEP_QOS)
    reset = node.create_client(Reset, "/b1/reset")
    client.wait_matched(sub, "/b1/step_batch", proc=proc)
    client.wait_matched(pub, "/b1/action_batch", proc=proc)

    # In-process, the same three environments, reset the same way.
    reference = SimBatch(ENV, 3, 21, auto_reset=True, max_episode_steps=STEPS)
    try:
        reference.reset_all()  # as the node did at its start
        latest: dict[int, StepRow] = {}
        for i in range(3):
            response = client.call(reset, Reset.Request(env_index=i, seed=100 + i), proc=proc)
            assert response.success, response.message
            latest[i] = reference.reset(i, 100 + i)
            np.testing.assert_array_equal(np.asarray(response.observation), latest[i].observation)
        bad = client.call(reset, Reset.Request(env_index=3, seed=1), proc=proc)
        assert not bad.success and "env_index 3 is out of range" in bad.message
        # Wait for the three resets' own rows, not for three messages: the batch the node sent at
        # its start may arrive too, and a reset's row left in flight would be taken for a step's.
        resets = {(i, latest[i].episode_id, latest[i].step_id) for i in range(3)}

        def seen() -> set[tuple[int, int, int]]:
            return {(r.env_index, r.episode_id, r.step_id) for m in got for r in step_rows(m)}

        client.spin_until(lambda: resets <= seen(), 20.0, "the three resets' rows", proc)
        got.clear()

        rng = np.random.default_rng(1)
        for t in range(STEPS + 5):
            actions = [
                ActionRow(i, r.episode_id, r.step_id, rng.uniform(-1, 1, 1)) for i, r in latest.items()
            ]
            msg = action_batch(ActionBatch(), actions, 1)
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            _wait_for_batches(client, got, t + 1, proc)
            expected, refused = reference.step(actions)
            assert refused == [] and got[t].num_envs == 3
            assert [(r.env_index, _fields(r)) for r in step_rows(got[t])] == [
                (r.env_index, _fields(r)) for r in expected
            ]
            latest.update({r.env_index: r for r in expected})
        assert len(got) == STEPS + 5  # one message per vector step, auto resets included
        assert any(len(m.env_index) > 3 for m in got)  # an episode ended and the next began in it

        # A malformed batch is refused whole, counted, and nothing is stepped or published.
        malformed = action_batch(
            ActionBatch(), [ActionRow(0, latest[0].episode_id, latest[0].step_id, np.zeros(1))], 1
        )
        malformed.data = [0.0, 0.0]
        pub.publish(malformed)
        client.spin_until(
            lambda: bool(status) and status[-1]["rejected"].get("malformed", 0) >= 1,
            20.0,
            "the refusal",
            proc,
        )
        assert status[-1]["num_envs"] == 3 and len(got) == STEPS + 5
        assert "3 environments on 2 threads" in proc.output()
    finally:
        reference.close()
