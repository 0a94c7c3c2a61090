"""The layers of DESIGN.md, from the source: every module's imports (also those inside functions).

The core (``model``, ``planning``, ``prediction``, ``ems``, ``sim``) never imports ROS, bags,
the command line, replay or the experiments above it; ``prediction`` does not import ``sim``;
``bags`` works without rclpy.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "tracked_ems"
CORE = ("model", "planning", "prediction", "ems", "sim")
ABOVE_CORE = (
    "rclpy",
    "rosbags",
    "argparse",
    "tracked_ems.ros",
    "tracked_ems.bags",
    "tracked_ems.cli",
    "tracked_ems.replay",
    "tracked_ems.experiments",
    "tracked_ems.benchmarks",
    "tracked_ems.batch",
)


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module ``source`` (the text of ``module``) imports, anywhere in it; relative imports resolved."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            name = ".".join([*base, *(node.module.split(".") if node.module else [])])
            found.add(name)
            # ``from tracked_ems import ros`` imports the sub-module tracked_ems.ros
            found.update(f"{name}.{alias.name}" for alias in node.names)
    return found


@cache
def imports_by_module() -> dict[str, frozenset[str]]:
    return {
        module_name(p): frozenset(imported_modules(p.read_text(encoding="utf-8"), module_name(p), p.stem == "__init__"))
        for p in sorted(PACKAGE.rglob("*.py"))
    }


def offending(packages: tuple[str, ...], forbidden: tuple[str, ...]) -> dict[str, list[str]]:
    """{module of ``packages``: the ``forbidden`` modules (or their sub-modules) it imports}."""
    prefixes = tuple(f"tracked_ems.{p}" for p in packages)
    bad: dict[str, list[str]] = {}
    for module, imports in imports_by_module().items():
        if not any(module == p or module.startswith(p + ".") for p in prefixes):
            continue
        hits = sorted(i for i in imports if any(i == f or i.startswith(f + ".") for f in forbidden))
        if hits:
            bad[module] = hits
    return bad


def test_the_parser_sees_imports_everywhere() -> None:
    """The check must see imports inside functions and relative ones, or it proves nothing."""
    imports = imports_by_module()
    assert "tracked_ems.prediction.cnn_lstm" in imports
    assert "torch" in imports["tracked_ems.prediction.cnn_lstm"]  # imported inside functions
    assert set(CORE) <= {m.split(".")[1] for m in imports if m.count(".") >= 1}


def test_imported_modules_resolves_relative_and_nested_imports() -> None:
    source = "from . import plant\nfrom ..ems.dp import solve\ndef f():\n    import rclpy.node\n"
    found = imported_modules(source, "tracked_ems.sim.x")
    assert {"tracked_ems.sim.plant", "tracked_ems.ems.dp", "rclpy.node"} <= found
    assert "tracked_ems.sim.plant" in imported_modules("from . import plant\n", "tracked_ems.sim", is_package=True)


def test_offending_finds_a_forbidden_import() -> None:
    """The ROS layer imports rclpy: the check reports it (else the empty results above prove nothing)."""
    assert "tracked_ems.ros.node" in offending(("ros",), ("rclpy",))


@pytest.mark.parametrize("package", CORE)
def test_core_does_not_import_what_is_above_it(package: str) -> None:
    assert offending((package,), ABOVE_CORE) == {}


def test_prediction_does_not_import_sim() -> None:
    assert offending(("prediction",), ("tracked_ems.sim",)) == {}


def test_bags_do_not_import_rclpy_or_ros() -> None:
    assert offending(("bags",), ("rclpy", "tracked_ems.ros")) == {}


@pytest.mark.parametrize("module", ["tracked_ems.errors", "tracked_ems.config", "tracked_ems.tables"])
def test_the_bottom_imports_nothing_of_the_package_above_it(module: str) -> None:
    """errors, config and tables sit under model: they may import only each other."""
    bottom = ("tracked_ems.errors", "tracked_ems.config", "tracked_ems.tables")
    ours = {i for i in imports_by_module()[module] if i.startswith("tracked_ems.")}
    assert {i for i in ours if not any(i == b or i.startswith(b + ".") for b in bottom)} == set()


def test_ros_does_not_import_the_layers_above_it() -> None:
    """ros sits under replay, cli and benchmarks (DESIGN: cli/benchmarks -> replay -> ros -> bags)."""
    assert offending(("ros",), ("tracked_ems.cli", "tracked_ems.replay", "tracked_ems.benchmarks",
                                "tracked_ems.batch")) == {}


def test_replay_and_batch_do_not_import_the_layers_above_them() -> None:
    """cli/benchmarks -> batch (Ray) -> replay: the batch runs what replay and evaluate run."""
    assert offending(("replay",), ("tracked_ems.cli", "tracked_ems.benchmarks", "tracked_ems.batch", "ray")) == {}
    assert offending(("batch",), ("tracked_ems.cli", "tracked_ems.benchmarks")) == {}


def test_bags_do_not_import_the_layers_above_them() -> None:
    assert offending(("bags",), ("tracked_ems.cli", "tracked_ems.replay", "tracked_ems.benchmarks",
                                 "tracked_ems.experiments", "tracked_ems.sim")) == {}


def test_topic_names_are_written_only_in_ros_topics() -> None:
    """Every graph topic name is a string literal in tracked_ems/ros/topics.py and nowhere else."""
    from tracked_ems.ros.topics import GRAPH, INFRASTRUCTURE_TOPICS

    names = set(GRAPH) | set(INFRASTRUCTURE_TOPICS)
    found = {}
    for path in PACKAGE.rglob("*.py"):
        if path.relative_to(PACKAGE).as_posix() == "ros/topics.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in names:
                found.setdefault(path.relative_to(PACKAGE).as_posix(), set()).add(node.value)
    assert found == {}
