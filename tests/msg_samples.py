"""Deterministic, non-default samples of any ROS 2 message type, and a field-by-field comparison.

Used by the message round-trip test: one process publishes `sample(T)`, another rebuilds the same
sample and compares what it received with `assert_fields_equal`.
"""

from __future__ import annotations

import importlib
from typing import Any

from rosidl_parser import definition as d

_INT_BITS = {"int8": 7, "int16": 15, "int32": 31, "int64": 63, "uint8": 8, "uint16": 16, "uint32": 32}
_INT_BITS |= {"uint64": 64, "octet": 8, "char": 7, "byte": 8}


def _message_class(namespaced: d.NamespacedType) -> type:
    module = importlib.import_module(".".join(namespaced.namespaces))
    cls: type = getattr(module, namespaced.name)
    return cls


def _value(slot: Any, k: int) -> Any:
    if isinstance(slot, d.BasicType):
        t = slot.typename
        if t in ("double", "float", "long double"):
            return k + 0.25
        if t == "boolean":
            return k % 2 == 1
        if t in _INT_BITS:
            # Values beyond a narrower type's range catch a narrowed field; stay within this one's.
            bits = _INT_BITS[t]
            if t.startswith("u") or t in ("byte", "octet"):
                return (2 ** (bits - 1) + k * 7919) % 2**bits
            return -(2 ** (bits - 2)) - k
        raise AssertionError(f"no sample for basic type {t}")
    if isinstance(slot, d.AbstractGenericString):
        return f"sample-{k}"
    if isinstance(slot, d.NamespacedType):
        return sample(_message_class(slot), k)
    if isinstance(slot, d.Array):
        return [_value(slot.value_type, k + i) for i in range(slot.size)]
    if isinstance(slot, d.AbstractSequence):
        return [_value(slot.value_type, k + i) for i in range(3)]
    raise AssertionError(f"no sample for slot type {slot!r}")


def sample(message_type: type, k: int = 1) -> Any:
    """An instance of `message_type` with every field set to a value derived from `k`."""
    msg = message_type()
    for i, (name, slot) in enumerate(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES, strict=True)):
        setattr(msg, name, _value(slot, k + 3 * i))
    return msg


def assert_fields_equal(got: Any, expected: Any, path: str = "") -> None:
    """Compare two messages field by field; the assertion names the first differing field."""
    if not hasattr(expected, "get_fields_and_field_types"):
        # Sequences and fixed arrays (numpy arrays in rclpy); a numpy scalar is a value.
        if isinstance(expected, list | tuple) or getattr(expected, "ndim", 0) > 0:
            got_list, exp_list = list(got), list(expected)
            assert len(got_list) == len(exp_list), f"{path}: {len(got_list)} items, expected {len(exp_list)}"
            for i, (g, e) in enumerate(zip(got_list, exp_list, strict=True)):
                assert_fields_equal(g, e, f"{path}[{i}]")
            return
        assert got == expected, f"{path}: got {got!r}, expected {expected!r}"
        return
    assert type(got) is type(expected), f"{path}: got type {type(got)}, expected {type(expected)}"
    for name in expected.get_fields_and_field_types():
        assert_fields_equal(getattr(got, name), getattr(expected, name), f"{path}.{name}" if path else name)
