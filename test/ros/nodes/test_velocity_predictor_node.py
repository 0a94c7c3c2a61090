"""The velocity predictor node's import path stays free of torch (issue 12: small footprint)."""

import subprocess
import sys

import pytest

pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")


def test_node_import_path_does_not_import_torch() -> None:
    code = (
        "import sys\n"
        "import tracked_ems.ros.nodes.velocity_predictor_node\n"
        "from tracked_ems.prediction.registry import load_predictor\n"
        "load_predictor('cnn_lstm')\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
