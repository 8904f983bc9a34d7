"""Lateral-maneuver canceller (report §2.12 b).

Steering puts a lateral acceleration on the wheel assembly, and the load cell reads
the assembly's inertia (and load transfer) as lateral force: weaving would look like
a friction change. The lateral accelerometer is the reference, and the canceller
takes ``k x(n)`` out of the force (mu units; the sign of k also absorbs a reversed
mounting).

``k`` starts at the calibrated value and adapts (NLMS) in the *slow* band where
steering lives: both signals through a ``slow_hz`` low-pass, the force's own slow
baseline (time constant ``baseline_s``) removed, so the error is

    r(n) = d_s(n) - k x_s(n) - B(n)
    k   <- k + rho * x_s * clip(r, +-r_clip) / (x_eps^2 + x_s^2)

The baseline follows friction changes, the normaliser makes small lateral
accelerations (vibration seen across axes) teach nothing, and the clip bounds what a
friction change during a curve can do to k. Longitudinal acceleration needs no
canceller: the contact patch is centred on the hinge (§2.12 a); the chain does not
use ``acc_long_ms2`` and a test checks it cannot move mu.
"""

from __future__ import annotations

import numpy as np

from edge_agent.estimator.lowpass import ButterworthLowpass


class LateralCanceller:
    """d(n) - k(n) x(n), k adapted in the slow band; see the module docstring."""

    def __init__(
        self,
        gain: float,
        sample_rate_hz: float,
        step: float = 0.0,
        slow_hz: float = 1.0,
        baseline_s: float = 2.0,
        x_eps_ms2: float = 0.5,
        r_clip: float = 0.05,
    ) -> None:
        self.gain = float(gain)
        self.step_size = float(step)
        self.r_clip = float(r_clip)
        self.x_eps2 = float(x_eps_ms2) ** 2
        self.beta = 1.0 / max(baseline_s * sample_rate_hz, 1.0)
        self._lp_d = ButterworthLowpass(slow_hz, sample_rate_hz)
        self._lp_x = ButterworthLowpass(slow_hz, sample_rate_hz)
        self._base: float | None = None

    def reset(self) -> None:
        """Restart the slow filters and baseline (after a gap); keep the gain."""
        self._lp_d.reset()
        self._lp_x.reset()
        self._base = None

    def _adapt(self, ds: float, xs: float) -> None:
        k = self.gain
        c = ds - k * xs
        if self._base is None:
            self._base = c
        r = c - self._base
        if r > self.r_clip:
            r = self.r_clip
        elif r < -self.r_clip:
            r = -self.r_clip
        self._base += self.beta * (c - self._base)
        self.gain = k + self.step_size * xs * r / (self.x_eps2 + xs * xs)

    def step(self, d: float, x: float) -> float:
        """One sample of (force in mu units, lateral acceleration m/s^2) to d - k x."""
        out = d - self.gain * x
        if self.step_size:
            self._adapt(self._lp_d.step(d), self._lp_x.step(x))
        return out

    def run(self, d: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Arrays in, the same numbers as :meth:`step`."""
        d = np.asarray(d, dtype=float)
        x = np.asarray(x, dtype=float)
        if not self.step_size:
            return np.asarray(d - self.gain * x)
        ds = self._lp_d.run(d)
        xs = self._lp_x.run(x)
        gains = np.zeros(len(ds))
        has_base = self._base is not None
        state = np.array([self.gain, self._base if self._base is not None else 0.0])
        # the batch path only (replay, validation): the 250 Hz loop never loads numba
        from edge_agent.estimator.kernels import lateral_gain_loop

        lateral_gain_loop(
            ds, xs, gains, state, has_base, self.step_size, self.r_clip, self.x_eps2, self.beta
        )
        if len(ds):
            self.gain, self._base = float(state[0]), float(state[1])
        return np.asarray(d - gains * x)
