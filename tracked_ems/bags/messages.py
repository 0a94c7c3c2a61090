"""Build rosbags messages offline (no rclpy): every field defaulted (0, "", False, empty
sequence, zero-filled fixed array, nested defaults), then the given ones set. For
writing bags from code (tests, benchmarks, the bundled bag tools)."""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from tracked_ems.bags.typestore import typestore
from tracked_ems.errors import InputError

_BASE_NUMPY = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}
_NODE_BASE, _NODE_NAME, _NODE_ARRAY, _NODE_SEQUENCE = 1, 2, 3, 4


def new_message(msgtype: str, store: Typestore | None = None, **fields: Any) -> Any:
    """A ``msgtype`` message with defaults for every field not in ``fields``."""
    st = typestore() if store is None else store
    if msgtype not in st.fielddefs:
        raise InputError(f"unknown message type {msgtype!r}")
    known = {name for name, _ in st.fielddefs[msgtype][1]}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise InputError(f"{msgtype} has no field {', '.join(unknown)}")
    values = {
        name: fields[name] if name in fields else _default(st, desc)
        for name, desc in st.fielddefs[msgtype][1]
    }
    return st.types[msgtype](**values)


def serialize(msg: Any, store: Typestore | None = None) -> bytes:
    """CDR bytes of a rosbags message (as a raw subscription would receive them)."""
    st = typestore() if store is None else store
    return bytes(st.serialize_cdr(msg, msg.__msgtype__))


def _default(st: Typestore, desc: tuple[Any, Any]) -> Any:
    nodetype, detail = int(desc[0]), desc[1]
    if nodetype == _NODE_BASE:
        base = detail[0]
        if base == "string" or base == "wstring":
            return ""
        if base == "bool":
            return False
        return 0.0 if base.startswith("float") else 0
    if nodetype == _NODE_NAME:
        return new_message(detail, st)
    (sub_type, sub_detail), length = detail
    if int(sub_type) == _NODE_BASE and sub_detail[0] in _BASE_NUMPY:
        n = length if nodetype == _NODE_ARRAY else 0
        return np.zeros(n, dtype=_BASE_NUMPY[sub_detail[0]])
    if nodetype == _NODE_ARRAY:
        return [_default(st, (sub_type, sub_detail)) for _ in range(length)]
    return []
