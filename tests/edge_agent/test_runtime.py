"""The agent's loops driven directly: coverage of ice and segments, fallbacks, recording."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from domain.upload import UploadBatch
from domain.vocabulary import ApplicatorReason, QualityFlag
from edge_agent.applicator import SimulatedApplicator
from edge_agent.control import LandingModel, ManualMode
from edge_agent.gps.geo import destination
from edge_agent.outbox import Outbox
from edge_agent.runlog import SensorSample, open_run
from edge_agent.runtime.agent import Agent, Mode
from edge_agent.runtime.config import AgentConfig
from edge_agent.runtime.route import ZoneTracker, parse_package
from edge_agent.runtime.sources import NoGps
from tests.edge_agent.test_runtime_data import RATE_HZ, T0, Drive, meta, package, position


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class NoSamples:
    finished = True

    def read(self) -> list[SensorSample]:
        return []

    def close(self) -> None:
        pass


@dataclass
class Rig:
    agent: Agent
    applicator: SimulatedApplicator
    outbox: Outbox
    clock: FakeClock
    run_dir: Path


def rig(tmp_path: Path, pkg: dict | None = None, **control: float) -> Rig:
    cfg = AgentConfig.model_validate(
        {
            "truck": {"id": "plow-17"},
            "sensors": {"source": "replay", "run_dir": str(tmp_path)},
            "control": control,
        }
    )
    m = meta()
    app = SimulatedApplicator(
        LandingModel(m.wheel_to_applicator_m, m.applicator.kind, m.applicator.delay_s)
    )
    box = Outbox(tmp_path / "outbox.sqlite")
    c = cfg.control
    tracker = ZoneTracker(
        parse_package(pkg) if pkg else None,
        c.route_match_m,
        c.zones_ahead_m,
        c.lookahead_margin_m,
    )
    clock = FakeClock()
    run_dir = tmp_path / "runs" / "plow-17-test"
    agent = Agent(cfg, m, NoSamples(), NoGps(), app, box, None, tracker, run_dir, clock=clock)
    return Rig(agent, app, box, clock, run_dir)


def drive(
    r: Rig,
    d: Drive,
    watch_at_s: float | None = None,
    at: dict[float, Callable[[], object]] | None = None,
) -> dict[str, str]:
    """Feed the drive in time order, 0.1 s at a time, as the loops would.

    ``at``: operator actions by time from the start (s).
    """
    todo = dict(sorted((at or {}).items()))
    samples = d.samples()
    fixes = d.nmea()
    seen: dict[str, str] = {}
    chunk = int(RATE_HZ / 10)
    for i in range(0, len(samples), chunk):
        block = samples[i : i + chunk]
        for when in [w for w in todo if w <= block[0].t - T0]:
            todo.pop(when)()
        while fixes and fixes[0][0] <= block[-1].t:
            r.agent.on_nmea(fixes.pop(0)[1])
        r.agent.on_samples(block)
        r.clock.now += 0.1
        if watch_at_s is None or abs((block[0].t - T0) - watch_at_s) < 0.05:
            seen.update(r.agent.watchdog())
    r.agent.flush()
    return seen


def batches(box: Outbox) -> list[UploadBatch]:
    out = []
    while (b := box.next_batch()) is not None:
        out.append(UploadBatch.model_validate_json(b.body))
        box.ack(b.batch_id)
    return out


def test_ice_patch_covered_from_its_first_metre_at_25_mph(tmp_path: Path) -> None:
    r = rig(tmp_path)
    d = Drive(speed_mps=25 * 0.44704, duration_s=20.0, ice_m=[(100.0, 130.0)])
    drive(r, d)
    [stretch] = r.applicator.landed()
    assert stretch.reason is ApplicatorReason.FRICTION
    assert stretch.start_m <= 100.0 and stretch.end_m >= 130.0  # from the first metre
    # and not much more: the back-dating before it; after it, the decision's release delay
    assert stretch.start_m > 98.0 and stretch.end_m < 137.0
    assert r.applicator.covered_m(100.0, 130.0) == pytest.approx(30.0)
    assert r.agent.controller.untreated_m == 0.0
    got = batches(r.outbox)
    obs = [o for b in got for o in b.observations]
    assert len(obs) >= 5 * 20 - 1  # at least 5 observations per second
    assert [e.event for b in got for e in b.events] == ["applicator_on", "applicator_off"]
    on_ice = [o for o in obs if o.applicator_on]
    assert on_ice and all(o.applicator_reason is ApplicatorReason.FRICTION for o in on_ice)
    mus = np.array([o.mu for o in obs])
    assert np.median(mus) > 0.7 and mus.min() < 0.4


def test_too_fast_for_the_wheel_gives_advisory_and_untreated_metres(tmp_path: Path) -> None:
    r = rig(tmp_path)
    d = Drive(speed_mps=55 * 0.44704, duration_s=14.0, ice_m=[(100.0, 160.0)])
    drive(r, d)
    state = r.agent.state()
    assert state.advisory is not None and "mph" in state.advisory
    assert state.untreated_m > 0.5
    [stretch] = r.applicator.landed()
    missed = 60.0 - r.applicator.covered_m(100.0, 160.0)
    assert missed > 0.5
    # the controller counts from where it believes the patch began (the wheel's decision
    # back-dated by detection_delay_s): never less than what was missed, and off by at
    # most the distance of that back-dating
    assert missed - 0.2 <= state.untreated_m <= missed + d.speed_mps * 0.15 + 0.2


def test_gis_segment_treated_from_its_start_and_lookahead_spot(tmp_path: Path) -> None:
    pkg = package(segments=[(150.0, 180.0)], spots=((260.0, 270.0),))
    r = rig(tmp_path, pkg, lookahead_margin_m=2.0)
    d = Drive(speed_mps=25 * 0.44704, duration_s=30.0)
    drive(r, d)
    stretches = r.applicator.landed()
    assert [s.reason for s in stretches] == [ApplicatorReason.GIS, ApplicatorReason.LOOKAHEAD]
    gis, spot = stretches
    assert gis.start_m <= 150.0 and gis.end_m >= 180.0 and gis.start_m > 147.0
    assert r.applicator.covered_m(150.0, 180.0) == pytest.approx(30.0)
    assert spot.start_m <= 258.0 and spot.end_m >= 272.0  # the spot and its margins
    reasons = {o.applicator_reason for b in batches(r.outbox) for o in b.observations}
    assert {ApplicatorReason.GIS, ApplicatorReason.LOOKAHEAD} <= reasons


def test_leaving_the_route_forgets_its_segments(tmp_path: Path) -> None:
    pkg = package(segments=[(150.0, 170.0)], length_m=300.0)
    # the route turns east at 100 m; the truck drives on north and leaves it
    corner = position(100.0)
    east = [destination(corner[0], corner[1], 90.0, d) for d in (50.0, 100.0, 200.0)]
    coords = [[position(x)[1], position(x)[0], 250.0] for x in (0.0, 50.0, 100.0)]
    coords += [[float(lon), float(lat), 250.0] for lat, lon in east]
    pkg["routes"][0]["geometry"]["coordinates"] = coords
    r = rig(tmp_path, pkg)
    drive(r, Drive(duration_s=25.0))
    assert r.applicator.landed() == []  # the segment 50-70 m down the east branch


def test_accelerometer_failure_falls_back_to_bqmf_and_says_so(tmp_path: Path) -> None:
    r = rig(tmp_path)
    d = Drive(duration_s=16.0, ice_m=[(130.0, 150.0)], accel_stuck_from_s=4.0)
    warnings = drive(r, d)
    assert "accel_fallback" in warnings and "BQMF" in warnings["accel_fallback"]
    obs = [o for b in batches(r.outbox) for o in b.observations]
    flagged = [o for o in obs if QualityFlag.ACCEL_FALLBACK in o.quality]
    assert flagged and all((o.t.timestamp() - T0) > 4.0 for o in flagged)
    assert r.applicator.covered_m(130.0, 150.0) > 15.0  # BQMF still finds the ice


def test_gps_loss_keeps_friction_control_and_warns(tmp_path: Path) -> None:
    pkg = package(segments=[(120.0, 140.0), (250.0, 270.0)], length_m=400.0)
    r = rig(tmp_path, pkg, zones_ahead_m=100.0)
    # the last fix is at 5 s (56 m); dead-reckoned to 8 s (89 m), then no position
    d = Drive(duration_s=30.0, ice_m=[(100.0, 110.0)], gps_gap_s=(6.0, 31.0))
    warnings = drive(r, d, watch_at_s=12.0)
    assert "gps_lost" in warnings and "friction control continues" in warnings["gps_lost"]
    reasons = [s.reason for s in r.applicator.landed()]
    # the ice; the segment located before the loss (kept by odometer); not the one after
    assert reasons == [ApplicatorReason.FRICTION, ApplicatorReason.GIS]
    assert r.applicator.covered_m(100.0, 110.0) == pytest.approx(10.0)
    assert r.applicator.covered_m(120.0, 140.0) == pytest.approx(20.0)
    assert r.applicator.covered_m(250.0, 270.0) == 0.0
    got = batches(r.outbox)
    times = [o.t.timestamp() - T0 for b in got for o in b.observations]
    assert max(times) < 8.5  # no position: nothing to upload
    assert r.agent.unlocated_observations > 100
    events = [e for b in got for e in b.events]
    assert events and events[0].lat is None  # switched on while the fix was lost


def test_silent_load_cell_stops_friction_control_and_warns(tmp_path: Path) -> None:
    pkg = package(segments=[(150.0, 170.0)])
    r = rig(tmp_path, pkg)
    # the load cell is silent from 5 s to 18 s (56-201 m): over the ice and the segment
    d = Drive(duration_s=22.0, ice_m=[(100.0, 130.0)], force_missing_s=(5.0, 18.0))
    warnings = drive(r, d, watch_at_s=12.0)
    assert "load_cell" in warnings and "friction control stopped" in warnings["load_cell"]
    assert [s.reason for s in r.applicator.landed()] == [ApplicatorReason.GIS]
    assert r.applicator.covered_m(150.0, 170.0) == pytest.approx(20.0)
    times = [o.t.timestamp() - T0 for b in batches(r.outbox) for o in b.observations]
    assert not any(6.1 < t < 18.0 for t in times)  # a held value is no measurement
    assert any(t > 18.5 for t in times)  # back when the load cell is


def test_sensor_stall_switches_the_applicator_off_and_warns(tmp_path: Path) -> None:
    r = rig(tmp_path)
    d = Drive(duration_s=12.0, ice_m=[(100.0, 400.0)])
    drive(r, d)
    assert r.agent.state().applicator_on
    r.clock.now += 1.0  # nothing arrives for a second
    warnings = r.agent.watchdog()
    assert "sensor_stall" in warnings and "OFF" in warnings["sensor_stall"]
    assert not r.agent.state().applicator_on
    r.applicator.tick(T0 + 13.0, 200.0, 11.0)
    assert r.applicator.landed()[-1].end_m < 200.0  # the material stopped
    r.agent.flush()
    events = [e for b in batches(r.outbox) for e in b.events]
    assert [e.event for e in events] == ["applicator_on", "applicator_off"]
    # device time of the switch-off: the last sample's (the silence is wall-clock time)
    last_sample_t = d.samples()[-1].t
    assert events[1].t.timestamp() == pytest.approx(last_sample_t + 1e-3, abs=1e-4)


def test_a_stall_under_fast_replay_keeps_events_in_sample_time_order(tmp_path: Path) -> None:
    """Issue 14: replayed 10x on a loaded machine, the sensor loop fell 0.6 s of wall clock
    behind; the watchdog's switch-off must not be stamped past the samples still to come."""
    r = rig(tmp_path)
    d = Drive(duration_s=20.0, ice_m=[(100.0, 400.0)])
    samples, fixes = d.samples(), d.nmea()
    split = int(12.0 * RATE_HZ)

    def replay(block: list[SensorSample]) -> None:  # 0.1 s of samples per 0.01 s: 10x
        while fixes and fixes[0][0] <= block[-1].t:
            r.agent.on_nmea(fixes.pop(0)[1])
        r.agent.on_samples(block)
        r.clock.now += 0.01

    for i in range(0, split, 25):
        replay(samples[i : min(i + 25, split)])
    assert r.agent.state().applicator_on
    r.clock.now += 0.6  # the machine was busy: no sample processed for 0.6 s (wall)
    assert "sensor_stall" in r.agent.watchdog()
    for i in range(split, len(samples), 25):  # the replay catches up
        replay(samples[i : i + 25])
    r.agent.stop()
    events = [e for b in batches(r.outbox) for e in b.events]
    on_off = ["applicator_on", "applicator_off"]
    assert [e.event for e in events] == on_off * 2  # stall off, back on, off at the stop
    times = [e.t.timestamp() for e in events]
    assert times == sorted(times)
    assert samples[split - 1].t < times[1] < samples[split].t


def test_manual_override_and_modes(tmp_path: Path) -> None:
    r = rig(tmp_path, min_on_s=0.0)
    states = []

    def stop_auto() -> None:
        r.agent.set_manual(ManualMode.AUTO)
        r.agent.set_mode(Mode.STOPPED)

    actions: dict[float, Callable[[], object]] = {
        0.0: lambda: r.agent.set_manual(ManualMode.ON),
        2.0: lambda: states.append(r.agent.state()),
        2.5: stop_auto,
        5.0: lambda: states.append(r.agent.state()),
    }
    # ice from 0 to 100 m: only the manual override and automatic control may treat it
    drive(r, Drive(duration_s=6.0, ice_m=[(0.0, 100.0)]), at=actions)
    assert states[0].applicator_on and states[0].reason == "manual"
    assert not states[1].applicator_on  # stopped: automatic control does nothing
    assert [s.reason for s in r.applicator.landed()] == [ApplicatorReason.MANUAL]
    with pytest.raises(ValueError, match="mode"):
        r.agent.set_mode("fly")


def test_map_creation_records_the_route_and_marks(tmp_path: Path) -> None:
    r = rig(tmp_path)
    with pytest.raises(ValueError, match="map-creation"):
        r.agent.mark("bridge")
    r.agent.set_mode(Mode.MAP)
    drive(r, Drive(duration_s=4.0))
    mark = r.agent.mark("stop_sign")
    assert mark["kind"] == "stop_sign" and abs(mark["lat"] - 45.0) < 0.01
    with pytest.raises(ValueError, match="unknown mark"):
        r.agent.mark("pothole")
    r.agent.set_mode(Mode.AUTO)
    path = r.agent.save_recording(tmp_path / "drafts")
    assert path is not None
    import json

    gj = json.loads(path.read_text())
    line, point = gj["features"]
    assert line["geometry"]["type"] == "LineString" and len(line["geometry"]["coordinates"]) >= 4
    assert point["properties"]["kind"] == "stop_sign"


def test_run_log_is_written_as_it_drives(tmp_path: Path) -> None:
    r = rig(tmp_path)
    d = Drive(duration_s=3.0)
    drive(r, d)
    rows = (r.run_dir / "sensors.csv").read_text().count("\n") - 1
    assert rows == 750  # flushed while running, not only at the end
    assert (r.run_dir / "gps.nmea").read_text().count("$GPRMC") == 3  # fixes at 0, 1, 2 s
    r.agent.stop()
    run = open_run(r.run_dir)
    assert sum(1 for _ in run.samples()) == 750
    assert len(list(run.fixes())) == 3


def test_one_minimum_on_time_the_controllers(tmp_path: Path) -> None:
    """[control] min_on_s is the truck's only anti-chatter rule: with it at 0, the material
    on a sub-metre patch follows the wheel's decision; the estimator adds no hidden 0.5 s."""
    speed = 25 * 0.44704

    def treated_end_m(patch_m: float, **control: float) -> float:
        r = rig(tmp_path / f"{patch_m}-{control}", **control)
        drive(r, Drive(speed_mps=speed, duration_s=14.0, ice_m=[(100.0, 100.0 + patch_m)]))
        [stretch] = r.applicator.landed()
        return stretch.end_m

    # the estimator's own minimum on-time held both at the same end (0.5 s after on)
    assert treated_end_m(1.0, min_on_s=0.0) - treated_end_m(0.6, min_on_s=0.0) > 0.2
    # the controller's rule still holds the applicator on for min_on_s
    start_m = 100.0 - 0.15 * speed - 0.5  # back-dated by the detection delay, minus pre_m
    assert treated_end_m(0.6, min_on_s=1.0) >= start_m + 1.0 * speed
