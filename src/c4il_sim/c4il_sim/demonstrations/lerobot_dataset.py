"""LeRobot datasets (format v3.0) as demonstrations, and demonstrations as LeRobot datasets.

The robot-learning field shares demonstrations as LeRobot datasets. ``read_lerobot`` reads one
into the same `Demonstration` a bag gives, so that everything that takes a demonstration (``c4il
train --expert-dataset``, ``matcher_node -p expert_dataset:=``, bag_player) takes a dataset too;
``write_lerobot`` writes ours as one (``c4il export-dataset BAG --lerobot OUT``).

The lerobot package itself cannot be used here: it pins torch 2.10 with CUDA wheels and would
replace the project's torch 2.13 CPU build (``pip install --dry-run lerobot==0.4.4`` lists
torch-2.10.0 and 17 nvidia packages). So the format is read and written with pyarrow, as lerobot
lays it out (its ``datasets/utils.py``):

- ``meta/info.json``: ``codebase_version`` ``v3.0``, ``fps``, ``features`` (each with ``dtype``,
  ``shape`` and ``names``), ``data_path`` (``data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet``),
  totals and ``splits``;
- ``data/chunk-000/file-000.parquet``: a row per frame: the features, ``timestamp`` (s since the
  episode's start, float32), ``frame_index``, ``episode_index`` (from 0), ``index``, ``task_index``;
- ``meta/episodes/chunk-000/file-000.parquet``: a row per episode (length, where its frames are);
- ``meta/tasks.parquet`` (the task texts, the pandas index lerobot reads them by) and
  ``meta/stats.json``.

Joint positions are ``observation.state`` (its ``names`` are the joint names) and velocities
``observation.velocity``, float64. What LeRobot has no place for (the bag's provenance, each
episode's seed and return) goes to ``meta/c4il.json``, which lerobot ignores.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from c4il_sim.demonstrations.demonstration import BagError, Demonstration, Episode, RecordingInfo

__all__ = ["is_lerobot_dataset", "read_lerobot", "write_lerobot"]

STATE = "observation.state"
VELOCITY = "observation.velocity"
EFFORT = "observation.effort"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
OURS_PATH = "meta/c4il.json"
_FRAME_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def is_lerobot_dataset(path: str | Path) -> bool:
    """True for a folder with ``meta/info.json`` (a LeRobot dataset of any version)."""
    return (Path(path) / "meta" / "info.json").is_file()


def _names(feature: dict[str, Any]) -> list[str] | None:
    names = feature.get("names")
    if isinstance(names, dict):  # {"motors": [...]}: lerobot's older robots
        names = next(iter(names.values()), None) if len(names) == 1 else None
    return [str(n) for n in names] if isinstance(names, list) else None


def read_lerobot(
    path: str | Path, joint_names: Sequence[str] | None = None, state_key: str = STATE
) -> Demonstration:
    """A LeRobot dataset (v3.x) as a `Demonstration`: an episode per ``episode_index``, positions
    from ``state_key``, velocities from ``observation.velocity`` when it has them.

    :param joint_names: the names of ``state_key``'s components, for a dataset whose feature
        names none (or to check them: they must then agree).
    :raises BagError: not a v3 dataset, no such feature, no names, a frame with non-finite values,
        a file missing or unreadable.
    """
    import pyarrow.parquet as pq

    root = Path(path)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise BagError(f"{root} is not a LeRobot dataset: no meta/info.json")
    try:
        info = json.loads(info_path.read_text())
    except (OSError, ValueError) as exc:
        raise BagError(f"cannot read {info_path}: {exc}") from exc
    version = str(info.get("codebase_version", ""))
    if not version.startswith("v3"):
        raise BagError(
            f"{root} is a LeRobot dataset of format {version or 'unknown'}; this reader takes v3.0 "
            "(convert it with lerobot's convert_dataset_v21_to_v30)"
        )
    features = info.get("features", {})
    if state_key not in features:
        raise BagError(f"{root} has no feature {state_key!r}; it has {', '.join(sorted(features))}")
    names = _names(features[state_key])
    if joint_names is not None:
        if names is not None and list(joint_names) != names:
            raise BagError(f"{state_key} names {names}, not the given joint names {list(joint_names)}")
        names = list(joint_names)
    if names is None:
        raise BagError(f"{root}: {state_key} names no joints; give them (joint names, in its order)")
    files = sorted((root / "data").rglob("*.parquet"))
    if not files:
        raise BagError(f"{root} has no data files (data/**/*.parquet)")
    try:
        tables = [pq.read_table(f) for f in files]
    except Exception as exc:  # pyarrow's errors for a truncated or foreign file
        raise BagError(f"cannot read {root}'s data: {type(exc).__name__}: {exc}") from exc
    columns: dict[str, list[np.ndarray]] = {}
    for table in tables:
        for key in (state_key, VELOCITY, EFFORT, *_FRAME_COLUMNS):
            if key in table.column_names:
                values = table.column(key).to_pylist()
                columns.setdefault(key, []).append(np.asarray(values))
    for needed in (state_key, "episode_index", "frame_index"):
        if needed not in columns:
            raise BagError(f"{root}'s data has no column {needed!r}")
    joined = {k: np.concatenate(v) for k, v in columns.items()}
    positions = np.asarray(joined[state_key], dtype=np.float64).reshape(len(joined["episode_index"]), -1)
    if positions.shape[1] != len(names):
        raise BagError(f"{state_key} has {positions.shape[1]} values per frame, {len(names)} names")
    if not np.isfinite(positions).all():
        raise BagError(f"{root}: {state_key} holds values that are not finite")
    fps = float(info.get("fps", 0) or 0)
    ours: dict[str, Any] = {}
    if (root / OURS_PATH).is_file():
        ours = json.loads((root / OURS_PATH).read_text())
    extras = {int(k): v for k, v in ours.get("episodes", {}).items()}
    episodes, start_ns = [], 0
    for index in sorted(set(joined["episode_index"].tolist())):
        rows = np.flatnonzero(joined["episode_index"] == index)
        rows = rows[np.argsort(joined["frame_index"][rows], kind="stable")]
        if "timestamp" in joined:
            stamps = np.rint(joined["timestamp"][rows].astype(np.float64) * 1e9).astype(np.int64)
        else:
            stamps = np.rint(np.arange(len(rows)) / fps * 1e9).astype(np.int64)
        extra = extras.get(int(index), {})

        def field_of(key: str, rows: np.ndarray = rows) -> np.ndarray | None:
            if key not in joined:
                return None
            return np.asarray(joined[key][rows].tolist(), dtype=np.float64).reshape(len(rows), -1)

        episodes.append(
            Episode(
                index=int(index) + 1,
                positions=positions[rows],
                velocities=field_of(VELOCITY),
                efforts=field_of(EFFORT),
                stamps_ns=stamps + start_ns,
                seed=extra.get("seed"),
                total_return=extra.get("return"),
                terminated=extra.get("terminated"),
                truncated=extra.get("truncated"),
            )
        )
        start_ns = int(episodes[-1].stamps_ns[-1]) + (round(1e9 / fps) if fps > 0 else 1)
    custom = {str(k): str(v) for k, v in ours.get("custom_data", {}).items()}
    info_record = RecordingInfo.from_custom_data(custom)
    if info_record.dt is None and fps > 0:
        info_record = RecordingInfo(**{**info_record.__dict__, "dt": 1.0 / fps})
    return Demonstration(
        path=root,
        topic=state_key,
        joint_names=tuple(names),
        episodes=tuple(episodes),
        info=info_record,
        custom_data=custom,
        episode_source="metadata",
    )


def _stats(values: np.ndarray) -> dict[str, list[float]]:
    return {
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
        "mean": values.mean(axis=0).tolist(),
        "std": values.std(axis=0).tolist(),
        "count": [int(values.shape[0])],
    }


def write_lerobot(
    demo: Demonstration, out: str | Path, *, task: str | None = None, robot_type: str | None = None
) -> Path:
    """Write ``demo`` as a LeRobot v3.0 dataset at ``out`` (a new folder; written beside it, then
    renamed, so that a failure leaves nothing half-written)."""
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    if out.exists():
        raise BagError(f"{out} exists; choose a new folder for the dataset")
    n = len(demo.joint_names)
    dt = demo.info.dt
    if dt is None:
        gaps = np.diff(demo.episodes[0].stamps_ns)
        dt = float(np.median(gaps)) * 1e-9 if gaps.size else 0.05
    fps = 1.0 / dt
    with_velocity = all(e.velocities is not None for e in demo.episodes)
    task = task or (f"{demo.info.env_id} expert" if demo.info.env_id else "demonstration")
    partial = out.with_name(out.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    (partial / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    (partial / "data" / "chunk-000").mkdir(parents=True)
    try:
        vector = pa.list_(pa.float64(), n)
        frames: dict[str, list[Any]] = {k: [] for k in (STATE, VELOCITY, *_FRAME_COLUMNS)}
        episode_rows: dict[str, list[Any]] = {k: [] for k in (
            "episode_index", "tasks", "length", "data/chunk_index", "data/file_index",
            "dataset_from_index", "dataset_to_index", "meta/episodes/chunk_index", "meta/episodes/file_index",
        )}  # fmt: skip
        extras: dict[str, dict[str, Any]] = {}
        index = 0
        for k, episode in enumerate(demo.episodes):
            length = len(episode)
            since = (episode.stamps_ns - episode.stamps_ns[0]).astype(np.float64) * 1e-9
            frames[STATE] += episode.positions.tolist()
            if with_velocity:
                assert episode.velocities is not None
                frames[VELOCITY] += episode.velocities.tolist()
            frames["timestamp"] += since.tolist()
            frames["frame_index"] += list(range(length))
            frames["episode_index"] += [k] * length
            frames["index"] += list(range(index, index + length))
            frames["task_index"] += [0] * length
            for key, value in (("episode_index", k), ("tasks", [task]), ("length", length),
                               ("data/chunk_index", 0), ("data/file_index", 0), ("dataset_from_index", index),
                               ("dataset_to_index", index + length), ("meta/episodes/chunk_index", 0),
                               ("meta/episodes/file_index", 0)):  # fmt: skip
                episode_rows[key].append(value)
            extras[str(k)] = {
                "seed": episode.seed, "return": episode.total_return,
                "terminated": episode.terminated, "truncated": episode.truncated,
                "bag_episode": episode.index,
            }  # fmt: skip
            index += length
        data = {
            STATE: pa.array(frames[STATE], type=vector),
            "timestamp": pa.array(frames["timestamp"], type=pa.float32()),
            **{k: pa.array(frames[k], type=pa.int64()) for k in _FRAME_COLUMNS[1:]},
        }
        if with_velocity:
            data[VELOCITY] = pa.array(frames[VELOCITY], type=vector)
        pq.write_table(pa.table(data), partial / DATA_PATH.format(chunk_index=0, file_index=0))
        pq.write_table(pa.table(episode_rows), partial / EPISODES_PATH)
        pandas_meta = {
            "index_columns": ["task"], "column_indexes": [],
            "columns": [
                {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                 "numpy_type": "int64", "metadata": None},
                {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                 "metadata": None},
            ],
            "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0",
        }  # fmt: skip
        tasks = pa.table({"task_index": pa.array([0], pa.int64()), "task": pa.array([task])})
        pq.write_table(
            tasks.replace_schema_metadata({"pandas": json.dumps(pandas_meta)}), partial / TASKS_PATH
        )

        joint_vector = {"dtype": "float64", "shape": [n], "names": list(demo.joint_names)}
        features: dict[str, Any] = {STATE: dict(joint_vector)}
        if with_velocity:
            features[VELOCITY] = dict(joint_vector)
        features.update({
            "timestamp": {"dtype": "float32", "shape": [1], "names": None},
            **{k: {"dtype": "int64", "shape": [1], "names": None} for k in _FRAME_COLUMNS[1:]},
        })  # fmt: skip
        info = {
            "codebase_version": "v3.0", "robot_type": robot_type or demo.info.env_id or "unknown",
            "total_episodes": len(demo.episodes), "total_frames": index, "total_tasks": 1,
            "chunks_size": 1000, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
            "fps": round(fps) if math.isclose(fps, round(fps), abs_tol=1e-9) else fps,
            "splits": {"train": f"0:{len(demo.episodes)}"}, "data_path": DATA_PATH, "video_path": None,
            "features": features,
        }  # fmt: skip
        (partial / "meta" / "info.json").write_text(json.dumps(info, indent=4))
        stats = {STATE: _stats(np.asarray(frames[STATE]))}
        if with_velocity:
            stats[VELOCITY] = _stats(np.asarray(frames[VELOCITY]))
        (partial / "meta" / "stats.json").write_text(json.dumps(stats, indent=4))
        ours = {"source": demo.path.name, "topic": demo.topic, "custom_data": dict(demo.custom_data),
                "episodes": extras}  # fmt: skip
        (partial / OURS_PATH).write_text(json.dumps(ours, indent=2))
        partial.rename(out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return out
