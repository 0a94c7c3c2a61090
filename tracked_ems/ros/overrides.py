"""The launcher's parameter overrides (``launch_graph.sh --set NODE:PARAM:=VALUE``), checked before
any node starts, so a typo or a wrong type fails at once with one line instead of a node dying
later (or, when ROS merges two values of different types for one name, being silently ignored).

    python -m tracked_ems.ros.overrides NODE:PARAM:=VALUE ...

exits 0 when every override names a launched node and a parameter it declares, with a value of
the parameter's ROS type (as ROS reads ``-p``: the value is YAML; a double needs a decimal point,
an integer none); else prints ``launch_graph: --set ...: what is wrong`` and exits 2. The node
itself still checks the range and the dataclass's own rules at start (exit 2, the launcher names
it). What each node declares: its file's sections in ``config.PARAMETER_FILES`` (section ``x`` ->
parameters ``x.<field>``), the types of the configured values, plus the node base's ``stamps.*``
(tracked_ems.streams.StampPolicy), the managed nodes' ``autostart``
(tracked_ems.ros.parameters.LifecycleParams) and rclpy's ``use_sim_time`` and ``start_type_description_service``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import yaml

from tracked_ems.errors import InputError

LAUNCHED_NODES = ("plant_sim", "speed_planner", "velocity_predictor", "energy_planner", "ems")
MANAGED_NODES = ("speed_planner", "velocity_predictor", "energy_planner", "ems")  # lifecycle: configured in order


def declared_parameters(node: str) -> dict[str, Any]:
    """``{parameter name: configured value}`` of a launched node (the value gives the ROS type)."""
    from tracked_ems.config import PARAMETER_FILES, load_params
    from tracked_ems.ros.parameters import LifecycleParams
    from tracked_ems.streams import StampPolicy

    out: dict[str, Any] = {"use_sim_time": False, "start_type_description_service": True}  # rclpy's own
    stamps = StampPolicy()  # every GraphNode's own group (ros.node)
    out.update({f"stamps.{f.name}": getattr(stamps, f.name) for f in fields(StampPolicy)})
    if node in MANAGED_NODES:  # the lifecycle nodes' own group (ros.node)
        lifecycle = LifecycleParams()
        out.update({f.name: getattr(lifecycle, f.name) for f in fields(LifecycleParams)})
    for section, target in PARAMETER_FILES[node].items():
        module, _, name = target.partition(":")
        cls = getattr(importlib.import_module(module), name)
        value = load_params(cls, node, section=section or None)
        prefix = f"{section}." if section else ""
        out.update({f"{prefix}{f.name}": getattr(value, f.name) for f in fields(cls)})
    return out


def ros_type(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (tuple, list)):
        return "string array"
    return type(value).__name__


def check_override(item: str, declared: dict[str, dict[str, Any]]) -> None:
    """One ``NODE:PARAM:=VALUE``; InputError saying what is wrong."""
    node, sep, assignment = item.partition(":")
    name, assign, text = assignment.partition(":=")
    if not node or not sep or not name or not assign:
        raise InputError(f"--set {item}: expected NODE:PARAM:=VALUE")
    if node not in declared:
        raise InputError(f"--set {item}: no node {node} in the graph (nodes: {', '.join(declared)})")
    params = declared[node]
    if name not in params:
        raise InputError(f"--set {item}: {node} has no parameter {name}")
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError as exc:
        raise InputError(f"--set {item}: {text!r} is no YAML value ({str(exc).splitlines()[0]})") from None
    expected, got = ros_type(params[name]), ros_type(value)
    if expected == "string array" and isinstance(value, list) and not all(isinstance(v, str) for v in value):
        got = "array of other than strings"
    if expected != got:
        hint = {"double": " (a double: write it with a decimal point, e.g. 10.0)",
                "integer": " (an integer: no decimal point)",
                "string": " (quote it: 'VALUE')"}.get(expected, "")
        raise InputError(f"--set {item}: {node} {name} is {article(expected)}, got {article(got)} {text!r}{hint}")


def article(type_name: str) -> str:
    return f"{'an' if type_name[0] in 'aeiou' else 'a'} {type_name}"


def check_overrides(items: Sequence[str]) -> None:
    declared = {node: declared_parameters(node) for node in LAUNCHED_NODES}
    for item in items:
        check_override(item, declared)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        check_overrides(sys.argv[1:] if argv is None else argv)
    except InputError as exc:
        print(f"launch_graph: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
