"""Force to instantaneous friction: the affine map of eq. 2.15, mu = -a (f + b).

With a calibration, ``a`` and ``b`` come from it (they absorb the load cell's sign,
offset and gain error and the static-load error). Without one the spec says the
scaling comes from meta.json alone: mu = s f / vertical_load_n (eq. 2.2,
F_lat = mu F_z), with the mounting sign s taken causally from a slow 0.5 Hz
baseline of the force once that baseline is clearly away from zero.
"""

from __future__ import annotations

import math

import numpy as np

from edge_agent.estimator.lowpass import ButterworthLowpass


class CalibratedScaling:
    """mu = -a (f + b) (eq. 2.15)."""

    def __init__(self, a: float, b: float) -> None:
        self.a = float(a)
        self.b = float(b)

    def reset(self) -> None:
        """Stateless; nothing to forget."""

    def step(self, force_n: float) -> float:
        """One force sample (N) to mu."""
        return -self.a * (force_n + self.b)

    def run(self, force_n: np.ndarray) -> np.ndarray:
        """Force samples (N) to mu, as :meth:`step`."""
        return np.asarray(-self.a * (np.asarray(force_n, dtype=float) + self.b))


class MetaScaling:
    """mu = s f / F_z with the sign s latched from a slow baseline (meta.json only)."""

    def __init__(
        self, vertical_load_n: float, sample_rate_hz: float, latch_fraction: float = 0.05
    ) -> None:
        if vertical_load_n <= 0:
            raise ValueError(f"vertical_load_n must be > 0; got {vertical_load_n}")
        self.vertical_load_n = float(vertical_load_n)
        self.latch_n = latch_fraction * self.vertical_load_n
        self._baseline = ButterworthLowpass(0.5, sample_rate_hz)
        self.sign = math.nan

    def reset(self) -> None:
        """Restart the baseline (after a gap); keep the latched sign."""
        self._baseline.reset()

    def step(self, force_n: float) -> float:
        """One force sample (N) to mu."""
        base = self._baseline.step(force_n)
        if abs(base) > self.latch_n:
            self.sign = 1.0 if base > 0 else -1.0
        sign = self.sign if not math.isnan(self.sign) else (1.0 if force_n >= 0 else -1.0)
        return sign * force_n / self.vertical_load_n

    def run(self, force_n: np.ndarray) -> np.ndarray:
        """Force samples (N) to mu, as :meth:`step`."""
        f = np.asarray(force_n, dtype=float)
        if f.size == 0:
            return f.copy()
        base = self._baseline.run(f)
        latched = np.where(np.abs(base) > self.latch_n, np.sign(base), np.nan)
        # forward-fill the latched sign, continuing the state
        idx = np.where(~np.isnan(latched), np.arange(f.size), -1)
        last = np.maximum.accumulate(idx)
        sign = np.where(last >= 0, latched[np.maximum(last, 0)], self.sign)
        sign = np.where(np.isnan(sign), np.where(f >= 0, 1.0, -1.0), sign)
        if last[-1] >= 0:
            self.sign = float(latched[last[-1]])
        return np.asarray(sign * f / self.vertical_load_n)
