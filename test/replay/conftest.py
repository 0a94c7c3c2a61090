"""test/replay: bag tests. ``from bag_samples import ...`` works because setup.cfg's pytest
``pythonpath`` lists this folder."""
