"""Figures and tables of results (matplotlib, headless)."""
