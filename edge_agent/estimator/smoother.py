"""The reported mu: averaging that restarts where the change detector sees a change.

The detector decides the applicator from the fast estimate; the friction *map* wants
a quiet number. Between changes this stage averages the fast estimate over a growing
window (the running mean since the last change) up to ``memory_s`` (then exponential
forgetting); when the detector's state changes it restarts from the current fast
estimate. The chain restarts it when the detector enters or leaves LOW, so a
slippery patch shows at once and a steady stretch is averaged.
While the truck stands (no rolling wheel, no measurement) the last value is held.
"""

from __future__ import annotations

import math

import numpy as np


class RestartingAverage:
    """Running mean since the last restart, forgetting beyond ``memory_n`` samples."""

    def __init__(self, memory_n: int) -> None:
        if memory_n < 1:
            raise ValueError(f"memory_n must be >= 1; got {memory_n}")
        self.memory_n = int(memory_n)
        self._y = math.nan
        self._count = 0

    def reset(self) -> None:
        """Forget everything (the next sample restarts the mean)."""
        self._y = math.nan
        self._count = 0

    def step(self, x: float, restart: bool = False, hold: bool = False) -> float:
        """One fast estimate in; the reported mu out."""
        if hold:
            return self._y
        if restart or self._count == 0:
            self._count = 0
            self._y = x
        else:
            self._y += (x - self._y) / min(self._count + 1, self.memory_n)
        self._count += 1
        return self._y

    def run(
        self, x: np.ndarray, restart: np.ndarray | None = None, hold: np.ndarray | None = None
    ) -> np.ndarray:
        """Arrays in; the same numbers as :meth:`step` (vectorised between restarts)."""
        x = np.asarray(x, dtype=float)
        n = x.size
        out = np.empty(n)
        rs = np.zeros(n, dtype=bool) if restart is None else np.asarray(restart, dtype=bool)
        hs = np.zeros(n, dtype=bool) if hold is None else np.asarray(hold, dtype=bool)
        # pieces in which neither the restart flag nor the hold flag changes much:
        # cut at every restart and at every start/end of a hold
        edges = np.flatnonzero(rs | np.diff(np.concatenate([[False], hs])).astype(bool))
        bounds = [0, *edges.tolist(), n]
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=False):
            if hi <= lo:
                continue
            if hs[lo]:
                out[lo:hi] = self._y
                continue
            out[lo:hi] = self._average(x[lo:hi], bool(rs[lo]))
        return out

    def _average(self, x: np.ndarray, restart: bool) -> np.ndarray:
        """A piece without holds or further restarts."""
        n = x.size
        out = np.empty(n)
        k = 0
        if restart or self._count == 0:
            self._count, self._y = 1, float(x[0])
            out[0] = self._y
            k = 1
        # growing mean while count < memory: y_k = y_{k-1} + (x_k - y_{k-1}) / (count + 1)
        grow = max(0, min(n - k, self.memory_n - self._count))
        if grow:
            counts = self._count + np.arange(1, grow + 1)
            total = self._y * self._count + np.cumsum(x[k : k + grow])
            out[k : k + grow] = total / counts
            self._y, self._count = float(out[k + grow - 1]), self._count + grow
            k += grow
        if k < n:  # then exponential forgetting with 1/memory
            a = 1.0 / self.memory_n
            from edge_agent.estimator.kernels import iir1  # the batch path only

            y, _ = iir1(a, 0.0, a - 1.0, x[k:], (1.0 - a) * self._y)
            out[k:] = y
            self._y = float(y[-1])
            self._count += n - k
        return out
