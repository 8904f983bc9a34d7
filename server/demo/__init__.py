"""The fleet demo: a generated road network around a Minnesota truck station, and the
orchestration that starts the server and a fleet of simulated trucks on it."""
