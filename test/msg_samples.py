"""Deterministic sample values for every field of our messages, and converters between
plain values, generated rclpy classes and rosbags dataclasses.

The samples are derived from the generated classes' field lists, so a field added to a
``.msg`` file is covered by the round-trip tests without touching them. Each field gets
a different value (non-round floats, negative where allowed, empty and non-empty
sequences, a non-ASCII string) so swapped or dropped fields are caught.
"""

from __future__ import annotations

import array
import dataclasses
import importlib
from typing import Any

import numpy as np

MSG_NAMES = ("SpeedProfile", "VelocityForecast", "GensetSetpoint", "GensetState", "EmsDecision", "ChargePlan")
PACKAGE = "tracked_ems_msgs"

_INT_RANGES = {
    "int8": (-128, 127),
    "uint8": (0, 255),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
    "octet": (0, 255),
    "char": (0, 255),
}
_FLOATS = ("double", "float")
_NUMPY_DTYPES = {
    "double": np.float64,
    "float": np.float32,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "octet": np.uint8,
}


def typename(name: str) -> str:
    return f"{PACKAGE}/msg/{name}"


def rclpy_class(type_name: str) -> type:
    """Generated Python class for ``pkg/msg/Name`` (or ``pkg/Name``)."""
    parts = type_name.split("/")
    module = importlib.import_module(f"{parts[0]}.msg")
    return getattr(module, parts[-1])  # type: ignore[no-any-return]


def _scalar(kind: str, seed: int) -> Any:
    if kind in _FLOATS:
        value = (seed + 1) * 1.2345678901234567 * (-1) ** seed
        return float(np.float32(value)) if kind == "float" else value
    if kind == "boolean":
        return seed % 2 == 0
    if kind in ("string", "wstring") or kind.startswith("string<"):
        return f"sample-{seed} µ°"
    lo, hi = _INT_RANGES[kind]
    return lo + (seed * 7919 + 3) % (min(hi - lo, 10_000) + 1)


def sample_fields(cls: type, seed: int = 0) -> dict[str, Any]:
    """Plain values (dicts, lists, numbers, str) for every field of rclpy class ``cls``."""
    fields: dict[str, Any] = {}
    for k, (name, kind) in enumerate(cls.get_fields_and_field_types().items()):  # type: ignore[attr-defined]
        s = seed * 31 + k
        if kind.startswith("sequence<"):
            inner = kind[len("sequence<") : -1].split(",")[0]
            length = (s % 4) + 1 if k % 5 else 0  # some sequences empty
            fields[name] = [_scalar(inner, s + i) for i in range(length)]
        elif "/" in kind:
            fields[name] = sample_fields(rclpy_class(kind), s)
        else:
            fields[name] = _scalar(kind, s)
    if "header" in fields:
        fields["header"] = {"stamp": {"sec": 1_700_000_000 + seed, "nanosec": 123_456_789}, "frame_id": "map"}
    if "mode" in fields:
        fields["mode"] = getattr(cls, "MODE_BEST_EFFORT", fields["mode"])
    return fields


def to_rclpy(cls: type, fields: dict[str, Any]) -> Any:
    """Build an rclpy message of class ``cls`` from plain values."""
    msg = cls()
    kinds = cls.get_fields_and_field_types()  # type: ignore[attr-defined]
    for name, value in fields.items():
        kind = kinds[name]
        if "/" in kind and not kind.startswith("sequence<"):
            value = to_rclpy(rclpy_class(kind), value)
        setattr(msg, name, value)
    return msg


def from_rclpy(msg: Any) -> dict[str, Any]:
    """Plain values from an rclpy message (sequences as lists)."""
    out: dict[str, Any] = {}
    for name, kind in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if "/" in kind and not kind.startswith("sequence<"):
            value = from_rclpy(value)
        elif isinstance(value, (array.array, np.ndarray, list, tuple)):
            value = [v.item() if isinstance(v, np.generic) else v for v in value]
        out[name] = value
    return out


def to_rosbags(store: Any, type_name: str, fields: dict[str, Any]) -> Any:
    """Build a rosbags message of ``type_name`` from plain values."""
    cls = store.types[type_name]
    kinds = rclpy_class(type_name).get_fields_and_field_types()
    kwargs: dict[str, Any] = {}
    for name, value in fields.items():
        kind = kinds[name]
        if kind.startswith("sequence<"):
            inner = kind[len("sequence<") : -1].split(",")[0]
            value = np.array(value, dtype=_NUMPY_DTYPES[inner]) if inner in _NUMPY_DTYPES else list(value)
        elif "/" in kind:
            value = to_rosbags(store, _rosbags_name(kind), value)
        kwargs[name] = value
    return cls(**kwargs)


def from_rosbags(msg: Any) -> dict[str, Any]:
    """Plain values from a rosbags message (a dataclass; arrays as numpy)."""
    out: dict[str, Any] = {}
    for fld in dataclasses.fields(msg):
        name = fld.name
        if name.startswith("__") or name.isupper():  # rosbags' __msgtype__ and constants
            continue
        value = getattr(msg, name)
        if dataclasses.is_dataclass(value):
            value = from_rosbags(value)
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, list):
            value = [v.item() if isinstance(v, np.generic) else v for v in value]
        elif isinstance(value, np.generic):
            value = value.item()
        out[name] = value
    return out


def _rosbags_name(kind: str) -> str:
    """``std_msgs/Header`` -> ``std_msgs/msg/Header``."""
    pkg, name = kind.split("/")[0], kind.split("/")[-1]
    return f"{pkg}/msg/{name}"
