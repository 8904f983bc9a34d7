"""Biased quadratic mean filter (report §2.13, eq. 2.18-2.22).

    y_j = -sqrt( sum_i w_i (x_i + K)^2 / sum_i w_i ) - K            (eq. 2.20)
        = -sqrt( sigma_j^2 + (mu_j + K)^2 ) - K                    (eq. 2.21)

with Hann weights w over the last ``m`` samples (the report averages its windows
with a Hann weighting), mu_j and sigma_j^2 the weighted mean and variance of the
window. The bias K couples the variance of the force to its mean: when a bump
shakes the wheel loose, the variance rises while the mean force falls, and the
filter adds the two back together. No accelerometer is needed, which makes this
the fallback when the accelerometer fails.

Sign convention as in the report: the force x is negative (the chain feeds
x = -mu_instantaneous), so the output is negative too.
"""

from __future__ import annotations

import math

import numpy as np

from edge_agent.estimator import design
from edge_agent.estimator.window import MovingWeightedSum


def hann_weights(m: int) -> np.ndarray:
    """Hann weights for an m-sample window, normalised to sum 1 (no zero end points)."""
    if m < 1:
        raise ValueError(f"window length m must be >= 1; got {m}")
    w = design.hann(m + 2)[1:-1]
    return np.asarray(w / w.sum(), dtype=float)


class BiasedQuadraticMeanFilter:
    """Hann-weighted moving RMS with bias K (eq. 2.20); ``K=0`` is the plain QMF (2.18)."""

    def __init__(self, window_n: int, bias_k: float) -> None:
        self.window_n = int(window_n)
        self.bias_k = float(bias_k)
        self._sum = MovingWeightedSum(hann_weights(self.window_n))

    def reset(self) -> None:
        """Forget the window."""
        self._sum.reset()

    def step(self, x: float) -> float:
        """One sample in, the filter output for the window ending here out."""
        k = self.bias_k
        s = self._sum.step((x + k) * (x + k))
        return -math.sqrt(max(s, 0.0)) - k

    def run(self, x: np.ndarray) -> np.ndarray:
        """An array in, one output per sample; the same numbers as :meth:`step`."""
        k = self.bias_k
        xk = np.asarray(x, dtype=float) + k
        s = self._sum.run(xk * xk)
        return np.asarray(-np.sqrt(np.maximum(s, 0.0)) - k)
