"""Benchmarks behind ``tracked-ems bench``: one module per part, each returning a JSON-able dict."""
