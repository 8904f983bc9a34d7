"""The agent's runtime: the dual-rate loop, sources, watchdog, route package, configuration."""
