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
        """Arrays in; the same numbers as :meth:`step`."""
        xs = np.asarray(x, dtype=float).tolist()
        n = len(xs)
        rs = [False] * n if restart is None else np.asarray(restart, dtype=bool).tolist()
        hs = [False] * n if hold is None else np.asarray(hold, dtype=bool).tolist()
        out = [0.0] * n
        y, count, mem = self._y, self._count, self.memory_n
        for k in range(n):
            if not hs[k]:
                if rs[k] or count == 0:
                    count = 0
                    y = xs[k]
                else:
                    y += (xs[k] - y) / min(count + 1, mem)
                count += 1
            out[k] = y
        self._y, self._count = y, count
        return np.asarray(out)
