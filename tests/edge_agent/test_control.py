"""The applicator controller: distance scheduling, landing, advisories, chatter, override."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from domain.units import UnitSystem
from domain.vocabulary import ApplicatorKind, ApplicatorReason
from edge_agent.control import (
    Advisory,
    ApplicatorController,
    ControlInput,
    ControllerConfig,
    FinishedPatch,
    KnownIceAhead,
    LandingModel,
    ManualMode,
    Switch,
    Zone,
)

RATE_HZ = 250.0
MPH = 0.44704


def zv(delay_s: float = 0.25, length_m: float = 6.0) -> LandingModel:
    return LandingModel(length_m, ApplicatorKind.ZERO_VELOCITY, delay_s)


@dataclass
class Drive:
    switches: list[Switch] = field(default_factory=list)
    advisories: list[Advisory | KnownIceAhead] = field(default_factory=list)
    finished: list[FinishedPatch] = field(default_factory=list)
    on: list[bool] = field(default_factory=list)
    t: list[float] = field(default_factory=list)


def drive(
    ctl: ApplicatorController,
    speed_mps: float,
    length_m: float,
    truth_low: tuple[tuple[float, float], ...] = (),
    detection_delay_s: float = 0.0,
    zones: tuple[Zone, ...] = (),
    manual: dict[int, ManualMode] | None = None,
) -> Drive:
    """Constant speed; the wheel decides 'low' ``detection_delay_s`` after it enters a patch."""
    out = Drive()
    n = int(length_m / speed_mps * RATE_HZ)
    mode = ManualMode.AUTO
    for i in range(n):
        t = i / RATE_HZ
        s = speed_mps * t
        s_seen = speed_mps * (t - detection_delay_s)
        low = any(a <= s_seen < b for a, b in truth_low)
        if manual and i in manual:
            mode = manual[i]
        res = ctl.step(ControlInput(t, s, speed_mps, low, segments=zones, manual=mode))
        out.switches += res.switches
        out.advisories += res.advisories
        out.finished += res.finished
        out.on.append(res.command.on)
        out.t.append(t)
    return out


def landed(d: Drive) -> list[tuple[float, float]]:
    """Landing stretches predicted from the switches (constant speed)."""
    ons = [s.landing_m for s in d.switches if s.on]
    offs = [s.landing_m for s in d.switches if not s.on]
    return list(zip(ons, offs, strict=False))


def test_landing_model_throw_and_cover_speed() -> None:
    conv = LandingModel(6.0, ApplicatorKind.CONVENTIONAL, 0.25, drop_height_m=1.0)
    t_fall = math.sqrt(2 * 1.0 / 9.80665)
    np.testing.assert_allclose(conv.throw_m(10.0), 10.0 * t_fall, rtol=1e-12)
    assert zv().throw_m(10.0) == 0.0
    np.testing.assert_allclose(zv().landing_m(100.0, 10.0), 100.0 - 6.0 + 2.5, rtol=1e-12)
    np.testing.assert_allclose(conv.landing_m(100.0, 10.0), 100.0 - 6.0 + 10 * (0.25 + t_fall))
    # report §3.5: with ~150 ms detection the zero-velocity system covers up to ~25 mph
    speed = zv(delay_s=0.387).cover_speed_mps(detection_delay_s=0.15)
    assert 24.5 < speed / MPH < 25.5
    with pytest.raises(ValueError, match="delay_s"):
        LandingModel(6.0, ApplicatorKind.ZERO_VELOCITY, -0.1)


@pytest.mark.parametrize(
    ("kind", "speed_mph"),
    [(ApplicatorKind.ZERO_VELOCITY, 20.0), (ApplicatorKind.CONVENTIONAL, 12.0)],
)
def test_patch_covered_from_its_first_metre(kind: ApplicatorKind, speed_mph: float) -> None:
    v = speed_mph * MPH
    model = LandingModel(6.0, kind, 0.25)
    assert v < model.cover_speed_mps(0.1)
    ctl = ApplicatorController(ControllerConfig(model, detection_delay_s=0.1, min_on_s=0.0))
    d = drive(ctl, v, 260.0, truth_low=((100.0, 130.0),), detection_delay_s=0.1)
    assert not d.advisories
    [(a, b)] = landed(d)
    assert a <= 100.0 and b >= 130.0
    # no salt wasted far outside the patch: pre_m before it; after it, the decision's
    # delay at the end (not back-dated, to be safe) and post_m
    assert a > 100.0 - 0.5 - v / RATE_HZ - 1e-9
    assert b < 130.0 + v * 0.1 + 0.5 + 2 * v / RATE_HZ
    [fin] = d.finished
    np.testing.assert_allclose(fin.start_m, 100.0, atol=2 * v / RATE_HZ)
    np.testing.assert_allclose(fin.end_m, 130.0 + v * 0.1, atol=2 * v / RATE_HZ)
    assert fin.untreated_m == 0.0
    assert ctl.untreated_m == 0.0
    assert d.switches[0].reason is ApplicatorReason.FRICTION


def test_slow_truck_waits_for_the_applicator_to_reach_the_patch() -> None:
    ctl = ApplicatorController(ControllerConfig(zv(), min_on_s=0.0, pre_m=0.0))
    d = drive(ctl, 5.0, 200.0, truth_low=((100.0, 110.0),))
    on = d.switches[0]
    # the wheel is at 100 m when it finds the ice, the applicator 6 m behind: wait
    assert on.s_m > 100.0 + 6.0 - 5.0 * 0.25 - 0.05
    np.testing.assert_allclose(on.landing_m, 100.0, atol=5.0 / RATE_HZ + 1e-9)


def test_too_fast_gives_advisory_and_counts_untreated_metres() -> None:
    model = zv(delay_s=0.387)
    ctl = ApplicatorController(ControllerConfig(model, detection_delay_s=0.15, min_on_s=0.0))
    v = 50 * MPH
    d = drive(ctl, v, 300.0, truth_low=((100.0, 140.0),), detection_delay_s=0.15)
    [adv] = d.advisories
    expected = v * (0.15 + 0.387) - 6.0  # report Fig 3.20: distance delay at this speed
    np.testing.assert_allclose(adv.predicted_untreated_m, expected, atol=v / RATE_HZ * 2)
    np.testing.assert_allclose(ctl.untreated_m, expected, atol=v / RATE_HZ * 2)
    np.testing.assert_allclose(adv.cover_speed_mps, 6.0 / (0.15 + 0.387), rtol=1e-9)
    assert "mph" in adv.message() and "untreated" in adv.message()
    [fin] = d.finished
    np.testing.assert_allclose(fin.untreated_m, expected, atol=v / RATE_HZ * 2)


@pytest.mark.parametrize("speed_mph", [15, 45])
def test_gis_segment_is_treated_from_its_start_to_its_end(speed_mph: float) -> None:
    v = speed_mph * MPH
    seg = Zone("bridge-1", 150.0, 180.0, ApplicatorReason.GIS)
    ctl = ApplicatorController(ControllerConfig(zv(), pre_m=0.5, post_m=0.5, min_on_s=0.0))
    d = drive(ctl, v, 260.0, zones=(seg,))
    [(a, b)] = landed(d)
    step = v / RATE_HZ
    np.testing.assert_allclose(a, 150.0 - 0.5, atol=step + 1e-9)
    np.testing.assert_allclose(b, 180.0 + 0.5, atol=step + 1e-9)
    assert [s.reason for s in d.switches] == [ApplicatorReason.GIS, ApplicatorReason.GIS]
    lead = 6.0 - v * 0.25
    np.testing.assert_allclose(d.switches[0].s_m, 149.5 + lead, atol=step + 1e-9)


def test_conventional_spinner_switches_earlier_by_its_throw() -> None:
    v = 15.0
    seg = Zone("curve", 200.0, 220.0, ApplicatorReason.GIS)
    firsts = {}
    for kind in ApplicatorKind:
        model = LandingModel(6.0, kind, 0.25, drop_height_m=1.2)
        d = drive(ApplicatorController(ControllerConfig(model)), v, 300.0, zones=(seg,))
        firsts[kind] = d.switches[0].s_m
    throw = v * math.sqrt(2 * 1.2 / 9.80665)
    np.testing.assert_allclose(
        firsts[ApplicatorKind.ZERO_VELOCITY] - firsts[ApplicatorKind.CONVENTIONAL],
        throw,
        atol=2 * v / RATE_HZ,
    )


def test_lookahead_spot_covers_a_patch_the_wheel_is_too_late_for() -> None:
    v = 50 * MPH
    cfg = ControllerConfig(zv(delay_s=0.387), detection_delay_s=0.15, min_on_s=0.0)
    spot = Zone("spot-9", 100.0, 140.0, ApplicatorReason.LOOKAHEAD)
    ctl = ApplicatorController(cfg)
    d = drive(ctl, v, 300.0, truth_low=((100.0, 140.0),), detection_delay_s=0.15, zones=(spot,))
    assert not d.advisories
    assert ctl.untreated_m == 0.0
    assert d.switches[0].reason is ApplicatorReason.LOOKAHEAD
    assert d.switches[0].s_m < 100.0  # switched before the wheel reached the spot


def test_noisy_decision_cannot_chatter_the_applicator() -> None:
    rng = np.random.default_rng(7)
    cfg = ControllerConfig(zv(), min_on_s=0.5, merge_gap_m=3.0)
    ctl = ApplicatorController(cfg)
    v = 12.0
    ons: list[float] = []
    offs: list[float] = []
    for i in range(int(60 * RATE_HZ)):
        t = i / RATE_HZ
        low = bool(rng.random() < 0.02)  # isolated single-sample glitches
        res = ctl.step(ControlInput(t, v * t, v, low))
        for sw in res.switches:
            (ons if sw.on else offs).append(sw.t)
    assert ons, "the glitches should switch the applicator at least once"
    durations = np.array(offs) - np.array(ons[: len(offs)])
    assert durations.min() >= 0.5 - 1e-9
    gaps = np.array(ons[1:]) - np.array(offs[: len(ons) - 1])
    # an off period is at least the merge gap, or the distance a new glitch at the wheel
    # takes to reach the landing point (lead - pre_m), whichever is shorter
    lead_m = cfg.landing.lead_m(v)
    min_gap_m = min(cfg.merge_gap_m, lead_m - cfg.pre_m)
    assert (gaps * v >= min_gap_m - v / RATE_HZ).all()
    assert len(ons) <= 60 / 0.5


def test_manual_override_wins_and_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    ctl = ApplicatorController(ControllerConfig(zv(), min_on_s=0.0))
    v = 10.0
    n_per_s = int(RATE_HZ)
    manual = {
        2 * n_per_s: ManualMode.ON,
        4 * n_per_s: ManualMode.AUTO,
        10 * n_per_s: ManualMode.OFF,
    }
    with caplog.at_level(logging.INFO, logger="edge_agent.control.controller"):
        d = drive(ctl, v, 200.0, truth_low=((100.0, 150.0),), manual=manual)
    assert d.switches[0].reason is ApplicatorReason.MANUAL and d.switches[0].on
    np.testing.assert_allclose(d.switches[0].t, 2.0)
    assert d.switches[1].t == pytest.approx(4.0) and not d.switches[1].on
    # forced off over the ice patch (the wheel reaches it at 10 s): nothing switches on
    assert not any(on for on, t in zip(d.on, d.t, strict=True) if t >= 10.0)
    assert ctl.untreated_m == pytest.approx(50.0, abs=0.1)
    assert sum("manual override" in r.message for r in caplog.records) == 3


def test_bad_input_is_named() -> None:
    ctl = ApplicatorController(ControllerConfig(zv()))
    ctl.step(ControlInput(1.0, 10.0, 5.0, False))
    with pytest.raises(ValueError, match="backwards"):
        ctl.step(ControlInput(1.1, 9.0, 5.0, False))
    with pytest.raises(ValueError, match="speed_mps"):
        ctl.step(ControlInput(1.2, 11.0, math.nan, False))
    with pytest.raises(ValueError, match="end_m"):
        Zone("z", 10.0, 5.0, ApplicatorReason.GIS)
    with pytest.raises(ValueError, match="min_on_s"):
        ControllerConfig(zv(), min_on_s=-1.0)


def test_complete_zone_list_forgets_zones_no_longer_ahead() -> None:
    ctl = ApplicatorController(ControllerConfig(zv(), min_on_s=0.0))
    seg = Zone("bridge", 50.0, 60.0, ApplicatorReason.GIS)
    ctl.step(ControlInput(0.0, 0.0, 10.0, False, segments=(seg,), zones_complete=True))
    # GPS lost: nothing supplied, nothing forgotten
    ctl.step(ControlInput(0.1, 1.0, 10.0, False, zones_complete=False))
    # located again, off the route: the bridge is no longer ahead
    ctl.step(ControlInput(0.2, 2.0, 10.0, False, zones_complete=True))
    switched = []
    for i in range(3, 100):
        res = ctl.step(ControlInput(i / 10, i * 1.0, 10.0, False, zones_complete=True))
        switched += res.switches
    assert switched == []
    kept = ApplicatorController(ControllerConfig(zv(), min_on_s=0.0))
    kept.step(ControlInput(0.0, 0.0, 10.0, False, segments=(seg,), zones_complete=True))
    on = [
        sw
        for i in range(1, 100)
        for sw in kept.step(ControlInput(i / 10, i * 1.0, 10.0, False)).switches
    ]
    assert [sw.reason for sw in on] == [ApplicatorReason.GIS, ApplicatorReason.GIS]


def _drive_past_spot(speed_mps: float) -> list[tuple[float, Advisory | KnownIceAhead]]:
    """A known spot at 300-330 m comes into the look-ahead window at 0 m; the wheel's own
    detection never sees it (the spot is all the truck knows)."""
    ctl = ApplicatorController(ControllerConfig(zv(), detection_delay_s=0.15))
    spot = Zone("spot-7", 300.0, 330.0, ApplicatorReason.LOOKAHEAD)
    got = []
    for i in range(int(340.0 / speed_mps * RATE_HZ)):
        t = i / RATE_HZ
        res = ctl.step(ControlInput(t, speed_mps * t, speed_mps, False, spots=(spot,)))
        got += [(speed_mps * t, a) for a in res.advisories]
    return got


def test_a_known_spot_ahead_brings_the_advisory_speed_before_the_truck_reaches_it() -> None:
    cover = zv().cover_speed_mps(0.15)
    [(s_m, adv)] = _drive_past_spot(45 * MPH)  # once, not every tick
    assert isinstance(adv, KnownIceAhead)
    assert s_m < 300.0 - 250.0  # said as soon as the spot is in view, far before it
    np.testing.assert_allclose(adv.distance_m, 300.0 - s_m)
    np.testing.assert_allclose(adv.cover_speed_mps, cover)
    assert f"slow to {cover / MPH:.0f} mph" in adv.message()
    # the distance speaks the screen's units, and the advice stays up until the spot
    assert f"{adv.distance_m / 0.3048:.0f} ft ahead" in adv.message(UnitSystem.US)
    assert f"{adv.distance_m:.0f} m ahead" in adv.message(UnitSystem.METRIC)
    assert f"slow to {cover * 3.6:.0f} km/h" in adv.message(UnitSystem.METRIC)
    assert adv.show_s >= adv.distance_m / (45 * MPH)
    assert _drive_past_spot(0.9 * cover) == []  # slow enough: nothing to say
