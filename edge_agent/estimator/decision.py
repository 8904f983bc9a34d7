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
class Decision:
    """A change of the estimator's treat / don't-treat decision at sample time ``t`` (s).

    What ``edge-agent replay`` writes to ``events.csv`` (run-log-v1.md); not the truck's
    applicator command, which the controller derives from it (``edge_agent.control``).
    """

    t: float
    on: bool


class ApplicatorDecision:
    """Hysteresis + minimum on-time state machine."""

    def __init__(self, min_on_s: float = 0.5, min_off_s: float = 0.0) -> None:
        self.min_on_s = float(min_on_s)
        self.min_off_s = float(min_off_s)
        self.on = False
        self._since_t = -np.inf

    def step(self, t: float, state: int) -> Decision | None:
        """Feed one detector state at time t; returns the decision change made, if any."""
        if not self.on:
            if state == LOW and t - self._since_t >= self.min_off_s:
                self.on = True
                self._since_t = t
                return Decision(t, True)
        elif state == HIGH and t - self._since_t >= self.min_on_s:
            self.on = False
            self._since_t = t
            return Decision(t, False)
        return None

    def run(self, t: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, list[Decision]]:
        """Arrays in; the on/off command per sample and the decisions, as :meth:`step`."""
        t = np.asarray(t, dtype=float)
        state = np.asarray(state)
        on = np.zeros(t.size, dtype=bool)
        decisions: list[Decision] = []
        # jump from switch to switch: when off only LOW samples matter, when on only
        # HIGH samples once the minimum time has passed
        low_idx = np.flatnonzero(state == LOW)
        high_idx = np.flatnonzero(state == HIGH)
        pos = 0
        while pos < t.size:
            wait_s = self.min_on_s if self.on else self.min_off_s
            earliest = max(pos, int(np.searchsorted(t, self._since_t + wait_s, side="left")))
            cand = high_idx if self.on else low_idx
            j = int(np.searchsorted(cand, earliest, side="left"))
            if j >= cand.size:
                on[pos:] = self.on
                break
            k = int(cand[j])
            on[pos:k] = self.on
            sw = self.step(float(t[k]), int(state[k]))
            if sw is not None:
                decisions.append(sw)
            on[k] = self.on
            pos = k + 1
        return on, decisions
