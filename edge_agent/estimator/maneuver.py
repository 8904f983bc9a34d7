"""Lateral-maneuver canceller (report §2.12 b).

Steering puts a lateral acceleration on the wheel assembly, and the load cell reads
the assembly's inertia and the load transfer as lateral force: weaving would look
like a friction change. The lateral accelerometer is the reference: the calibrated
share ``gain`` (mu per m/s^2; its sign also absorbs a reversed mounting) is taken
out of the force, and the LMS canceller carries an adaptive tap on the same
reference for what calibration missed (:mod:`edge_agent.estimator.lms`).

Longitudinal acceleration needs no canceller: the contact patch is centred on the
hinge, so braking and accelerating do not reach the load cell (§2.12 a); the chain
does not use ``acc_long_ms2`` and a test checks it cannot move mu.
"""

from __future__ import annotations

import numpy as np


class LateralCanceller:
    """d(n) - gain * x(n): the calibrated lateral-acceleration share removed from the force."""

    def __init__(self, gain: float) -> None:
        self.gain = float(gain)

    def step(self, d: float, x: float) -> float:
        """One sample of (force in mu units, lateral acceleration in m/s^2)."""
        return d - self.gain * x

    def run(self, d: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Arrays in, the same numbers as :meth:`step`."""
        return np.asarray(np.asarray(d, dtype=float) - self.gain * np.asarray(x, dtype=float))
