"""One declaration per parameter: default, unit, range and description on the dataclass field.

``param(...)`` returns a ``dataclasses.field`` whose metadata carries a ``ParamInfo``; that one
declaration drives the range check of ``__post_init__`` (``check_ranges``), the ROS parameter
descriptors (``tracked_ems.ros.parameters``) and the README's parameter table
(``tracked-ems params --markdown``). The YAML files in ``config/`` hold values only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from tracked_ems.errors import InputError

_KEY = "tracked_ems.param"


@dataclass(frozen=True)
class ParamInfo:
    """What a parameter means: unit ("" = none), range [lo, hi] (``lo_open``: lo excluded), choices."""

    unit: str
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False  # a node reads it once at start (changing it needs a restart)

    def range_text(self) -> str:
        """The range as an interval, ``(0, 50]``; "" when unbounded."""
        if self.lo is None and self.hi is None:
            return ""
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open else '['}{lo}, {hi}{']' if self.hi is not None else ')'}"

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            return False
        return self.hi is None or value <= self.hi


def param(default: Any = dataclasses.MISSING, *, unit: str, description: str, lo: float | None = None,
          hi: float | None = None, lo_open: bool = False, choices: tuple[str, ...] = (),
          read_only: bool = False) -> Any:
    """A dataclass field declaring one parameter (no default: the YAML must give it)."""
    info = ParamInfo(unit, description, lo, hi, lo_open, choices, read_only)
    return dataclasses.field(default=default, metadata={_KEY: info})


def param_info(field: dataclasses.Field[Any]) -> ParamInfo | None:
    """The declaration of a field, or None for a field that is no parameter (a nested section)."""
    info = field.metadata.get(_KEY)
    return info if isinstance(info, ParamInfo) else None


def param_infos(cls: Any) -> dict[str, ParamInfo]:
    """``{field name: ParamInfo}`` of a parameter dataclass; a field without a declaration is a bug."""
    infos: dict[str, ParamInfo] = {}
    for field in dataclasses.fields(cls):
        info = param_info(field)
        if info is None:
            raise TypeError(f"{cls.__name__}.{field.name} is not declared with param()")
        infos[field.name] = info
    return infos


def check_ranges(obj: Any, section: str) -> None:
    """Validate every field of ``obj`` against its declared range and choices (from ``__post_init__``)."""
    for field in dataclasses.fields(obj):
        info = param_info(field)
        if info is None:
            continue
        value = getattr(obj, field.name)
        if info.choices and value not in info.choices:
            raise InputError(f"{section}.{field.name}: unknown name {value!r}, expected one of "
                             f"{', '.join(info.choices)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if not info.contains(float(value)):
            raise InputError(f"{section}.{field.name} = {value!r} outside its range {info.range_text()}"
                             + (f" {info.unit}" if info.unit else ""))
