"""``c4il export-dataset BAG --lerobot OUT``: a demonstration bag written as a LeRobot dataset
(v3.0, `c4il_sim.demonstrations.lerobot_dataset`)."""

from __future__ import annotations

from typing import Any

from c4il_sim.demonstrations.demonstration import BagError
from c4il_sim.demonstrations.lerobot_dataset import write_lerobot
from c4il_sim.demonstrations.reader import read_demonstration


def configure(parser: Any) -> None:
    parser.add_argument(
        "bag", metavar="BAG", help="the demonstration: a rosbag2 bag (ours or any with JointState)"
    )
    parser.add_argument("--lerobot", required=True, metavar="OUT", help="the dataset folder to write (new)")
    parser.add_argument("--topic", default=None, help="the bag's JointState topic (default: its only one)")
    parser.add_argument("--joint-names", default=None, help="joints to keep, comma-separated, in this order")
    parser.add_argument("--task", default=None, help="the task text (default: '<env_id> expert')")
    parser.add_argument("--robot-type", default=None, help="info.json's robot_type (default: the env id)")


def run(args: Any) -> int:
    names = [n.strip() for n in args.joint_names.split(",")] if args.joint_names else None
    try:
        demo = read_demonstration(args.bag, topic=args.topic, joint_names=names)
        out = write_lerobot(demo, args.lerobot, task=args.task, robot_type=args.robot_type)
    except BagError as exc:
        print(f"c4il export-dataset: {exc}", flush=True)
        return 2
    print(
        f"[export-dataset] {demo.summary()}\n[export-dataset] wrote {out} (LeRobot v3.0: "
        f"{len(demo.episodes)} episodes, {demo.n_samples} frames)",
        flush=True,
    )
    return 0
