"""tracked_ems: energy management for a series-hybrid unmanned tracked vehicle."""
