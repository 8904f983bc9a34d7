"""Causal moving windows shared by the windowed stages (BQMF, detector, xcorr).

A window of ``n`` samples ending at the current sample. Before ``n`` samples have
been seen the window is padded with the first sample, which depends only on the
past and keeps every stage causal. ``step`` and ``run`` compute the same weighted
sums (``run`` through a compiled loop, :func:`kernels.fir_loop`, with the past
samples as its state, so chunks can be fed one after the other).
"""

from __future__ import annotations

import numpy as np


class _WindowHistory:
    """The last ``n`` samples, newest first, padded with the first one (shared state)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self._hist: np.ndarray | None = None  # newest first, length n

    def reset(self) -> None:
        """Forget the history; the next sample pads the window again."""
        self._hist = None

    def _push(self, x: float) -> np.ndarray:
        """One sample in; the window, newest first."""
        if self._hist is None:
            self._hist = np.full(self.n, x, dtype=float)
        else:
            self._hist[1:] = self._hist[:-1]
            self._hist[0] = x
        return self._hist

    def _extend(self, x: np.ndarray) -> np.ndarray:
        """An array in (non-empty); the ``n - 1`` past samples, oldest first, then ``x``."""
        if self._hist is None:
            self._hist = np.full(self.n, x[0], dtype=float)
        past = self._hist
        ext = np.concatenate([past[: self.n - 1][::-1], x])
        if x.size >= self.n:
            self._hist = x[::-1][: self.n].copy()
        else:
            self._hist = np.concatenate([x[::-1], past[: self.n - x.size]])
        return ext


class MovingWeightedSum(_WindowHistory):
    """sum_k w[k] x(n - k) over the last ``len(w)`` samples, with state."""

    def __init__(self, weights: np.ndarray) -> None:
        w = np.asarray(weights, dtype=float)
        if w.ndim != 1 or w.size < 1:
            raise ValueError(f"weights must be a non-empty 1-D array; got shape {w.shape}")
        super().__init__(w.size)
        self.weights = w
        self._uniform = bool(np.all(w == w[0]))  # a moving mean: a running sum in run()

    def step(self, x: float) -> float:
        """Add one sample and return the weighted sum over the window."""
        return float(np.dot(self.weights, self._push(x)))

    def run(self, x: np.ndarray) -> np.ndarray:
        """Add an array of samples; one weighted sum per sample."""
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        ext = self._extend(x)
        if self.n > 1:
            from edge_agent.estimator import kernels  # the batch path only

            y = np.empty(x.size)
            if self._uniform:
                kernels.boxcar_loop(float(self.weights[0]), self.n, ext, y)
            else:
                kernels.fir_loop(self.weights, ext, y)
        else:
            y = self.weights[0] * x
        return np.asarray(y, dtype=float)


class MovingMin(_WindowHistory):
    """The smallest of the last ``n`` samples, with state (padded like the sums above)."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1; got {n}")
        super().__init__(n)

    def step(self, x: float) -> float:
        """Add one sample and return the window's minimum."""
        return float(self._push(x).min())

    def run(self, x: np.ndarray) -> np.ndarray:
        """Add an array of samples; one minimum per sample, as :meth:`step`."""
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        ext = self._extend(x)
        return np.asarray(np.lib.stride_tricks.sliding_window_view(ext, self.n).min(axis=1))
