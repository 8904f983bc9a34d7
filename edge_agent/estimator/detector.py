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

    def _decide(self, ybar: float, ysq: float) -> tuple[int, float]:
        var = max(ysq - ybar * ybar, self.var_floor)
        n = self.window_n
        if ybar < self.mu_low:
            lam = n * math.log1p((ybar - self.mu_low) ** 2 / var)
            return (LOW if lam > self.lambda_threshold else UNDECIDED), -lam
        if ybar > self.mu_high:
            lam = n * math.log1p((ybar - self.mu_high) ** 2 / var)
            return (HIGH if lam > self.lambda_threshold else UNDECIDED), lam
        return UNDECIDED, 0.0

    def step(self, y: float) -> int:
        """One estimate in; LOW, UNDECIDED or HIGH out."""
        return self._decide(self._mean.step(y), self._mean_sq.step(y * y))[0]

    def run(self, y: np.ndarray) -> np.ndarray:
        """An array of estimates in; one state per sample (int8), same as :meth:`step`."""
        y = np.asarray(y, dtype=float)
        ybar = self._mean.run(y)
        var = np.maximum(self._mean_sq.run(y * y) - ybar * ybar, self.var_floor)
        n = self.window_n
        lam_low = likelihood_ratio(ybar, var, self.mu_low, n)
        lam_high = likelihood_ratio(ybar, var, self.mu_high, n)
        out = np.zeros(y.size, dtype=np.int8)
        out[(ybar < self.mu_low) & (lam_low > self.lambda_threshold)] = LOW
        out[(ybar > self.mu_high) & (lam_high > self.lambda_threshold)] = HIGH
        return out
