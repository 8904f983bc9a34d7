"""Accelerometer health: NaN, stuck or dead channels make the accelerometer untrusted.

A sample is *bad* when it is missing (NaN), when the reading has not changed for
``stuck_s`` seconds (a stuck or dead sensor repeats its last value or zero; a live
MEMS sensor on a moving truck never does), or when it is implausibly large. After a
bad sample the channel is trusted again only after ``recover_s`` seconds of good
samples. The chain falls back to the biased quadratic mean filter, which needs no
accelerometer, while the channel is not trusted (issue 4, report §2.13).
"""

from __future__ import annotations

import math

import numpy as np


class AccelHealth:
    """Streaming health monitor of one accelerometer channel."""

    def __init__(
        self,
        sample_rate_hz: float,
        stuck_s: float = 0.5,
        recover_s: float = 1.0,
        max_abs_ms2: float = 200.0,
    ) -> None:
        self.stuck_n = max(2, int(round(stuck_s * sample_rate_hz)))
        self.recover_n = max(1, int(round(recover_s * sample_rate_hz)))
        self.max_abs_ms2 = float(max_abs_ms2)
        self._last = math.nan
        self._same = 0  # consecutive samples equal to the previous one
        self._good = self.recover_n  # consecutive good samples (trusted at start)

    def step(self, a: float) -> bool:
        """One reading (m/s^2) in; True while the channel is trusted."""
        if a == self._last:
            self._same += 1
        else:
            self._same = 0
        self._last = a
        bad = math.isnan(a) or self._same >= self.stuck_n or abs(a) > self.max_abs_ms2
        self._good = 0 if bad else self._good + 1
        return self._good >= self.recover_n

    def run(self, a: np.ndarray) -> np.ndarray:
        """Readings in; trusted flag per sample, as :meth:`step`."""
        a = np.asarray(a, dtype=float)
        n = a.size
        if n == 0:
            return np.zeros(0, dtype=bool)
        prev = np.concatenate([[self._last], a[:-1]])
        same = a == prev
        # run length of "same as previous" ending at each sample, continuing the state
        idx = np.arange(n)
        breaks = np.where(~same, idx, -1)
        last_break = np.maximum.accumulate(breaks)
        same_run = np.where(last_break >= 0, idx - last_break, idx + 1 + self._same)
        bad = np.isnan(a) | (same_run >= self.stuck_n) | (np.abs(a) > self.max_abs_ms2)
        bad_idx = np.where(bad, idx, -1)
        last_bad = np.maximum.accumulate(bad_idx)
        good_run = np.where(last_bad >= 0, idx - last_bad, idx + 1 + self._good)
        self._last = float(a[-1])
        self._same = int(same_run[-1])
        self._good = int(good_run[-1])
        return np.asarray(good_run >= self.recover_n)
