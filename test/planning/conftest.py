"""test/planning: puts this folder on sys.path for ``from planning_checks import ...``."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
