"""Likelihood-ratio change detector (report §2.10, eq. 2.16-2.17).

The estimate y over a moving window of N samples is taken as Gaussian. Its maximum
likelihood parameters are the window mean and variance, theta = (ybar, s^2). The
restricted parameter theta_r fixes the mean at a friction level mu_r (with its own
maximum-likelihood variance s^2 + (ybar - mu_r)^2); then eq. 2.17 becomes

    Lambda = -2 (L(theta_r | y) - L(theta | y)) = N ln(1 + (ybar - mu_r)^2 / s^2)

The variance gets a floor ``sigma_floor^2`` (the estimate's noise on a steady
stretch, from calibration) so a very smooth window cannot make a tiny deviation
look significant. Two restricted levels are tested:

* ``mu_low``: the window is significantly *below* it -> state ``LOW`` (-1)
* ``mu_high``: the window is significantly *above* it -> state ``HIGH`` (+1)
* otherwise ``UNDECIDED`` (0).

A hypothesis test with threshold ``lambda_threshold`` decides significance.
"""

from __future__ import annotations

import math

import numpy as np

from edge_agent.estimator.noise import OnlineNoise
from edge_agent.estimator.window import MovingWeightedSum

LOW = -1
UNDECIDED = 0
HIGH = 1


def likelihood_ratio(ybar: np.ndarray, var: np.ndarray, mu_r: float, n: int) -> np.ndarray:
    """Eq. 2.17 for a Gaussian window of n samples, restricted mean mu_r."""
    return np.asarray(n * np.log1p((ybar - mu_r) ** 2 / var))


class LikelihoodRatioDetector:
    """Moving-window Gaussian likelihood-ratio test against two restricted means."""

    def __init__(
        self,
        window_n: int,
        mu_low: float,
        mu_high: float,
        lambda_threshold: float,
        sigma_floor: float,
    ) -> None:
        if window_n < 2:
            raise ValueError(f"window_n must be >= 2; got {window_n}")
        if mu_high < mu_low:
            raise ValueError(f"mu_high ({mu_high}) must be >= mu_low ({mu_low})")
        if sigma_floor <= 0:
            raise ValueError(f"sigma_floor must be > 0; got {sigma_floor}")
        self.window_n = int(window_n)
        self.mu_low = float(mu_low)
        self.mu_high = float(mu_high)
        self.lambda_threshold = float(lambda_threshold)
        self.var_floor = float(sigma_floor) ** 2
        w = np.full(self.window_n, 1.0 / self.window_n)
        self._mean = MovingWeightedSum(w)
        self._mean_sq = MovingWeightedSum(w)

    def reset(self) -> None:
        """Forget the window (after a gap in the samples)."""
        self._mean.reset()
        self._mean_sq.reset()

    def _decide(self, ybar: float, ysq: float, noise_var: float = 0.0) -> tuple[int, float]:
        var = max(ysq - ybar * ybar, self.var_floor, noise_var)
        n = self.window_n
        if ybar < self.mu_low:
            lam = n * math.log1p((ybar - self.mu_low) ** 2 / var)
            return (LOW if lam > self.lambda_threshold else UNDECIDED), -lam
        if ybar > self.mu_high:
            lam = n * math.log1p((ybar - self.mu_high) ** 2 / var)
            return (HIGH if lam > self.lambda_threshold else UNDECIDED), lam
        return UNDECIDED, 0.0

    def means_step(self, y: float) -> tuple[float, float]:
        """One estimate in; the window's mean and mean square."""
        return self._mean.step(y), self._mean_sq.step(y * y)

    def means_run(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """An array in; the window's mean and mean square per sample, as :meth:`means_step`."""
        y = np.asarray(y, dtype=float)
        return self._mean.run(y), self._mean_sq.run(y * y)

    def step(self, y: float, noise_var: float = 0.0) -> int:
        """One estimate in; LOW, UNDECIDED or HIGH out.

        ``noise_var`` is a model variance of the window mean at this moment (e.g. from
        the road's vibration); the larger of it, the floor and the window's own
        variance is used.
        """
        return self._decide(*self.means_step(y), noise_var)[0]

    def decide_run(
        self, ybar: np.ndarray, ysq: np.ndarray, noise_var: np.ndarray | None
    ) -> np.ndarray:
        """Window means and model variances in; one state per sample (int8)."""
        var = np.maximum(ysq - ybar * ybar, self.var_floor)
        if noise_var is not None:
            var = np.maximum(var, noise_var)
        n = self.window_n
        lam_low = likelihood_ratio(ybar, var, self.mu_low, n)
        lam_high = likelihood_ratio(ybar, var, self.mu_high, n)
        out = np.zeros(ybar.size, dtype=np.int8)
        out[(ybar < self.mu_low) & (lam_low > self.lambda_threshold)] = LOW
        out[(ybar > self.mu_high) & (lam_high > self.lambda_threshold)] = HIGH
        return out

    def run(self, y: np.ndarray, noise_var: np.ndarray | None = None) -> np.ndarray:
        """An array of estimates in; one state per sample (int8), same as :meth:`step`."""
        return self.decide_run(*self.means_run(y), noise_var)


def threshold_for(window_n: int, z: float) -> float:
    """Eq. 2.17's threshold for a window of n samples at a deviation of z sigma.

    Lambda > n ln(1 + z^2) exactly when |ybar - mu_r| > z sigma, so every window of a
    bank has the same odds of a false alarm for its own noise level.
    """
    return float(window_n * math.log1p(z * z))


class DetectorBank:
    """Likelihood-ratio detectors over several window lengths, each with its own noise.

    A big friction drop passes the shortest window almost at once; a small one (packed
    snow just under the threshold) needs a longer window whose mean is quieter; a brief
    dip (a bump lifting the wheel) is averaged away by the long windows and is too small
    for the short ones. The bank says LOW when any window says LOW, HIGH when the
    longest says HIGH and none says LOW. A window votes only once it holds ``window_n``
    samples since the start or a gap: before that its mean is mostly the first sample's
    padding, and a long window would claim its full evidence from one sample. The noise
    sigma of each window mean is
    ``rel_noise[k] * mu_low * vibration`` (multiplicative: the force's vibration scales
    with mu, eq. 2.2), ``vibration`` being the road's vibration level relative to the
    calibration run. While the chain feeds its accelerometer-free fallback estimate
    (``fallback`` true) the fallback's own ``fallback_rel_noise`` is used instead.

    **Sign test.** Beside the windows, the bank says LOW when at least ``sign_share`` of
    the last ``sign_window_n`` estimates were below ``mu_low``: the share's distance to the
    threshold, not the mean's, so it needs no noise level and ignores how deep a dip
    goes. A landing's dip (~0.1 s) cannot fill it; a long patch under a noisy estimate
    (a rough road, where the mean-based windows need a margin of several times 0.1) does,
    as soon as the estimate sits mostly below the threshold for that long.
    ``sign_window_n`` 0: no sign test. While ``unloaded`` is true (the wheel was just in
    the air: the force says nothing about mu and the estimate dips) the windows cannot
    say LOW; the sign test still can, which on a road where the wheel hops all the time
    is what finds the ice.
    """

    def __init__(
        self,
        windows_n: tuple[int, ...],
        rel_noise: tuple[float, ...],
        mu_low: float,
        mu_high: float,
        z: float,
        sigma_floor: float = 0.005,
        fallback_rel_noise: tuple[float, ...] | None = None,
        online: OnlineNoise | None = None,
        online_gain: float = 1.0,
        sign_window_n: int = 0,
        sign_share: float = 0.8,
    ) -> None:
        if len(windows_n) != len(rel_noise) or not windows_n:
            raise ValueError(
                f"windows_n and rel_noise need the same non-zero length; got "
                f"{len(windows_n)} and {len(rel_noise)}"
            )
        if fallback_rel_noise is not None and len(fallback_rel_noise) != len(windows_n):
            raise ValueError(
                f"fallback_rel_noise needs {len(windows_n)} values; got {len(fallback_rel_noise)}"
            )
        self.rel_noise = tuple(float(r) for r in rel_noise)
        self.fallback_rel_noise = (
            self.rel_noise
            if fallback_rel_noise is None
            else tuple(float(r) for r in fallback_rel_noise)
        )
        self.mu_low = float(mu_low)
        self.detectors = [
            LikelihoodRatioDetector(n, mu_low, mu_high, threshold_for(n, z), sigma_floor)
            for n in windows_n
        ]
        self.online = online
        self.online_gain = float(online_gain)
        if sign_window_n < 0 or not 0.0 < sign_share <= 1.0:
            raise ValueError(
                f"sign test needs sign_window_n >= 0 and 0 < sign_share <= 1; got "
                f"{sign_window_n} and {sign_share}"
            )
        self.sign_window_n = int(sign_window_n)
        # counts of samples below mu_low: integers, exact in step() and run() alike
        self._sign_count = float(sign_share) * self.sign_window_n
        self._below = (
            MovingWeightedSum(np.ones(self.sign_window_n)) if self.sign_window_n > 0 else None
        )
        self._filled = 0  # samples since the start or the last reset

    def reset(self) -> None:
        """Forget all windows (after a gap: the online noise keeps its estimate)."""
        self._filled = 0
        for d in self.detectors:
            d.reset()
        if self._below is not None:
            self._below.reset()
        if self.online is not None:
            self.online.restart_reference()

    def step(
        self, y: float, vibration: float = 1.0, fallback: bool = False, unloaded: bool = False
    ) -> int:
        """One estimate and the vibration level in; LOW, UNDECIDED or HIGH out."""
        rel = self.fallback_rel_noise if fallback else self.rel_noise
        means = [d.means_step(y) for d in self.detectors]
        model = [(r * self.mu_low * vibration) ** 2 for r in rel]
        if self.online is not None:
            measured = self.online.step(np.array([m for m, _ in means]), np.array(model))
            g = self.online_gain
            model = [max(a, g * float(b)) for a, b in zip(model, measured, strict=True)]
        self._filled += 1
        # a window decides once it holds its own samples, not the first one's padding
        states = [
            d._decide(m, sq, v)[0] if self._filled >= d.window_n else UNDECIDED
            for d, (m, sq), v in zip(self.detectors, means, model, strict=True)
        ]
        if self._below is not None:
            below = self._below.step(1.0 if y < self.mu_low else 0.0)
            if self._filled >= self.sign_window_n and below >= self._sign_count:
                return LOW
        if LOW in states:
            return UNDECIDED if unloaded else LOW
        return HIGH if states[-1] == HIGH else UNDECIDED

    def run(
        self,
        y: np.ndarray,
        vibration: np.ndarray | None = None,
        fallback: np.ndarray | None = None,
        unloaded: np.ndarray | None = None,
    ) -> np.ndarray:
        """Arrays in; one state per sample, as :meth:`step`."""
        y = np.asarray(y, dtype=float)
        v = np.ones(y.size) if vibration is None else np.asarray(vibration, dtype=float)
        fb = None if fallback is None else np.asarray(fallback, dtype=bool)
        if fb is not None and not fb.any():
            fb = None
        means = [d.means_run(y) for d in self.detectors]
        model = np.stack(
            [
                ((r if fb is None else np.where(fb, rf, r)) * self.mu_low * v) ** 2
                for r, rf in zip(self.rel_noise, self.fallback_rel_noise, strict=True)
            ]
        )
        if self.online is not None:
            measured = self.online.run(np.stack([m for m, _ in means]), model)
            model = np.maximum(model, self.online_gain * measured)
        filled = self._filled + np.arange(1, y.size + 1)
        self._filled += y.size
        states = np.stack(
            [
                np.where(filled >= d.window_n, d.decide_run(m, sq, var), UNDECIDED)
                for d, (m, sq), var in zip(self.detectors, means, model, strict=True)
            ]
        )
        out = np.where(states[-1] == HIGH, HIGH, UNDECIDED).astype(np.int8)
        low = (states == LOW).any(axis=0)
        out[low] = LOW
        if unloaded is not None:
            out[low & np.asarray(unloaded, dtype=bool)] = UNDECIDED
        if self._below is not None:
            below = self._below.run((y < self.mu_low).astype(float))
            out[(filled >= self.sign_window_n) & (below >= self._sign_count)] = LOW
        return out
