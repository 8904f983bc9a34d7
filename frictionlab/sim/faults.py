"""Sensor faults applied to the recorded signals: dropped samples, NaN cells, a stuck or
dead accelerometer. The truth keeps every scheduled sample and says which were recorded."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from frictionlab.sim.model import Faults

SIGNAL_COLUMNS = ("force_lat_n", "acc_vert_ms2", "acc_lat_ms2", "acc_long_ms2")


def apply_faults(
    signals: dict[str, NDArray], faults: Faults, fs_hz: float, rng: np.random.Generator
) -> NDArray:
    """Corrupt ``signals`` in place; return the mask of samples that were recorded."""
    n = signals["force_lat_n"].size
    axis = signals[faults.accel_axis]
    for at_s, dead in ((faults.accel_stuck_at_s, False), (faults.accel_dead_at_s, True)):
        if at_s is None:
            continue
        k = int(round(at_s * fs_hz))
        if k < n:
            axis[k:] = 0.0 if dead or k == 0 else axis[k - 1]
    if faults.nan_rate > 0:
        for name in SIGNAL_COLUMNS:
            signals[name][rng.random(n) < faults.nan_rate] = np.nan
    keep = np.ones(n, dtype=bool)
    if faults.drop_rate > 0:
        starts = np.flatnonzero(rng.random(n) < faults.drop_rate)
        lengths = rng.integers(1, faults.drop_burst_max + 1, starts.size)
        for k, m in zip(starts.tolist(), lengths.tolist(), strict=True):
            keep[k : k + m] = False
        keep[0] = True  # the run starts where it says it does
    return keep
