"""Bad parameters on the command line of the real node executables (matcher_node, sim_node,
bag_player): each must exit with status 2, in one "cannot start" line that names the parameter or
the problem, and without a Python traceback. A fixed list (each start costs about a second or two).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ros_procs import start_node

pytestmark = pytest.mark.ros

BAG = Path(__file__).resolve().parents[1] / "bags" / "inverted_pendulum_expert"
CHEETAH_BAG = BAG.parent / "half_cheetah_expert"
# The motion reward of a walker learning from the cheetah.
MOTION = ["-p", "preset:=motion", "-p", "alignment:=window", "-p", "learner_robot:=walker2d"]
MOTION += ["-p", "expert_robot:=half_cheetah"]
# A revolute joint with a NaN in its origin, then a fixed tip: parses, but has no finite geometry.
NAN_URDF = (
    '<robot name="nan_bot"><link name="a"/><link name="b"/><link name="c"/>'
    '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="nan 0 0"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    '<joint name="tip" type="fixed"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/></joint>'
    "</robot>"
)

# (executable, ros args ({tmp} is a scratch folder), words the "cannot start" line must contain)
CASES = [
    pytest.param("matcher_node", ["-p", "max_pending:=abc"], ["max_pending"], id="matcher-int-as-string"),
    pytest.param("matcher_node", ["-p", "max_pending:=0"], ["max_pending", "range"], id="matcher-int-range"),
    pytest.param("matcher_node", ["-p", "solver:=magic"], ["solver", "magic"], id="matcher-unknown-solver"),
    pytest.param("matcher_node", ["-p", "w_rot:=true"], ["w_rot", "DOUBLE"], id="matcher-bool-as-double"),
    pytest.param(
        "matcher_node",
        ["-p", "expert_bag:={tmp}/no_such_bag"],
        ["expert_bag", "no_such_bag"],
        id="matcher-missing-bag",
    ),
    pytest.param(
        "matcher_node",
        ["-p", "learner_robot:={tmp}/truncated.urdf"],
        ["truncated.urdf", "malformed XML"],
        id="matcher-truncated-urdf",
    ),
    pytest.param(
        "matcher_node",
        ["-p", "learner_robot:={tmp}/nan.urdf"],
        ["nan.urdf", "origin"],
        id="matcher-nan-origin-urdf",
    ),
    pytest.param("matcher_node", ["-p", "tau:="], ["tau:="], id="matcher-empty-value"),
    pytest.param(
        "matcher_node",
        [*MOTION, "-p", f"expert_bag:={CHEETAH_BAG}"],
        ["learner_dt", "control period"],
        id="matcher-motion-without-learner-dt",
    ),
    pytest.param(
        "matcher_node",
        [*MOTION, "-p", "learner_dt:=0.008"],
        ["expert_bag", "motion"],
        id="matcher-motion-live",
    ),
    pytest.param(
        "matcher_node", [*MOTION, "-p", "combine:=max"], ["combine", "'sum', 'product'"], id="matcher-combine"
    ),
    pytest.param(
        "matcher_node", [*MOTION, "-p", "kernel:=cubic"], ["kernel", "'exp', 'linear'"], id="matcher-kernel"
    ),
    pytest.param(
        "matcher_node",
        ["-p", "expert_start:=1.0"],
        ["expert_start", "needs the motion reward"],
        id="matcher-expert-start-pose-reward",
    ),
    pytest.param(
        "matcher_node",
        [*MOTION, "-p", f"expert_bag:={CHEETAH_BAG}", "-p", "learner_dt:=0.008", "-p", "expert_start:=99.0"],
        ["expert_start 99.0", "past the end of the shortest expert episode"],
        id="matcher-expert-start-past-the-end",
    ),
    pytest.param("sim_node", ["-p", "seed:=abc"], ["seed", "INTEGER"], id="sim-int-as-string"),
    pytest.param(
        "sim_node",
        ["-p", "early_termination:=false"],
        ["InvertedPendulum-v5", "cannot be turned off"],
        id="sim-pendulum-fixed-length",
    ),
    pytest.param(
        "sim_node",
        ["-p", "start_speed:=1.0"],
        ["start_speed", "InvertedPendulum-v5"],
        id="sim-pendulum-start-speed",
    ),
    pytest.param(
        "sim_node",
        ["-p", "contact_forces:=false"],
        ["InvertedPendulum-v5", "no contact forces", "Ant-v5"],
        id="sim-pendulum-contact-forces",
    ),
    pytest.param(
        "sim_node",
        ["-p", "env_id:=Ant-v5", "-p", "mode:=realtime", "-p", "policy:={tmp}/ant27.zip"],
        ["ant27.zip", "27", "105", "contact_forces:=true", "false"],
        id="sim-ant-policy-without-contact-forces",
    ),
    pytest.param("sim_node", ["-p", "mode:=turbo"], ["mode", "turbo"], id="sim-unknown-mode"),
    pytest.param("sim_node", ["-p", "max_episode_steps:=1.5"], ["max_episode_steps"], id="sim-double-as-int"),
    pytest.param("sim_node", ["--bogus"], ["--bogus"], id="sim-unknown-option"),
    pytest.param(
        "sim_node",
        ["-p", "qos_overrides./joint_states.publisher.reliability:=bogus"],
        ["qos_overrides", "reliability", "bogus"],
        id="sim-unknown-qos-override",
    ),
    pytest.param(
        "bag_player", ["-p", f"bag:={BAG}", "-p", "rate:=1000.0"], ["rate", "range"], id="bag-rate-range"
    ),
    pytest.param("bag_player", ["-p", "loop:=maybe"], ["loop", "BOOL"], id="bag-string-as-bool"),
    pytest.param(
        "bag_player", ["-p", "bag:={tmp}/truncated.urdf"], ["truncated.urdf", "not a bag"], id="bag-not-a-bag"
    ),
    pytest.param(
        "bag_player", ["-p", "bag:={bag}", "-p", "pace:=wall"], ["pace", "wall"], id="bag-unknown-pace"
    ),
    pytest.param(
        "bag_player",
        ["-p", "bag:={bag}", "-p", "qos_overrides./expert/joint_states.publisher.depth:=abc"],
        ["qos_overrides", "depth", "INTEGER"],
        id="bag-qos-override-type",
    ),
    pytest.param(
        "learner_node",
        ["-p", "total_timesteps:=abc"],
        ["total_timesteps", "INTEGER"],
        id="learner-int-as-string",
    ),
    pytest.param(
        "learner_node", ["-p", "namespaces:=[]"], ["namespaces", "not set"], id="learner-empty-list"
    ),
    pytest.param("learner_node", ["-p", "gamma:=1.5"], ["gamma", "out of range"], id="learner-float-range"),
    pytest.param(
        "learner_node", ["-p", "step_timeout:=0.0"], ["step_timeout", "> 0"], id="learner-zero-timeout"
    ),
    pytest.param("learner_node", ["-p", "n_steps:=0"], ["n_steps", "out of range"], id="learner-int-range"),
    pytest.param(
        "composed_graph", ["-p", "reward_mode:=magic"], ["reward mode", "magic"], id="composed-unknown-mode"
    ),
    pytest.param(
        "learner_node",
        ["-p", "reward_mode:=gw"],
        ["'gw'", "expert demonstration"],
        id="learner-gw-without-bag",
    ),
    pytest.param(
        "learner_node",
        ["-p", "reward_mode:=gw", "-p", "expert_bag:={bag}", "-p", "gw_solver:=magic"],
        ["gw_solver", "magic"],
        id="learner-gw-unknown-solver",
    ),
]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bad_params")
    (d / "truncated.urdf").write_text('<robot name="r"><link name="a"/><joint name="j" type="fix')
    (d / "nan.urdf").write_text(NAN_URDF)
    import torch
    from stable_baselines3 import PPO

    from c4il_sim.env.core import SimCore

    torch.set_num_threads(1)
    with SimCore("Ant-v5", seed=0, contact_forces=False) as core:  # a policy of 27 numbers
        PPO("MlpPolicy", core.env, n_steps=64, batch_size=32, seed=0, device="cpu").save(d / "ant27")
    return d


@pytest.mark.timeout(90)
@pytest.mark.parametrize(("executable", "ros_args", "words"), CASES)
def test_bad_parameter_exits_2_with_one_line_naming_it(
    scratch: Path, executable: str, ros_args: list[str], words: list[str]
) -> None:
    args = [a.format(tmp=scratch, bag=BAG) for a in ros_args]
    with start_node(executable, *args) as proc:
        code = proc.wait(timeout=60.0)
    output = proc.output()
    assert "Traceback" not in output, output
    assert code == 2, output
    lines = [line for line in output.splitlines() if "cannot start" in line]
    assert len(lines) == 1, output
    missing = [w for w in words if w not in lines[0]]
    assert not missing, f"{missing} not in: {lines[0]}"
