"""The detector's noise, measured on the road as the truck drives (per truck and road).

The calibrated noise model (``rel_noise`` x vibration level, :mod:`detector`) comes from
one calibration drive. A truck whose wheel, mounting or road differ from that drive is
noisier or quieter than the model says. This stage measures it: for each detector
window k the deviation of the window mean from a slow reference of the same estimate,

    d_k(n) = ybar_k(n) - r(n),       r(n) = r(n-1) + a_r (y(n) - r(n-1))

and its exponentially weighted mean square

    V_k(n) = V_k(n-1) + a_v (d_k(n - D)^2 - V_k(n-1)),       V_k(0) = prior_k

which is the variance of the window mean on this road (plus the slow wander of mu, which
only makes it cautious). The squared deviation enters ``delay_s`` (D samples) late, so
the friction change the detector is deciding on now is not yet part of the noise it is
compared with (a slow ramp would otherwise raise its own bar). V_k starts at a prior
(the calibrated model's variance times ``prior_factor``^2): a run starts cautious and
becomes as eager as its road allows within a few ``tau_s``, no fixed dead time. The
detector uses the larger of the model and V_k. A gap in the samples keeps V_k (the road
has not changed); a new run starts from the prior.
"""

from __future__ import annotations

import numpy as np
from scipy import signal


class OnlineNoise:
    """Per window: the exponentially weighted mean square of ``ybar_k - r`` (see module)."""

    def __init__(
        self,
        sample_rate_hz: float,
        ref_tau_s: float,
        tau_s: float,
        prior_var: np.ndarray,
        delay_s: float = 0.5,
    ) -> None:
        if ref_tau_s <= 0 or tau_s <= 0:
            raise ValueError(f"ref_tau_s and tau_s must be > 0; got {ref_tau_s}, {tau_s}")
        self.a_ref = float(min(1.0, 1.0 / (ref_tau_s * sample_rate_hz)))
        self.a_var = float(min(1.0, 1.0 / (tau_s * sample_rate_hz)))
        self.prior_var = np.asarray(prior_var, dtype=float).copy()
        self.delay_n = max(1, int(round(delay_s * sample_rate_hz)))
        self._ref: float | None = None
        self._var = self.prior_var.copy()
        self._pending = np.repeat(self.prior_var[:, None], self.delay_n, axis=1)  # oldest first

    def reset(self) -> None:
        """Back to the prior (a new run)."""
        self._ref = None
        self._var = self.prior_var.copy()
        self._pending = np.repeat(self.prior_var[:, None], self.delay_n, axis=1)

    def restart_reference(self) -> None:
        """After a gap: the reference restarts at the next sample, the variance is kept."""
        self._ref = None

    def step(self, y: float, ybar: np.ndarray) -> np.ndarray:
        """One estimate and the window means in; each window mean's variance out."""
        r = y if self._ref is None else self._ref + self.a_ref * (y - self._ref)
        self._ref = r
        d = ybar - r
        late = self._pending[:, 0].copy()
        self._pending[:, :-1] = self._pending[:, 1:]
        self._pending[:, -1] = d * d
        self._var = self._var + self.a_var * (late - self._var)
        return self._var.copy()

    def run(self, y: np.ndarray, ybar: np.ndarray) -> np.ndarray:
        """Arrays in (``ybar``: windows x samples); variances out, as :meth:`step`."""
        y = np.asarray(y, dtype=float)
        if y.size == 0:
            return np.zeros((self._var.size, 0))
        a = self.a_ref
        r0 = y[0] if self._ref is None else self._ref
        r, _ = signal.lfilter([a], [1.0, a - 1.0], y, zi=[(1.0 - a) * r0])
        self._ref = float(r[-1])
        d = ybar - r
        seq = np.concatenate([self._pending, d * d], axis=1)
        late, self._pending = seq[:, : y.size], seq[:, y.size :].copy()
        b = self.a_var
        zi = ((1.0 - b) * self._var)[:, None]
        v, _ = signal.lfilter([b], [1.0, b - 1.0], late, axis=1, zi=zi)
        self._var = v[:, -1].copy()
        return np.asarray(v)
