"""tracked_ems.bags is a generic rosbag2 library: importing all of it loads neither rclpy nor
the graph (tracked_ems.ros); graph knowledge comes in from the caller."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import pytest
from helpers import REPO_ROOT, process_env

import tracked_ems.bags

pytestmark = pytest.mark.replay


def test_bags_import_neither_rclpy_nor_the_graph() -> None:
    modules = sorted(f"tracked_ems.bags.{m.name}" for m in pkgutil.iter_modules(tracked_ems.bags.__path__))
    assert {"tracked_ems.bags.reader", "tracked_ems.bags.player", "tracked_ems.bags.recorder"} <= set(modules)
    code = (
        "import importlib, sys\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy' or m.startswith('tracked_ems.ros')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=process_env(),
                         cwd=REPO_ROOT, timeout=120, check=True)  # fmt: skip
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout
