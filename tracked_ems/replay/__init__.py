"""Offline replay of a bag through the graph's nodes, headless, and its comparison with the recording."""
