"""Scoring against the truth: latency, misses, false alarms, steady-stretch error."""

from __future__ import annotations

import numpy as np
import pytest

from edge_agent.estimator import Decision
from frictionlab.validation.metrics import Truth, low_patches, score, steady_mask


def _truth() -> Truth:
    t = np.arange(0, 30, 0.004)
    mu = np.full(t.size, 0.85)
    mu[(t >= 10) & (t < 12)] = 0.2
    mu[(t >= 20) & (t < 21)] = 0.15
    return Truth(t=t, mu=mu, speed_mps=np.full(t.size, 13.4))


def test_patches_are_where_true_mu_is_below_threshold() -> None:
    p = low_patches(_truth(), 0.4)
    assert [(round(x.t_start, 3), round(x.t_end, 3)) for x in p] == [(10.0, 12.0), (20.0, 21.0)]
    assert p[1].mu_min == pytest.approx(0.15)


def test_latency_miss_and_false_alarm() -> None:
    tr = _truth()
    sw = [Decision(10.09, True), Decision(12.6, False), Decision(25.0, True), Decision(25.5, False)]
    sc = score(tr, tr.t, tr.mu, sw, 0.4)
    assert sc.latencies_s[0] == pytest.approx(0.09)
    assert sc.latencies_s[1] is None and sc.misses == 1  # nothing during the second patch
    assert sc.false_alarms == 1 and sc.false_alarm_times == [25.0]
    assert sc.steady_mae == pytest.approx(0.0)


def test_already_on_counts_as_zero_latency_and_early_switch_is_not_false() -> None:
    tr = _truth()
    sw = [Decision(9.85, True)]  # 0.15 s early: on the transition ramp; then never off
    sc = score(tr, tr.t, tr.mu, sw, 0.4)
    assert sc.latencies_s[0] == pytest.approx(-0.15)
    assert sc.latencies_s[1] == pytest.approx(0.0)  # on since 9.85 s, never off
    assert sc.false_alarms == 0


def test_steady_error_skips_transitions_and_the_start() -> None:
    tr = _truth()
    t = np.arange(0, 30, 0.02)
    mu = np.interp(t, tr.t, tr.mu) + 0.03
    mask = steady_mask(tr, t)
    assert not mask[t < 3.0].any()
    assert not mask[(t >= 10) & (t < 11.0)].any() and mask[(t >= 11.0) & (t < 12)].all()
    sc = score(tr, t, mu, [], 0.4)
    assert sc.steady_mae == pytest.approx(0.03)
    assert sc.steady_sigma == pytest.approx(0.0, abs=1e-9)
