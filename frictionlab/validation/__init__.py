"""Validation of the friction estimator against the simulator's scenario library."""
