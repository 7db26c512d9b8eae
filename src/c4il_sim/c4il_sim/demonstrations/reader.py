"""Read a demonstration (`read_demonstration`) from a bag we wrote or any rosbag2 bag with
JointState: refuse what is not a complete bag, choose the topic and the joints, leave out and say
what is unusable, and split the messages into episodes (metadata, else frame ids, else one).
"""

from __future__ import annotations

import contextlib
import itertools
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader

from c4il_sim.conventions import parse_episode_tag
from c4il_sim.demonstrations.demonstration import (
    JOINT_STATE_TYPE,
    PARTIAL_MARKER,
    PARTIAL_SUFFIX,
    BagError,
    Demonstration,
    Episode,
    EpisodeSource,
    RecordingInfo,
)
from c4il_sim.demonstrations.rosbag2_storage import TYPESTORE


def _check_readable(path: Path) -> None:
    """Refuse what is not a complete bag, before rosbags sees it, with a useful reason."""
    if not path.exists():
        raise BagError(f"no bag at {path}: the path does not exist")
    # The temporary folder itself, the bag folder in it, or the storage file in that.
    candidates = (path, path.parent, path.parent.parent)
    if any(p.name.endswith(PARTIAL_SUFFIX) and (p / PARTIAL_MARKER).exists() for p in candidates):
        raise BagError(
            f"{path} is a half-written recording (its recorder was interrupted or is still running); "
            "it is never a complete bag: record again"
        )
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
        hint = (
            f"; it holds {storage}: an interrupted recording (for a `ros2 bag record` bag, run "
            "`ros2 bag reindex` or pass the storage file itself)"
            if storage
            else ""
        )
        raise BagError(f"{path} is not a complete rosbag2 bag: metadata.yaml is missing{hint}")
    if path.is_file() and path.suffix not in (".mcap", ".db3"):
        raise BagError(f"{path} is not a bag: expected a bag folder, a .mcap or a .db3 file")


def _fail(path: Path, err: BaseException) -> BagError:
    return BagError(f"cannot read bag {path}: it is truncated or corrupt ({type(err).__name__}: {err})")


def _raw_messages(path: Path, topic: str | None) -> tuple[str, dict[str, str], list[Any], list[int]]:
    """Open the bag, choose the JointState topic, deserialize its messages in bag order; with the
    bag's timestamp (receive time) of each."""
    try:
        reader = Reader(path)
        reader.open()
    except BagError:
        raise
    except Exception as err:  # rosbags, sqlite3, yaml and OS errors all mean: not readable
        raise _fail(path, err) from err
    try:
        custom = dict(reader.storage.metadata.custom or {})
        topics = {c.topic: c.msgtype for c in reader.connections}
        joint_topics = sorted(t for t, kind in topics.items() if kind == JOINT_STATE_TYPE)
        if topic is not None:
            if topics.get(topic) != JOINT_STATE_TYPE:
                found = f"of type {topics[topic]}" if topic in topics else "not in the bag"
                raise BagError(
                    f"topic {topic!r} of {path} is {found}; its {JOINT_STATE_TYPE} topics: {joint_topics}"
                )
            chosen = topic
        elif not joint_topics:
            raise BagError(
                f"{path} has no {JOINT_STATE_TYPE} topic; its topics: "
                + (", ".join(f"{t} ({k})" for t, k in sorted(topics.items())) or "none")
            )
        elif custom.get("c4il.topic") in joint_topics:
            chosen = custom["c4il.topic"]
        elif len(joint_topics) == 1:
            chosen = joint_topics[0]
        else:
            raise BagError(
                f"{path} has several {JOINT_STATE_TYPE} topics {joint_topics}; choose one "
                "(bag_player -p bag_topic:=..., c4il train / experiment --expert-topic ...)"
            )
        connections = [c for c in reader.connections if c.topic == chosen]
        messages = []
        log_times = []
        for i, (_conn, t, data) in enumerate(reader.messages(connections=connections)):
            try:
                messages.append(TYPESTORE.deserialize_cdr(bytes(data), JOINT_STATE_TYPE))
            except Exception as err:
                raise BagError(f"message {i} on {chosen} of {path} is not a valid JointState: {err}") from err
            log_times.append(int(t))
        return chosen, custom, messages, log_times
    except BagError:
        raise
    except Exception as err:
        raise _fail(path, err) from err
    finally:
        # Closing a corrupt bag may fail too; the first error is the one to see.
        with contextlib.suppress(Exception):
            reader.close()


def _column_orders(
    messages: Sequence[Any], joint_names: Sequence[str] | None, path: Path, topic: str
) -> tuple[tuple[str, ...], list[NDArray[np.int64] | None], list[int], list[str]]:
    """Which columns of each message give the joints, in the demonstration's order.

    Returns (joint names, per kept message the column order (None: as they are), the kept
    messages' indices, notes on what was left out).

    :param joint_names: the joints to take; None: every joint of the first message. Given, a
        message with these joints and others has the others ignored, one without all of them is
        left out (and counted), and messages that carry no names at all (some drivers publish
        JointState with an empty ``name``) are read as these joints in this order.
    """
    if joint_names is not None:
        names = tuple(joint_names)
        if not names or len(set(names)) != len(names):
            raise BagError(f"joint_names must be non-empty and unique; got {list(names)}")
    else:
        names = tuple(messages[0].name)
        if not names:
            raise BagError(
                f"the messages on {topic} of {path} carry no joint names (an empty name field); "
                "say which joints their positions are: joint_names (bag_player -p "
                'joint_names:="[a, b]", c4il train / experiment --expert-joint-names a,b)'
            )
        if len(set(names)) != len(names):
            raise BagError(f"the first message on {topic} of {path} repeats joint names: {list(names)}")
    orders: list[NDArray[np.int64] | None] = []
    kept: list[int] = []
    lacking = 0
    for i, m in enumerate(messages):
        got = tuple(m.name)
        if got == names:
            order = None
        elif not got and joint_names is not None:
            if len(m.position) != len(names):
                raise BagError(
                    f"message {i} on {topic} of {path} has no names and {len(m.position)} positions; "
                    f"joint_names gives {len(names)} joints"
                )
            order = None
        else:
            index = {name: j for j, name in enumerate(got)}
            if joint_names is None and (set(got) != set(names) or len(got) != len(names)):
                raise BagError(
                    f"joint names change inside {topic} of {path}: first {list(names)}, in message {i} "
                    f"{list(got)}; choose the joints to read with joint_names"
                )
            if any(name not in index for name in names):
                lacking += 1
                continue
            order = np.array([index[name] for name in names], dtype=np.int64)
        if len(m.position) != len(got or names):
            raise BagError(
                f"message {i} on {topic} of {path} has {len(m.position)} positions for {len(got)} names"
            )
        orders.append(order)
        kept.append(i)
    notes = [f"{lacking} message(s) without all of {list(names)} left out"] if lacking else []
    if not kept:
        raise BagError(f"no message on {topic} of {path} carries all of the joints {list(names)}")
    return names, orders, kept, notes


def _field(
    messages: Sequence[Any], orders: Sequence[NDArray[np.int64] | None], n: int, attr: str
) -> tuple[NDArray[np.float64] | None, str | None]:
    """Stack one field of the kept messages into (N, n) in joint order; None (and why) when a
    message lacks it or it is not finite (velocity and effort are optional in JointState)."""
    out = np.empty((len(messages), n), dtype=np.float64)
    for i, (m, order) in enumerate(zip(messages, orders, strict=True)):
        values = np.asarray(getattr(m, attr), dtype=np.float64)
        short = values.shape[0] != n if order is None else values.shape[0] <= int(order.max())
        if short:
            empty = all(len(getattr(x, attr)) == 0 for x in messages)
            return None, None if empty else f"{attr} left out: message {i} has {values.shape[0]} values"
        out[i] = values if order is None else values[order]
    bad = ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        return None, f"{attr} left out: not finite in {int(bad.sum())} message(s)"
    return out, None


def _episode_slices(
    custom: Mapping[str, str], tags: Sequence[str], count: int
) -> tuple[EpisodeSource, list[tuple[int, int, dict[str, Any]]]]:
    """Episode boundaries as (first, length, extra) from metadata, else frame-id tags, else one."""
    raw = custom.get("c4il.episodes")
    if raw is not None:
        try:
            entries = json.loads(raw)
            slices = [(int(e["first"]), int(e["length"]), e) for e in entries]
            if slices and slices[0][0] == 0 and all(length > 0 for _f, length, _e in slices):
                contiguous = all(a[0] + a[1] == b[0] for a, b in itertools.pairwise(slices))
                if contiguous and slices[-1][0] + slices[-1][1] == count:
                    return "metadata", slices
        except (ValueError, TypeError, KeyError):
            pass  # unusable metadata: fall back to the tags, which every message carries
    parsed = [parse_episode_tag(t) for t in tags]
    if parsed and all(p is not None for p in parsed):
        numbers = [p[0] for p in parsed if p is not None]
        slices = []
        start = 0
        for i in range(1, count + 1):
            # A new episode wherever the number changes (a replay that loops repeats numbers).
            if i == count or numbers[i] != numbers[start]:
                slices.append((start, i - start, {"index": numbers[start]}))
                start = i
        return "frame_id", slices
    return "single", [(0, count, {"index": 1})]


def read_demonstration(
    path: Path | str, topic: str | None = None, joint_names: Sequence[str] | None = None
) -> Demonstration:
    """Read a demonstration: a bag we wrote, or any rosbag2 bag (sqlite3 or MCAP) with JointState,
    or a LeRobot dataset folder (v3.0, `c4il_sim.demonstrations.lerobot_dataset`).

    :param path: a bag folder (with metadata.yaml), or a bare ``.mcap`` / ``.db3`` file.
    :param topic: the JointState topic to read. None: the one our metadata names, else the only
        JointState topic; with several and none chosen, a BagError lists them.
    :param joint_names: the joints to read, in this order (others are ignored); needed for
        messages without names. None: those of the first message.
    :raises BagError: missing path, half-written or interrupted recording, truncated or corrupt
        bag, no (or no such) JointState topic, no messages, no usable positions. Messages with
        non-finite positions or without the chosen joints are left out and said in ``notes``.
    """
    path = Path(path)
    from c4il_sim.demonstrations.lerobot_dataset import STATE, is_lerobot_dataset, read_lerobot

    if is_lerobot_dataset(path):  # a LeRobot dataset folder: ``topic`` names its state feature
        return read_lerobot(path, joint_names, state_key=topic or STATE)
    _check_readable(path)
    chosen, custom, messages, log_times = _raw_messages(path, topic)
    if not messages:
        raise BagError(f"topic {chosen} of {path} has no messages")
    names, orders, kept, notes = _column_orders(messages, joint_names, path, chosen)
    n = len(names)
    positions = np.empty((len(kept), n), dtype=np.float64)
    for row, (i, order) in enumerate(zip(kept, orders, strict=True)):
        values = np.asarray(messages[i].position, dtype=np.float64)
        positions[row] = values if order is None else values[order]
    finite = np.all(np.isfinite(positions), axis=1)
    if not finite.all():
        notes.append(f"{int((~finite).sum())} message(s) with non-finite positions left out")
        if not finite.any():
            raise BagError(f"no message on {chosen} of {path} has finite positions")
        positions = positions[finite]
        kept = [i for i, ok in zip(kept, finite, strict=True) if ok]
        orders = [o for o, ok in zip(orders, finite, strict=True) if ok]
    chosen_msgs = [messages[i] for i in kept]
    velocities, why_v = _field(chosen_msgs, orders, n, "velocity")
    efforts, why_e = _field(chosen_msgs, orders, n, "effort")
    notes += [why for why in (why_v, why_e) if why]
    stamps = np.array(
        [int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec) for m in chosen_msgs],
        dtype=np.int64,
    )
    received = np.array([log_times[i] for i in kept], dtype=np.int64)
    # Episode boundaries from our metadata count every message; they hold only when none was left out.
    usable_custom = custom if len(kept) == len(messages) else {}
    source, slices = _episode_slices(
        usable_custom, [str(m.header.frame_id) for m in chosen_msgs], len(chosen_msgs)
    )
    episodes: list[Episode] = []
    for first, length, extra in slices:
        part = slice(first, first + length)
        ret = extra.get("return")
        episodes.append(
            Episode(
                index=int(extra.get("index", len(episodes) + 1)),
                positions=positions[part],
                velocities=None if velocities is None else velocities[part],
                efforts=None if efforts is None else efforts[part],
                stamps_ns=stamps[part],
                seed=extra["seed"] if isinstance(extra.get("seed"), int) else None,
                total_return=float(ret) if isinstance(ret, int | float) else None,
                terminated=extra.get("terminated") if isinstance(extra.get("terminated"), bool) else None,
                truncated=extra.get("truncated") if isinstance(extra.get("truncated"), bool) else None,
                log_times_ns=received[part],
            )
        )
    return Demonstration(
        path=path,
        topic=chosen,
        joint_names=names,
        episodes=tuple(episodes),
        info=RecordingInfo.from_custom_data(custom),
        custom_data=custom,
        episode_source=source,
        notes=tuple(notes),
    )
