"""Streaming Butterworth low-pass (report §2.6, §2.9, §2.12).

The report low-passes the load-cell and accelerometer signals with a 2nd-order
Butterworth filter: 5 Hz before the adaptive canceller, 10 Hz in the maneuver case
and 0.5 Hz as the slow baseline it compares against (§2.11, Fig. 2.17-2.18).
"""

from __future__ import annotations

import functools

import numpy as np

from edge_agent.estimator import design


@functools.lru_cache(maxsize=64)
def _butter_design(
    order: int, cutoff_hz: float, sample_rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Butterworth sections and their unit-step initial state, designed once per set of
    parameters (every truck chain uses the same few filters); callers copy them."""
    if order == 2:  # the chains' filters: scipy's numbers without importing scipy.signal
        sos = design.butter2_lowpass_sos(cutoff_hz, sample_rate_hz)
        return sos, design.sosfilt_zi(sos)
    from scipy import signal

    sos = signal.butter(order, cutoff_hz, btype="low", fs=sample_rate_hz, output="sos")
    return sos, signal.sosfilt_zi(sos)


class ButterworthLowpass:
    """Butterworth low-pass in second-order sections with its state kept between calls.

    Parameters
    ----------
    cutoff_hz : corner frequency in Hz.
    sample_rate_hz : sample rate in Hz.
    order : filter order (the report uses 2).

    The state starts at the steady state for the first sample seen (so a constant
    input passes through unchanged from the first sample on), which depends only on
    that sample and keeps the filter causal. ``step`` (one sample) and ``run`` (an
    array, through the compiled :func:`kernels.sos_loop`: the same operations in the
    same order) give the same numbers and can be mixed freely; ``sosfilt``'s to
    rounding. Not scipy.signal itself: importing it costs the replay a second
    (docs/validation/bench-replay.md).
    """

    def __init__(self, cutoff_hz: float, sample_rate_hz: float, order: int = 2) -> None:
        nyquist_hz = sample_rate_hz / 2.0
        if not 0.0 < cutoff_hz < nyquist_hz:
            raise ValueError(
                f"cutoff_hz must be in (0, {nyquist_hz:g}) for sample_rate_hz="
                f"{sample_rate_hz:g}; got {cutoff_hz!r}"
            )
        self.cutoff_hz = float(cutoff_hz)
        self.sample_rate_hz = float(sample_rate_hz)
        sos, zi_unit = _butter_design(order, self.cutoff_hz, self.sample_rate_hz)
        self.sos: np.ndarray = sos.copy()
        self._zi_unit: np.ndarray = zi_unit.copy()
        self._zi: np.ndarray | None = None
        self._coef = [tuple(float(c) for c in row) for row in self.sos]
        self._state: list[list[float]] = []

    def reset(self) -> None:
        """Forget the state; the next sample re-initialises it."""
        self._zi = None
        self._state = []

    # the state lives either as a numpy array (after run) or as python floats (after step)
    def _sync_to_list(self) -> None:
        if self._zi is not None:
            self._state = [[float(z[0]), float(z[1])] for z in self._zi]
            self._zi = None

    def _sync_to_array(self) -> np.ndarray | None:
        if self._state:
            self._zi = np.array(self._state, dtype=float)
            self._state = []
        return self._zi

    def step(self, x: float) -> float:
        """Filter one sample (direct form II transposed, as ``sosfilt``)."""
        self._sync_to_list()
        if not self._state:
            self._state = [[float(z[0]) * x, float(z[1]) * x] for z in self._zi_unit]
        y = x
        for (b0, b1, b2, _a0, a1, a2), z in zip(self._coef, self._state, strict=True):
            out = b0 * y + z[0]
            z[0] = b1 * y - a1 * out + z[1]
            z[1] = b2 * y - a2 * out
            y = out
        return y

    def run(self, x: np.ndarray) -> np.ndarray:
        """Filter an array of samples, continuing from (and updating) the state."""
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        zi = self._sync_to_array()
        if zi is None:
            zi = self._zi_unit * x[0]
        from edge_agent.estimator.kernels import sos_loop  # the batch path only

        y = np.empty(x.size)
        zf = np.array(zi, dtype=float)
        sos_loop(self.sos, x, zf, y)
        self._zi = zf
        return y


class ExponentialSmoother:
    """First-order smoother y(n) = y(n-1) + alpha (x(n) - y(n-1)), started at the first x.

    The same recursion as the LMS bias tap, so the cross-correlation chain smooths
    its cancelled force exactly as the adaptive chain does.
    """

    def __init__(self, alpha: float) -> None:
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1]; got {alpha}")
        self.alpha = float(alpha)
        self._y: float | None = None

    def reset(self) -> None:
        """Forget the state; the next sample starts it."""
        self._y = None

    def step(self, x: float) -> float:
        """One sample."""
        y = x if self._y is None else self._y + self.alpha * (x - self._y)
        self._y = y
        return y

    def run(self, x: np.ndarray) -> np.ndarray:
        """An array; ``lfilter([a], [1, a - 1])``'s recursion (:func:`kernels.iir1`)."""
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        y0 = x[0] if self._y is None else self._y
        a = self.alpha
        from edge_agent.estimator.kernels import iir1  # the batch path only

        y, _ = iir1(a, 0.0, a - 1.0, x, (1.0 - a) * y0)
        self._y = float(y[-1])
        return y


class LeakyIntegrator:
    """First-order leaky integrator w_r / (s + w_c) (bilinear), with its state.

    Twice applied to the wheel's vertical acceleration it gives its velocity and
    displacement above ``corner_hz``; ``scale_hz`` (w_r = 2 pi scale_hz) makes the
    output about as large as the input at that frequency, so a normalised LMS weighs
    it like the acceleration taps. State starts at zero (the input is zero-mean).
    """

    def __init__(self, corner_hz: float, scale_hz: float, sample_rate_hz: float) -> None:
        wc = 2 * np.pi * corner_hz
        wr = 2 * np.pi * scale_hz
        b, a = design.bilinear([wr], [1.0, wc], fs=sample_rate_hz)
        self.b0, self.b1 = float(b[0]), float(b[1])
        self.a1 = float(a[1])
        self._b = np.asarray(b, dtype=float)
        self._a = np.asarray(a, dtype=float)
        self._z = 0.0

    def reset(self) -> None:
        """Back to rest."""
        self._z = 0.0

    def step(self, x: float) -> float:
        """One sample (direct form II transposed, as ``lfilter``)."""
        y = self.b0 * x + self._z
        self._z = self.b1 * x - self.a1 * y
        return y

    def run(self, x: np.ndarray) -> np.ndarray:
        """An array, continuing from (and updating) the state."""
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        from edge_agent.estimator.kernels import iir1  # the batch path only

        y, self._z = iir1(self.b0, self.b1, self.a1, x, self._z)
        return y
