"""Road vibration level from the vertical accelerometer: noise scale and rolling gate.

The force's noise comes from the vertical load's swings, which the wheel's vertical
acceleration shows: its moving RMS over ``window_s`` (mean removed), relative to the
RMS on the calibration run, scales the detector's noise model, so a rough road at
speed needs stronger evidence than a smooth one (the false alarms a bump would cause).
A rolling wheel always vibrates; when the RMS stays under ``rolling_floor_ms2`` the
truck is standing and the friction wheel measures nothing (no slip, no lateral force),
so the decision holds. Until the window has seen ``window_s`` of samples since a restart
the road's vibration is not known yet; the level is then at least the calibration's (1),
never the padded window's near-zero RMS (which made a rough start look smooth).
"""

from __future__ import annotations

import math

import numpy as np

from edge_agent.estimator.window import MovingWeightedSum


class VibrationLevel:
    """Moving RMS of the accelerometer: (relative level, rolling) per sample."""

    def __init__(
        self,
        sample_rate_hz: float,
        reference_rms_ms2: float,
        window_s: float = 1.0,
        rolling_floor_ms2: float = 0.3,
        min_level: float = 0.5,
    ) -> None:
        n = max(2, int(round(window_s * sample_rate_hz)))
        w = np.full(n, 1.0 / n)
        self._mean = MovingWeightedSum(w)
        self._mean_sq = MovingWeightedSum(w)
        self.reference_rms_ms2 = max(float(reference_rms_ms2), 1e-6)
        self.rolling_floor_ms2 = float(rolling_floor_ms2)
        self.min_level = float(min_level)
        self.window_n = n
        self._seen = 0

    def reset(self) -> None:
        """Forget the window (after a gap)."""
        self._mean.reset()
        self._mean_sq.reset()
        self._seen = 0

    def step(self, a: float) -> tuple[float, bool]:
        """One vertical acceleration (m/s^2) in; (level relative to calibration, rolling)."""
        m = self._mean.step(a)
        rms = math.sqrt(max(self._mean_sq.step(a * a) - m * m, 0.0))
        self._seen += 1
        floor = self.min_level if self._seen >= self.window_n else max(self.min_level, 1.0)
        return max(rms / self.reference_rms_ms2, floor), rms >= self.rolling_floor_ms2

    def run(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arrays in; (level, rolling) per sample, as :meth:`step`."""
        a = np.asarray(a, dtype=float)
        m = self._mean.run(a)
        rms = np.sqrt(np.maximum(self._mean_sq.run(a * a) - m * m, 0.0))
        seen = self._seen + np.arange(1, a.size + 1)
        self._seen += a.size
        floor = np.where(seen >= self.window_n, self.min_level, max(self.min_level, 1.0))
        level = np.maximum(rms / self.reference_rms_ms2, floor)
        return np.asarray(level), np.asarray(rms >= self.rolling_floor_ms2)
