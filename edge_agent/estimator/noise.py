"""The detector's noise, measured on the road as the truck drives (per truck and road).

The calibrated noise model (``rel_noise`` x vibration level, :mod:`detector`) comes from
one calibration drive at one speed. A truck whose wheel, mounting, road or speed differ
from that drive is noisier than the model says, and the model's margin is then too thin.
This stage measures each detector window's noise on the road. For window k of n_k
samples, the difference of two consecutive, disjoint window means,

    d_k(n) = ybar_k(n) - ybar_k(n - n_k),      E[d_k^2] = 2 sigma_k^2 (steady road)

is clipped at ``clip`` model sigmas (a friction change, which makes d_k large for 2 n_k
samples, can only raise the estimate by a bounded amount) and averaged exponentially:

    V_k(n) = V_k(n-1) + a (min(d_k(n - D)^2, clip^2 m_k(n - D)) / 2 - V_k(n-1))

with m_k the model's variance. The squared difference enters D samples (``delay_s``)
late, so the change the detector is deciding on now is not yet part of the noise it is
compared with. V_k starts at a prior (the model's variance at the calibration run's
vibration, times ``prior_factor``^2): a run starts cautious and becomes as eager as its
road allows within a few ``tau_s``, with no fixed dead time. The detector uses the larger
of the model and V_k. A gap in the samples keeps V_k (the road has not changed).
"""

from __future__ import annotations

import numpy as np


class OnlineNoise:
    """Per detector window: the road's variance of the window mean (see module)."""

    def __init__(
        self,
        sample_rate_hz: float,
        windows_n: tuple[int, ...],
        tau_s: float,
        prior_var: np.ndarray,
        delay_s: float = 0.5,
        clip: float = 4.0,
    ) -> None:
        if tau_s <= 0:
            raise ValueError(f"tau_s must be > 0; got {tau_s}")
        self.lags = tuple(int(n) for n in windows_n)
        self.a = float(min(1.0, 1.0 / (tau_s * sample_rate_hz)))
        self.prior_var = np.asarray(prior_var, dtype=float).copy()
        if self.prior_var.shape != (len(self.lags),):
            raise ValueError(f"prior_var needs {len(self.lags)} values; got {self.prior_var.shape}")
        self.clip2 = float(clip) ** 2
        self.delay_n = max(1, int(round(delay_s * sample_rate_hz)))
        self._hist_n = max(self.lags)
        self.reset()

    def reset(self) -> None:
        """Back to the prior (a new run)."""
        self._var = self.prior_var.copy()
        self._pending = np.repeat(self.prior_var[:, None], self.delay_n, axis=1)  # oldest first
        self._hist: np.ndarray | None = None  # past window means, oldest first

    def restart_reference(self) -> None:
        """After a gap the windows refill: forget their past means, keep the variance."""
        self._hist = None

    def step(self, ybar: np.ndarray, model_var: np.ndarray) -> np.ndarray:
        """The window means and the model's variances in; each window's variance out.

        The same operations as :meth:`run` (``lfilter``'s ``b x + (1 - b) y`` recursion).
        """
        ybar = np.asarray(ybar, dtype=float)
        if self._hist is None:
            self._hist = np.repeat(ybar[:, None], self._hist_n, axis=1)
        h = self._hist_n
        past = np.array([self._hist[k, h - lag] for k, lag in enumerate(self.lags)])
        d = ybar - past
        d2 = 0.5 * np.minimum(d * d, self.clip2 * np.asarray(model_var, dtype=float))
        self._hist[:, :-1] = self._hist[:, 1:]
        self._hist[:, -1] = ybar
        late = self._pending[:, 0].copy()
        self._pending[:, :-1] = self._pending[:, 1:]
        self._pending[:, -1] = d2
        b = self.a
        self._var = b * late + -(b - 1.0) * self._var
        return self._var.copy()

    def run(self, ybar: np.ndarray, model_var: np.ndarray) -> np.ndarray:
        """Arrays (windows x samples) in; variances out, one column per sample."""
        from edge_agent.estimator.kernels import iir1  # the batch path only

        ybar = np.asarray(ybar, dtype=float)
        m = ybar.shape[1]
        if m == 0:
            return np.zeros((len(self.lags), 0))
        if self._hist is None:
            self._hist = np.repeat(ybar[:, :1], self._hist_n, axis=1)
        full = np.concatenate([self._hist, ybar], axis=1)
        h = self._hist_n
        d2 = np.empty_like(ybar)
        for k, lag in enumerate(self.lags):
            d = ybar[k] - full[k, h - lag : h - lag + m]
            d2[k] = 0.5 * np.minimum(d * d, self.clip2 * model_var[k])
        self._hist = full[:, -h:].copy()
        seq = np.concatenate([self._pending, d2], axis=1)
        late, self._pending = seq[:, :m], seq[:, m:].copy()
        b = self.a
        v = np.empty_like(late)
        for k in range(late.shape[0]):
            v[k], _ = iir1(b, 0.0, b - 1.0, late[k], (1.0 - b) * float(self._var[k]))
        self._var = v[:, -1].copy()
        return v
