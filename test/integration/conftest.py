"""Integration tests import their shared helpers (graph_helpers.py) by name: setup.cfg's pytest
``pythonpath`` lists this folder."""
