"""One alignment for both training paths: the same actions driven through `c4il train`'s
environment (in process) and through the node graph give the same r_corr at every step.

In process: `c4il_learner.training.sim_env.make_env_factory`, exactly what ``c4il train`` trains on. Through
the graph: a real lock-step ``sim_node`` and ``matcher_node`` (reading the demonstration itself, or
fed by ``bag_player``), stepped by `RosVecEnv` as ``learner_node`` steps them. Random actions make
episodes short, so the run crosses many episodes and cycles through every expert episode.
"""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pytest

from c4il_learner.ros.ros_env import RosVecEnv
from c4il_learner.ros.sim_link import LinkConfig
from c4il_learner.training.config import TrainConfig
from c4il_learner.training.rewards import INFO_R_CORR, RewardMix
from c4il_learner.training.sim_env import make_env_factory
from ros_procs import ros_client, start_node

pytestmark = [pytest.mark.ros, pytest.mark.slow]

IDP = "InvertedDoublePendulum-v5"
BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
STEPS = 160
SEED = 5


@pytest.mark.timeout(240)
@pytest.mark.parametrize(
    ("alignment", "source", "auto_reset"),
    [
        ("time", "matcher", False),
        ("nearest", "matcher", False),
        ("time", "bag_player", False),
        ("time", "matcher", True),
    ],
)
def test_the_same_actions_get_the_same_correspondence_reward_on_both_paths(
    alignment: str, source: str, auto_reset: bool
) -> None:
    """``auto_reset``: the simulator starts each next episode itself, as a vectorised env does."""
    ns = f"/t_align_{alignment}_{source}_{int(auto_reset)}"
    reward_topic = f"{ns}/correspondence/reward"
    expert_topic = f"{ns}/expert/joint_states"
    matcher = {
        "alignment": alignment,
        "learner_topic": f"{ns}/joint_states",
        "learner_step_topic": f"{ns}/step_result",
        "reward_topic": reward_topic,
        "matching_topic": f"{ns}/correspondence/matching",
        "expert_topic": expert_topic,
    }
    if source == "matcher":
        matcher["expert_bag"] = str(BAG)
    player = {"bag": str(BAG), "mode": "lockstep", "step_result_topic": f"{ns}/step_result"}
    player |= {"topic": expert_topic, "info_topic": f"{ns}/expert/info"}

    config = TrainConfig(reward_mode="correspondence", expert_bag=str(BAG), alignment=alignment, seed=SEED)
    local = make_env_factory(config)()
    local.seed(SEED)
    local.reset()

    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.0, 1.0, size=(STEPS, 1, 1))
    with ExitStack() as stack:
        # The simulator's own seed differs: the learner's seeded reset is what both paths share.
        sim = stack.enter_context(
            start_node(
                "sim_node",
                ns=ns,
                params={"env_id": IDP, "mode": "lockstep", "seed": 99, "auto_reset": auto_reset},
            )
        )
        match = stack.enter_context(start_node("matcher_node", params=matcher))
        if source == "bag_player":
            stack.enter_context(start_node("bag_player", params=player))
        client = stack.enter_context(ros_client(f"t_align{ns.replace('/', '_')}"))
        link = LinkConfig(
            namespace=ns, reward_topic=reward_topic, service_timeout=30.0, auto_reset=auto_reset
        )
        graph = RosVecEnv(
            client.node, IDP, RewardMix("correspondence"), [link], seed=SEED, executor=client.executor
        )
        graph.reset()
        in_process, through_graph, ends = [], [], 0
        for action in actions:
            _, _, done_local, info_local = local.step(action)
            _, _, done_graph, info_graph = graph.step(action)
            in_process.append(info_local[0][INFO_R_CORR])
            through_graph.append(info_graph[0][INFO_R_CORR])
            assert bool(done_local[0]) == bool(done_graph[0]), (
                f"episode ends differ at step {len(in_process)}"
            )
            ends += int(done_local[0])
        assert sim.alive() and match.alive()
    local.close()
    # Exactly equal: the same alignment core picks the same expert sample, and the same call
    # computes the reward from float64 positions that DDS carries unchanged.
    differing = [i for i, (a, b) in enumerate(zip(in_process, through_graph, strict=True)) if a != b]
    assert not differing, (
        f"{len(differing)} of {STEPS} steps differ, first at step {differing[0]}: "
        f"{in_process[differing[0]]} in process vs {through_graph[differing[0]]} through the graph"
    )
    assert ends >= 6, "the run should span more episodes than the demonstration has (5)"
    assert np.ptp(in_process) > 1e-3  # the rewards do move


WALKER = "Walker2d-v5"
CHEETAH_BAG = BAG.parent / "half_cheetah_expert"


@pytest.mark.timeout(240)
@pytest.mark.parametrize(
    ("combine", "kernel", "start_speed", "expert_start"),
    [
        ("sum", "exp", 0.0, 0.0),
        ("product", "exp", 0.0, 0.0),
        ("product", "exp", 1.5, 0.0),
        ("sum", "linear", 0.0, 2.5),
    ],
)
def test_the_motion_reward_is_the_same_on_both_paths(
    combine: str, kernel: str, start_speed: float, expert_start: float
) -> None:
    """The motion reward (HalfCheetah expert, Walker2d learner, window alignment), its terms
    combined either way: the matcher node reads velocities from the simulator's joint states and
    resamples the demonstration onto the learner's clock (learner_dt), as `c4il train` does in
    process. With a start speed, both simulators draw the same one at every reset; with an expert
    start, both align step 0 that far into each expert episode."""
    case = f"{combine}_{kernel}_{int(start_speed * 10)}_{int(expert_start * 10)}"
    ns = f"/t_align_motion_{case}"
    reward_topic = f"{ns}/correspondence/reward"
    matcher = {
        "preset": "motion",
        "combine": combine,
        "kernel": kernel,
        "alignment": "window",
        "expert_start": expert_start,
        "learner_dt": 0.008,
        "learner_robot": "walker2d",
        "expert_robot": "half_cheetah",
        "expert_bag": str(CHEETAH_BAG),
        "learner_topic": f"{ns}/joint_states",
        "learner_step_topic": f"{ns}/step_result",
        "reward_topic": reward_topic,
        "matching_topic": f"{ns}/correspondence/matching",
    }
    config = TrainConfig(
        env_id=WALKER,
        reward_mode="correspondence",
        expert_bag=str(CHEETAH_BAG),
        expert_robot="half_cheetah",
        learner_robot="walker2d",
        preset="motion",
        match_overrides={"combine": combine, "kernel": kernel},
        alignment="window",
        start_speed=start_speed,
        expert_start=expert_start,
        seed=SEED,
    )
    local = make_env_factory(config)()
    local.seed(SEED)
    local.reset()
    actions = np.random.default_rng(4).uniform(-1.0, 1.0, size=(STEPS, 1, 6))
    with ExitStack() as stack:
        sim = stack.enter_context(
            start_node(
                "sim_node",
                ns=ns,
                params={"env_id": WALKER, "mode": "lockstep", "seed": 99, "start_speed": start_speed},
            )
        )
        match = stack.enter_context(start_node("matcher_node", params=matcher))
        client = stack.enter_context(ros_client(f"t_align_motion_{case}"))
        link = LinkConfig(namespace=ns, reward_topic=reward_topic, service_timeout=30.0)
        graph = RosVecEnv(
            client.node, WALKER, RewardMix("correspondence"), [link], seed=SEED, executor=client.executor
        )
        graph.reset()
        in_process, through_graph, samples, ends = [], [], [], 0
        for action in actions:
            _, _, done_local, info_local = local.step(action)
            _, _, done_graph, info_graph = graph.step(action)
            in_process.append(info_local[0][INFO_R_CORR])
            through_graph.append(info_graph[0][INFO_R_CORR])
            samples.append(info_local[0]["expert_sample"])
            assert bool(done_local[0]) == bool(done_graph[0]), (
                f"episode ends differ at step {len(in_process)}"
            )
            ends += int(done_local[0])
        assert sim.alive() and match.alive()
    scorer = local.envs[0].scorer
    local.close()
    # Every step is scored at or after the expert start, less the window.
    assert scorer.start == round(expert_start / (scorer.expert.ratio * scorer.expert.expert_dt))
    assert min(samples) >= scorer.start - scorer.window
    differing = [i for i, (a, b) in enumerate(zip(in_process, through_graph, strict=True)) if a != b]
    assert not differing, (
        f"{len(differing)} of {STEPS} steps differ, first at step {differing[0]}: "
        f"{in_process[differing[0]]} in process vs {through_graph[differing[0]]} through the graph"
    )
    assert ends >= 2, "random actions should topple the walker more than once"
    assert np.ptp(in_process) > 1e-3
