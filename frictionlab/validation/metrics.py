"""Scoring an estimator's output against the simulator's truth (pure functions).

* A *patch* is a stretch where the true mu at the wheel is below the threshold.
* *Detection latency* of a patch: the first ``applicator_on`` from ``EARLY_S`` before
  the moment true mu crosses below the threshold until the patch ends, minus that
  moment (negative when the estimate crossed a little early on the transition ramp;
  zero when the applicator was already on). No such switch: a *miss*.
* A *false alarm*: an ``applicator_on`` that belongs to no patch.
* *Steady-stretch error*: |mu - mu_true| where the true mu has not changed for
  ``STEADY_S`` before the sample (and not in the first ``SETTLE_S`` of the run).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from edge_agent.estimator import Decision

EARLY_S = 0.3
STEADY_S = 1.0
SETTLE_S = 3.0


@dataclass(frozen=True)
class Truth:
    """The wheel's truth from the simulator's truth.csv (arrays at the sample rate)."""

    t: np.ndarray
    mu: np.ndarray
    speed_mps: np.ndarray
    surface: tuple[str, ...] = ()
    """Surface name per sample (the simulator's), empty when unknown."""


@dataclass(frozen=True)
class Patch:
    """Where true mu is below the threshold: [t_start, t_end) s, speed at the start."""

    t_start: float
    t_end: float
    speed_mps: float
    mu_min: float
    surface: str = ""
    """The surface where the patch is most slippery (e.g. ``hard_ice``)."""

    @property
    def is_ice(self) -> bool:
        return "ice" in self.surface


@dataclass
class Score:
    """One scenario x one method."""

    patches: list[Patch] = field(default_factory=list)
    latencies_s: list[float | None] = field(default_factory=list)
    false_alarms: int = 0
    false_alarm_times: list[float] = field(default_factory=list)
    steady_mae: float = float("nan")
    steady_sigma: float = float("nan")
    steady_samples: int = 0

    @property
    def misses(self) -> int:
        return sum(1 for lat in self.latencies_s if lat is None)


def low_patches(truth: Truth, threshold: float) -> list[Patch]:
    """The stretches where the true mu is below ``threshold``."""
    low = truth.mu < threshold
    if not low.any():
        return []
    edges = np.diff(np.concatenate([[0], low.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    out = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        t_end = float(truth.t[e]) if e < truth.t.size else float(truth.t[-1])
        k = s + int(np.argmin(truth.mu[s:e]))
        surface = truth.surface[k] if truth.surface else ""
        out.append(
            Patch(float(truth.t[s]), t_end, float(truth.speed_mps[s]), float(truth.mu[k]), surface)
        )
    return out


def steady_mask(truth: Truth, t: np.ndarray) -> np.ndarray:
    """True at times ``t`` whose true mu has been constant for ``STEADY_S`` before."""
    changed = np.concatenate([[False], np.abs(np.diff(truth.mu)) > 1e-9])
    t_change = np.where(changed, truth.t, -np.inf)
    last_change = np.maximum.accumulate(t_change)
    i = np.clip(np.searchsorted(truth.t, t, side="right") - 1, 0, truth.t.size - 1)
    settled = t >= truth.t[0] + SETTLE_S
    return np.asarray((t - last_change[i] >= STEADY_S) & settled & (t <= truth.t[-1]))


def truth_at(truth: Truth, t: np.ndarray) -> np.ndarray:
    """The true mu at times ``t`` (the sample at or before each)."""
    i = np.clip(np.searchsorted(truth.t, t, side="right") - 1, 0, truth.t.size - 1)
    return np.asarray(truth.mu[i])


def score(
    truth: Truth, t: np.ndarray, mu: np.ndarray, decisions: list[Decision], threshold: float
) -> Score:
    """Score one replay (mu at times t, the applicator decisions) against the truth."""
    patches = low_patches(truth, threshold)
    ons = [s.t for s in decisions if s.on]
    offs = [s.t for s in decisions if not s.on]
    used: set[int] = set()
    latencies: list[float | None] = []
    for p in patches:
        # already on when the patch starts (a switch-on before, no switch-off since)?
        last_on = max((x for x in ons if x < p.t_start - EARLY_S), default=None)
        if last_on is not None and not any(last_on < x <= p.t_start for x in offs):
            latencies.append(0.0)
            continue
        hit = [k for k, x in enumerate(ons) if p.t_start - EARLY_S <= x < p.t_end]
        if hit:
            used.update(hit)
            latencies.append(ons[hit[0]] - p.t_start)
        else:
            latencies.append(None)
    false_times = [
        x
        for k, x in enumerate(ons)
        if k not in used and not any(p.t_start - EARLY_S <= x < p.t_end for p in patches)
    ]
    sc = Score(patches=patches, latencies_s=latencies, false_alarms=len(false_times))
    sc.false_alarm_times = false_times
    ok = np.isfinite(mu)
    steady = steady_mask(truth, t) & ok
    if steady.any():
        err = mu[steady] - truth_at(truth, t[steady])
        sc.steady_mae = float(np.mean(np.abs(err)))
        sc.steady_sigma = float(np.std(err))
        sc.steady_samples = int(steady.sum())
    return sc
