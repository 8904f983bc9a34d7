"""Applicator decision: the detector's LOW/HIGH states to on/off commands.

On when the detector says the friction is significantly below the threshold, off
when it is significantly above threshold + hysteresis (the detector's two
restricted levels) *and* the applicator has been on for at least ``min_on_s``.
The minimum on-time and the hysteresis band keep noise from chattering the
applicator. Times are sample times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edge_agent.estimator.detector import HIGH, LOW


@dataclass(frozen=True)
class Switch:
    """A change of the applicator command at sample time ``t`` (s)."""

    t: float
    on: bool


class ApplicatorDecision:
    """Hysteresis + minimum on-time state machine."""

    def __init__(self, min_on_s: float = 0.5, min_off_s: float = 0.0) -> None:
        self.min_on_s = float(min_on_s)
        self.min_off_s = float(min_off_s)
        self.on = False
        self._since_t = -np.inf

    def step(self, t: float, state: int) -> Switch | None:
        """Feed one detector state at time t; returns the switch made, if any."""
        if not self.on:
            if state == LOW and t - self._since_t >= self.min_off_s:
                self.on = True
                self._since_t = t
                return Switch(t, True)
        elif state == HIGH and t - self._since_t >= self.min_on_s:
            self.on = False
            self._since_t = t
            return Switch(t, False)
        return None

    def run(self, t: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, list[Switch]]:
        """Arrays in; the on/off command per sample and the switches, as :meth:`step`."""
        t = np.asarray(t, dtype=float)
        state = np.asarray(state)
        on = np.zeros(t.size, dtype=bool)
        switches: list[Switch] = []
        # only samples where the state could flip the command need the state machine
        candidates = np.flatnonzero(state != 0)
        last = 0
        for k in candidates.tolist():
            on[last:k] = self.on
            sw = self.step(float(t[k]), int(state[k]))
            if sw is not None:
                switches.append(sw)
            last = k
        on[last:] = self.on
        if candidates.size:
            # sample `last` itself carries the state after its own step
            on[candidates[-1]] = self.on
        return on, switches
