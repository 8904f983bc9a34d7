"""Cross-correlation vibration canceller (report §2.8, eq. 2.3-2.5).

Over a moving window of W samples the correlation coefficient between the force d
and the accelerometer u shifted by p samples is (eq. 2.4)

    C(p) = sigma_ud(p) / sqrt(sigma_uu(p) sigma_dd),   p in P = {-3..3}   (eq. 2.3)

and the best delay p* maximises it (eq. 2.5; we maximise |C| because the mounting
decides the sign of the coupling). The shifted accelerometer, scaled by a constant
calibrated on asphalt, is added to the force: d(n) + c u(n - p*).

Causality: a negative delay needs u(n + 3), so the output at sample n is the
cancelled force of sample n - max(P) (3 samples = 12 ms at 250 Hz late).
"""

from __future__ import annotations

import numpy as np

from edge_agent.estimator.window import MovingWeightedSum

DELAYS_DEFAULT = (-3, -2, -1, 0, 1, 2, 3)


class XcorrCanceller:
    """Moving-window best-delay correlation canceller with a constant scale ``scale``."""

    def __init__(
        self, window_n: int, scale: float, delays: tuple[int, ...] = DELAYS_DEFAULT
    ) -> None:
        if window_n < 2:
            raise ValueError(f"window_n must be >= 2; got {window_n}")
        self.window_n = int(window_n)
        self.scale = float(scale)
        self.delays = tuple(int(p) for p in delays)
        self.lag = max(self.delays)  # output lag in samples
        self._span = self.lag - min(self.delays)  # u history needed beyond the window
        w = np.full(self.window_n, 1.0 / self.window_n)
        # moving means of d, d^2 (delayed by `lag`) and of u_p, u_p^2, d*u_p per delay
        self._sums = [MovingWeightedSum(w) for _ in range(2 + 3 * len(self.delays))]
        self._d_hist: np.ndarray | None = None  # last lag+1 force samples, newest first
        self._u_hist: np.ndarray | None = None  # last span+1 accelerometer samples

    def reset(self) -> None:
        """Forget all history (after a gap)."""
        for s in self._sums:
            s.reset()
        self._d_hist = None
        self._u_hist = None

    def _choose(self, m: np.ndarray, u_now: np.ndarray) -> np.ndarray:
        """From moving means (rows as in ``_sums``) choose the delay, return u(n - p*)."""
        n_p = len(self.delays)
        md, mdd = m[0], m[1]
        mu, muu, mdu = m[2 : 2 + n_p], m[2 + n_p : 2 + 2 * n_p], m[2 + 2 * n_p :]
        var_d = np.maximum(mdd - md * md, 0.0)
        var_u = np.maximum(muu - mu * mu, 0.0)
        cov = mdu - md * mu
        # a (near-)constant window has no correlation; the relative floor keeps the
        # rounding of the batch and streaming sums from breaking that tie differently
        live = (var_d > 1e-9 * (mdd + 1e-300)) & (var_u > 1e-9 * (muu + 1e-300))
        denom = np.sqrt(var_u * var_d)  # 0 where tiny variances underflow: no correlation
        c = np.divide(np.abs(cov), denom, out=np.zeros_like(denom), where=live & (denom > 0.0))
        best = np.argmax(c, axis=0)
        return np.take_along_axis(u_now, best[None, ...], axis=0)[0]

    def step(self, d: float, u: float) -> float:
        """One sample of force and accelerometer; the cancelled force ``lag`` samples ago."""
        if self._d_hist is None or self._u_hist is None:
            self._d_hist = np.full(self.lag + 1, d)
            self._u_hist = np.full(self._span + 1, u)
        else:
            self._d_hist[1:] = self._d_hist[:-1]
            self._d_hist[0] = d
            self._u_hist[1:] = self._u_hist[:-1]
            self._u_hist[0] = u
        dl = float(self._d_hist[self.lag])  # d(n - lag)
        # u(n - lag - p) is _u_hist[lag + p]
        up = np.array([self._u_hist[self.lag + p] for p in self.delays])
        vals = [dl, dl * dl, *up.tolist(), *(up * up).tolist(), *(dl * up).tolist()]
        m = np.array([s.step(v) for s, v in zip(self._sums, vals, strict=True)])
        chosen = self._choose(m[:, None], up[:, None])[0]
        return dl + self.scale * float(chosen)

    def run(self, d: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Arrays in; the same numbers as :meth:`step` per sample."""
        d = np.asarray(d, dtype=float)
        u = np.asarray(u, dtype=float)
        if d.size == 0:
            return d.copy()
        if self._d_hist is None or self._u_hist is None:
            self._d_hist = np.full(self.lag + 1, d[0])
            self._u_hist = np.full(self._span + 1, u[0])
        d_ext = np.concatenate([self._d_hist[: self.lag][::-1], d])  # oldest first
        u_ext = np.concatenate([self._u_hist[: self._span][::-1], u])
        n = d.size
        dl = d_ext[:n]  # d(n - lag) for each new n
        span = self._span
        up = np.stack(
            [u_ext[span - (self.lag + p) : span - (self.lag + p) + n] for p in self.delays]
        )
        vals = [dl, dl * dl, *up, *(up * up), *(dl * up)]
        m = np.stack([s.run(v) for s, v in zip(self._sums, vals, strict=True)])
        chosen = self._choose(m, up)
        self._d_hist = d_ext[::-1][: self.lag + 1].copy()
        self._u_hist = u_ext[::-1][: span + 1].copy()
        return np.asarray(dl + self.scale * chosen)
