"""LeRobot datasets (v3.0) as demonstrations: a bag written as a dataset reads back as the same
samples, training from either gives the same rewards, a dataset laid out as lerobot's own writer
does (float32 state, names under "motors", no velocities) is read, and what cannot be read is
said."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from c4il_learner import cli
from c4il_sim.demonstrations.demonstration import BagError
from c4il_sim.demonstrations.lerobot_dataset import read_lerobot, write_lerobot
from c4il_sim.demonstrations.reader import read_demonstration

ROOT = Path(__file__).resolve().parents[1]
BAGS = [ROOT / "bags" / "inverted_pendulum_expert", ROOT / "bags" / "half_cheetah_expert"]
TINY = ["--n-steps", "64", "--batch-size", "64", "--n-epochs", "1", "--eval-episodes", "1"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lerobot") / "ip"
    code = cli.main(["export-dataset", str(BAGS[0]), "--lerobot", str(out)])
    assert code == 0
    return out


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name)
def test_a_bag_written_as_a_dataset_reads_back_as_the_same_samples(bag: Path, tmp_path: Path) -> None:
    demo = read_demonstration(bag)
    back = read_demonstration(write_lerobot(demo, tmp_path / "ds"))
    assert back.joint_names == demo.joint_names and len(back.episodes) == len(demo.episodes)
    assert back.info == demo.info and dict(back.custom_data) == dict(demo.custom_data)
    for ours, theirs in zip(demo.episodes, back.episodes, strict=True):
        assert np.array_equal(ours.positions, theirs.positions)  # float64 in, float64 out: exact
        assert ours.velocities is not None and theirs.velocities is not None
        assert np.array_equal(ours.velocities, theirs.velocities)
        assert (ours.index, ours.seed, ours.total_return) == (theirs.index, theirs.seed, theirs.total_return)
        assert (ours.terminated, ours.truncated) == (theirs.terminated, theirs.truncated)
        # LeRobot keeps time as float32 seconds since the episode's start: spacing to a few us
        gaps = np.diff(ours.stamps_ns) - np.diff(theirs.stamps_ns)
        assert np.abs(gaps).max() < 10_000


def test_the_dataset_is_laid_out_as_lerobot_v3(dataset: Path) -> None:
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 25 and info["total_episodes"] == 5
    assert info["features"]["observation.state"] == {
        "dtype": "float64",
        "shape": [2],
        "names": ["slider", "hinge"],
    }
    data = pq.read_table(dataset / "data" / "chunk-000" / "file-000.parquet")
    assert data.num_rows == info["total_frames"] == 5005
    assert data.schema.field("observation.state").type == pa.list_(pa.float64(), 2)
    assert data.column("index").to_pylist() == list(range(5005))
    episodes = pq.read_table(dataset / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["length"] for e in episodes] == [1001] * 5 and episodes[1]["dataset_from_index"] == 1001
    tasks = pq.read_table(dataset / "meta" / "tasks.parquet")
    assert tasks.column("task").to_pylist() == ["InvertedPendulum-v5 expert"]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == [
        "task"
    ]  # lerobot reads tasks by it
    stats = json.loads((dataset / "meta" / "stats.json").read_text())
    assert len(stats["observation.state"]["mean"]) == 2


def _episodes_csv(path: Path) -> list[list[str]]:
    with (path / "episodes.csv").open(newline="") as f:
        return [row[:7] for row in csv.reader(f)]  # every column but the wall time


def test_training_from_the_dataset_gives_the_bags_rewards(dataset: Path, tmp_path: Path) -> None:
    runs = {}
    for name, flag, source in (("bag", "--expert-bag", BAGS[0]), ("dataset", "--expert-dataset", dataset)):
        out = tmp_path / name
        code = cli.main([
            "train", "--env", "InvertedDoublePendulum-v5", "--reward", "combined", flag, str(source),
            "--timesteps", "512", "--seed", "1", "--out", str(out), "--eval-every", "512", "--quiet", *TINY,
        ])  # fmt: skip
        assert code == 0
        runs[name] = _episodes_csv(out)
    assert len(runs["bag"]) > 20 and runs["bag"] == runs["dataset"]


def _foreign(root: Path) -> Path:
    """A dataset as lerobot's own writer lays one out for a robot arm: float32 state, names under
    "motors", variable-length lists, no velocities, two files of data."""
    ds = root / "foreign"
    (ds / "meta").mkdir(parents=True)
    (ds / "data" / "chunk-000").mkdir(parents=True)
    names = ["slider", "hinge"]
    features = {
        "observation.state": {"dtype": "float32", "shape": [2], "names": {"motors": names}},
        "action": {"dtype": "float32", "shape": [1], "names": None},
        **{
            k: {"dtype": "int64", "shape": [1], "names": None}
            for k in ("frame_index", "episode_index", "index")
        },
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    }
    info = {"codebase_version": "v3.0", "fps": 30, "features": features, "total_episodes": 2}
    (ds / "meta" / "info.json").write_text(json.dumps(info))
    rng = np.random.default_rng(0)
    index = 0
    for file, episode in enumerate((0, 1)):
        n = 40 + 10 * episode
        state = rng.normal(size=(n, 2)).astype(np.float32)
        frames = list(range(n))[::-1]  # rows out of order: the reader sorts by frame_index
        table = pa.table({
            "observation.state": pa.array([state[f].tolist() for f in frames], pa.list_(pa.float32())),
            "action": pa.array(rng.normal(size=n).astype(np.float32)),
            "timestamp": pa.array([f / 30 for f in frames], pa.float32()),
            "frame_index": pa.array(frames, pa.int64()),
            "episode_index": pa.array([episode] * n, pa.int64()),
            "index": pa.array([index + f for f in frames], pa.int64()),
        })  # fmt: skip
        pq.write_table(table, ds / "data" / "chunk-000" / f"file-{file:03d}.parquet")
        np.save(root / f"state_{episode}.npy", state)
        index += n
    return ds


def test_a_dataset_lerobot_would_write_is_read(tmp_path: Path) -> None:
    demo = read_demonstration(_foreign(tmp_path))
    assert demo.joint_names == ("slider", "hinge") and [len(e) for e in demo.episodes] == [40, 50]
    for episode in demo.episodes:
        expected = np.load(tmp_path / f"state_{episode.index - 1}.npy").astype(np.float64)
        assert np.array_equal(episode.positions, expected) and episode.velocities is None
    assert demo.info.dt == pytest.approx(1 / 30)
    assert np.all(np.diff(np.concatenate([e.stamps_ns for e in demo.episodes])) > 0)


def test_what_cannot_be_read_is_said(dataset: Path, tmp_path: Path) -> None:
    old = tmp_path / "v21"
    shutil.copytree(dataset, old)
    info = json.loads((old / "meta" / "info.json").read_text())
    (old / "meta" / "info.json").write_text(json.dumps({**info, "codebase_version": "v2.1"}))
    with pytest.raises(BagError, match=r"format v2\.1; this reader takes v3\.0"):
        read_lerobot(old)
    with pytest.raises(BagError, match=r"no feature 'observation\.joints'; it has"):
        read_lerobot(dataset, state_key="observation.joints")
    with pytest.raises(BagError, match="not the given joint names"):
        read_lerobot(dataset, joint_names=["a", "b"])
    cut = tmp_path / "cut"
    shutil.copytree(dataset, cut)
    data = cut / "data" / "chunk-000" / "file-000.parquet"
    data.write_bytes(data.read_bytes()[:5000])  # a truncated file
    with pytest.raises(BagError, match=r"cannot read .*data"):
        read_lerobot(cut)
    # the dataset folder exists: nothing is written over it
    before = sorted(p.name for p in dataset.rglob("*"))
    assert cli.main(["export-dataset", str(BAGS[0]), "--lerobot", str(dataset)]) == 2
    assert sorted(p.name for p in dataset.rglob("*")) == before


def test_train_takes_one_demonstration_and_a_dataset_folder(dataset: Path, tmp_path: Path, capsys) -> None:
    both = [
        "train",
        "--expert-bag",
        str(BAGS[0]),
        "--expert-dataset",
        str(dataset),
        "--out",
        str(tmp_path / "x"),
    ]
    assert cli.main(both) == 2
    assert "give --expert-bag or --expert-dataset, not both" in capsys.readouterr().err
    assert cli.main(["train", "--expert-dataset", str(BAGS[0]), "--out", str(tmp_path / "y")]) == 2
    assert "not a LeRobot dataset (no meta/info.json)" in capsys.readouterr().err


@pytest.mark.ros
def test_matcher_node_takes_its_expert_from_a_dataset(dataset: Path) -> None:
    from ros_procs import start_node, wait_for

    with start_node("matcher_node", params={"expert_dataset": str(dataset)}) as node:
        wait_for(lambda: "alignment time" in node.output(), 60.0, "matcher_node to start", proc=node)
        assert f"expert samples from {dataset}: ip: observation.state, 5 episode(s)" in node.output()
    with start_node(
        "matcher_node", params={"expert_dataset": str(dataset), "expert_bag": str(BAGS[0])}
    ) as node:
        assert node.wait(60) == 2
        assert "give expert_bag or expert_dataset, not both" in node.output()
