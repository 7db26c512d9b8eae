"""Just enough of an MCAP reader to compare what two writers put into a file: the header, the
schemas, the channels (with their metadata maps) and the metadata records; chunks uncompressed
(rosbags and rosbag2 write them so by default)."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

MAGIC = b"\x89MCAP0\r\n"
_HEADER, _SCHEMA, _CHANNEL, _CHUNK, _METADATA, _FOOTER = 0x01, 0x03, 0x04, 0x06, 0x0C, 0x02


@dataclass
class McapSummary:
    profile: str = ""
    library: str = ""
    schemas: dict[int, tuple[str, str]] = field(default_factory=dict)  # id -> (name, encoding)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> fields
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)


def _string(b: bytes, o: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", b, o)
    return b[o + 4 : o + 4 + n].decode(), o + 4 + n


def _map(b: bytes, o: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", b, o)
    o += 4
    end, out = o + n, {}
    while o < end:
        key, o = _string(b, o)
        out[key], o = _string(b, o)
    return out, o


def _records(b: bytes, o: int, end: int, out: McapSummary) -> None:
    while o < end:
        op = b[o]
        (length,) = struct.unpack_from("<Q", b, o + 1)
        body = b[o + 9 : o + 9 + length]
        o += 9 + length
        if op == _HEADER:
            out.profile, q = _string(body, 0)
            out.library, _ = _string(body, q)
        elif op == _SCHEMA:
            (sid,) = struct.unpack_from("<H", body, 0)
            name, q = _string(body, 2)
            encoding, _ = _string(body, q)
            out.schemas[sid] = (name, encoding)
        elif op == _CHANNEL:
            _cid, sid = struct.unpack_from("<HH", body, 0)
            topic, q = _string(body, 4)
            encoding, q = _string(body, q)
            meta, _ = _map(body, q)
            out.channels[topic] = {"schema_id": sid, "message_encoding": encoding, "metadata": meta}
        elif op == _CHUNK:
            (_start, _end, _size, _crc) = struct.unpack_from("<QQQI", body, 0)
            compression, q = _string(body, 28)
            assert compression == "", f"chunk compression {compression!r} is not read here"
            (n,) = struct.unpack_from("<Q", body, q)
            _records(body[q + 8 : q + 8 + n], 0, n, out)
        elif op == _METADATA:
            name, q = _string(body, 0)
            meta, _ = _map(body, q)
            out.metadata.append((name, meta))
        elif op == _FOOTER:
            return


def read_mcap_summary(path: Path) -> McapSummary:
    data = path.read_bytes()
    assert data[:8] == MAGIC and data[-8:] == MAGIC, f"{path} is not a complete MCAP file"
    out = McapSummary()
    _records(data, 8, len(data) - 8, out)
    return out
