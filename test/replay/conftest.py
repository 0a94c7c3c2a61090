"""test/replay: bag tests. Puts this folder on sys.path for ``from bag_samples import ...``
(also under ``--import-mode=importlib``)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
