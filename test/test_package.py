"""Package metadata: both package.xml files are valid format 3 with the dependencies the
code needs, the message list agrees everywhere, setup.py declares the console scripts."""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DEP_TAGS = ("depend", "build_depend", "buildtool_depend", "exec_depend", "test_depend")


def parse_package_xml(path: Path) -> ET.Element:
    root = ET.parse(path).getroot()
    assert root.tag == "package" and root.get("format") == "3", f"{path}: not <package format='3'>"
    for tag in ("name", "version", "description", "license"):
        element = root.find(tag)
        assert element is not None and (element.text or "").strip(), f"{path}: missing <{tag}>"
    assert re.fullmatch(r"\d+\.\d+\.\d+", root.findtext("version", "")), f"{path}: version not X.Y.Z"
    maintainers = root.findall("maintainer")
    assert maintainers and all(m.get("email") and (m.text or "").strip() for m in maintainers)
    assert re.fullmatch(r"[a-z][a-z0-9_]*", root.findtext("name", "")), f"{path}: bad package name"
    return root


def deps(root: ET.Element, *tags: str) -> set[str]:
    return {(e.text or "").strip() for tag in tags for e in root.findall(tag)}


def setup_py_call() -> dict[str, ast.expr]:
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            return {kw.arg: kw.value for kw in node.keywords if kw.arg}
    raise AssertionError("setup.py: no setup(...) call")


def test_package_xml_format3_and_exec_depends() -> None:
    root = parse_package_xml(REPO / "package.xml")
    assert root.findtext("name") == "tracked_ems"
    assert {"rclpy", "tracked_ems_msgs"} <= deps(root, "exec_depend", "depend")
    assert root.findtext("export/build_type") == "ament_python"
    assert (REPO / "resource" / "tracked_ems").is_file(), "ament index marker resource/tracked_ems"


def test_exec_depends_cover_every_imported_ros_package() -> None:
    """Each ROS interface package imported by the code (``from X.msg import``) is declared."""
    declared = deps(parse_package_xml(REPO / "package.xml"), "exec_depend", "depend")
    pattern = re.compile(r"^\s*(?:from|import)\s+([a-z_][a-z0-9_]*)\.(?:msg|srv|action)\b", re.MULTILINE)
    used: dict[str, str] = {}
    for path in (REPO / "tracked_ems").rglob("*.py"):
        for pkg in pattern.findall(path.read_text(encoding="utf-8")):
            used.setdefault(pkg, str(path.relative_to(REPO)))
    missing = {pkg: where for pkg, where in used.items() if pkg not in declared}
    assert not missing, f"imported but not in package.xml exec_depend: {missing}"


def test_msgs_package_xml() -> None:
    root = parse_package_xml(REPO / "msg_defs" / "package.xml")
    assert root.findtext("name") == "tracked_ems_msgs"
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    assert {"ament_cmake", "rosidl_default_generators"} <= deps(root, "buildtool_depend")
    assert {"builtin_interfaces", "std_msgs"} <= deps(root, "depend")
    assert "rosidl_default_runtime" in deps(root, "exec_depend", "depend")
    assert root.findtext("export/build_type") == "ament_cmake"


def test_cmakelists_lists_every_msg_file() -> None:
    cmake = (REPO / "msg_defs" / "CMakeLists.txt").read_text()
    listed = sorted(re.findall(r'"msg/(\w+)\.msg"', cmake))
    on_disk = sorted(p.stem for p in (REPO / "msg_defs" / "msg").glob("*.msg"))
    assert listed == on_disk
    assert "project(tracked_ems_msgs)" in cmake and "rosidl_generate_interfaces" in cmake


def test_msg_field_names_carry_units() -> None:
    """Float fields end in a unit suffix (REP-103 SI) or are a known dimensionless name."""
    units = ("_s", "_m", "_mps", "_mps2", "_1pm", "_rad", "_rpm", "_nm", "_w", "_gps", "_g")
    dimensionless = {"soc_now", "soc_plan", "cost_total", "cost_soc", "soc", "planned_soc"}  # SOC: a fraction
    field = re.compile(r"^(float32|float64)(\[\])?\s+(\w+)\s*$", re.MULTILINE)
    for path in sorted((REPO / "msg_defs" / "msg").glob("*.msg")):
        for _type, _arr, name in field.findall(path.read_text()):
            assert name in dimensionless or name.endswith(units), f"{path.name}: {name} has no unit suffix"


def test_setup_py_console_scripts_and_version() -> None:
    call = setup_py_call()
    entry_points = ast.literal_eval(call["entry_points"])
    pairs = (line.split("=", 1) for line in entry_points["console_scripts"])
    scripts = {name.strip(): target.strip() for name, target in pairs}
    assert scripts.get("tracked-ems") == "tracked_ems.cli:main"
    version = ast.literal_eval(call["version"])
    assert version == parse_package_xml(REPO / "package.xml").findtext("version")


def test_installed_console_script_resolves() -> None:
    try:
        eps = metadata.entry_points(group="console_scripts")
    except Exception as exc:  # pragma: no cover - metadata backend problems
        pytest.skip(f"no entry point metadata: {exc}")
    ours = {ep.name: ep for ep in eps if ep.value.startswith("tracked_ems.")}
    if not ours:
        pytest.skip("tracked_ems is not installed (run scripts/setup.sh)")
    assert callable(ours["tracked-ems"].load())


def test_ament_index_finds_both_packages() -> None:
    """setup.sh registers the editable tracked_ems in the venv's ament index (share/ links
    to the source tree) and installs tracked_ems_msgs there."""
    packages = pytest.importorskip("ament_index_python.packages")
    try:
        share = Path(packages.get_package_share_directory("tracked_ems"))
    except packages.PackageNotFoundError:
        pytest.skip("tracked_ems not registered in the ament index (run scripts/setup.sh)")
    assert (share / "package.xml").resolve() == (REPO / "package.xml").resolve()
    assert (share / "config").resolve() == (REPO / "config").resolve()
    msgs_share = Path(packages.get_package_share_directory("tracked_ems_msgs"))
    assert (msgs_share / "msg" / "GensetSetpoint.msg").is_file()
