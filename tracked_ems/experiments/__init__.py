"""Experiments over the core: prediction data sets, predictor training, evaluation tables (Tables II, III).

Above ``sim`` (they drive scenarios and read the shared data); nothing in ``model``,
``planning``, ``prediction``, ``ems`` or ``sim`` imports this package.
"""
