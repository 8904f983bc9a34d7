"""The per-sample pipeline: an ordered list of small stages, each owning its own state.

Every 250 Hz sample goes once through :func:`stages` in this order (report §3.6):

1. :class:`Record`    - the sample into the run log (``sensors.csv``);
2. :class:`Estimate`  - the estimator: μ, the wheel's low-friction decision, the
   accelerometer's health, how long the load cell has been silent;
3. :class:`Locate`    - the wheel's odometer and its position at the sample's time;
4. :class:`Zones`     - the route package's segments and look-ahead spots ahead, 5 times
   a second;
5. :class:`Control`   - the controller decides on/off by distance (``edge_agent.control``);
6. :class:`Actuate`   - **turns the applicator on and off** and records each command as an
   applicator event; the watchdog's stall holds it off;
7. :class:`Observe`   - 5 observations a second for the upload.

A stage reads what the earlier ones put on the :class:`Sample` and adds its own; it
keeps no reference to the agent. Times are sample (device) times, never the wall clock.
What a stage produces for the server goes into the :class:`Outgoing` batch, which the
agent hands to the outbox once a second.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Protocol

from domain.route_package import WheelCorrectionAdvice
from domain.units import UnitSystem
from domain.upload import ALT_M_RANGE, ApplicatorEventIn, ObservationIn
from domain.vocabulary import ApplicatorReason, QualityFlag
from edge_agent.applicator import Applicator
from edge_agent.control import ApplicatorController, ControlInput, ControlOutput, Zone
from edge_agent.estimator import Estimate as MuEstimate
from edge_agent.estimator import FrictionEstimator
from edge_agent.gps import DeadReckoner, Fix, FixTrack, Position
from edge_agent.outbox import Outbox
from edge_agent.runlog import RunWriter, SensorSample
from edge_agent.runtime.operator import OperatorState
from edge_agent.runtime.route import ZoneTracker

log = logging.getLogger(__name__)

OBSERVATION_PERIOD_S = 0.2
"""5 observations per second (issue 8: at least 5/s); the zones are refreshed as often."""
LOAD_CELL_DEAD_S = 1.0
"""Lateral force missing this long: the estimator's held value is no measurement."""
AFTER_LAST_SAMPLE_S = 1e-3
"""A switch-off without a sample of its own (stall, stop) is stamped this long after the
last sample: after every event so far, before the next sample (4 ms later at 250 Hz)."""
MAX_ODOMETER_STEP_S = 1.0
"""Across a longer gap the odometer advances by this much time at the held speed."""


def utc(t: float) -> datetime:
    return datetime.fromtimestamp(t, UTC)


def _altitude(alt_m: float | None) -> float | None:
    """The fix's GGA altitude for the upload, or None when absent or implausible."""
    lo, hi = ALT_M_RANGE
    if alt_m is None or not math.isfinite(alt_m) or not lo <= alt_m <= hi:
        return None
    return float(alt_m)


@dataclass
class Sample:
    """One sample on its way through the stages; each stage fills in its part."""

    x: SensorSample
    est: MuEstimate | None = None
    force_dead: bool = False
    gap: bool = False
    position: Position | None = None
    zones: list[Zone] = field(default_factory=list)
    zones_complete: bool = False
    control: ControlOutput | None = None

    @property
    def t(self) -> float:
        return self.x.t


class Stage(Protocol):
    def __call__(self, s: Sample) -> None: ...


@dataclass
class Outgoing:
    """What the stages produced for the server since the last flush."""

    observations: list[ObservationIn] = field(default_factory=list)
    events: list[ApplicatorEventIn] = field(default_factory=list)

    def flush(self, outbox: Outbox, run_id: str, calibration_id: str | None) -> None:
        """Into the outbox (one transaction), then start afresh."""
        obs, events = self.observations, self.events
        self.observations, self.events = [], []
        if obs or events:
            outbox.put(run_id, obs, events, calibration_id=calibration_id)


class Record:
    """1. The raw sample into the run log, before anything can go wrong with it."""

    def __init__(self, recorder: RunWriter) -> None:
        self.recorder = recorder
        self.samples = 0

    def __call__(self, s: Sample) -> None:
        self.recorder.sensors.write(*s.x)
        self.samples += 1


class Estimate:
    """2. μ and the wheel's decision; no μ once the load cell is silent ``LOAD_CELL_DEAD_S``."""

    def __init__(self, estimator: FrictionEstimator) -> None:
        self.estimator = estimator
        self.mu: float | None = None
        self.accel_ok = True
        self.force_missing_s = 0.0

    @property
    def load_cell_dead(self) -> bool:
        return self.force_missing_s >= LOAD_CELL_DEAD_S

    def __call__(self, s: Sample) -> None:
        x = s.x
        est = self.estimator.step(x.t, x.force_lat_n, x.acc_vert_ms2, x.acc_lat_ms2, x.acc_long_ms2)
        self.force_missing_s = est.force_missing_s
        s.est, s.force_dead = est, self.load_cell_dead
        self.mu = est.mu if math.isfinite(est.mu) and not s.force_dead else None
        self.accel_ok = est.accel_ok


class LivePositioner:
    """The wheel's position at a sample time from the fixes received so far.

    Past the last fix: dead-reckoned from its speed and course (``DeadReckoner``). Before
    it (the GPS loop delivered a fix while the sensor loop was still behind it):
    interpolated between the last two fixes, so no sample goes without a position.
    """

    def __init__(self, max_age_s: float) -> None:
        self._dr = DeadReckoner(max_age_s=max_age_s)
        self._prev: Fix | None = None

    @property
    def last_fix(self) -> Fix | None:
        return self._dr.last_fix

    def update(self, fix: Fix) -> None:
        last = self._dr.last_fix
        if last is not None and fix.t > last.t:
            self._prev = last
        self._dr.update(fix)

    def at(self, t: float) -> Position | None:
        p = self._dr.at(t)
        last, prev = self._dr.last_fix, self._prev
        if p is not None or last is None or t >= last.t:
            return p
        if prev is not None and prev.t <= t and last.t - prev.t <= self._dr.max_age_s:
            return FixTrack([prev, last]).at(t)
        return None


class Locate:
    """3. The odometer (distance by the GPS speed, held through an outage) and the position.

    The odometer advances by the speed held from the previous sample, then the position
    at this sample's time updates the speed.
    """

    def __init__(self, positioner: LivePositioner, sample_rate_hz: float) -> None:
        self.positioner = positioner
        self._gap_s = 2.5 / sample_rate_hz
        self.t_prev: float | None = None
        self.s_m = 0.0
        self.speed_mps = 0.0
        self.position: Position | None = None

    def __call__(self, s: Sample) -> None:
        t = s.t
        if self.t_prev is not None:
            dt = t - self.t_prev
            s.gap = dt > self._gap_s
            self.s_m += self.speed_mps * min(max(dt, 0.0), MAX_ODOMETER_STEP_S)
        self.t_prev = t
        s.position = self.position = self.positioner.at(t)
        if s.position is not None and s.position.speed_mps is not None:
            self.speed_mps = max(0.0, s.position.speed_mps)


class Zones:
    """4. The segments and look-ahead spots ahead, from the route package, 5 times a second.

    Located: these are all the zones there are. GPS lost: nothing new; the controller keeps
    what it has, by odometer.
    """

    def __init__(self, tracker: ZoneTracker, locate: Locate) -> None:
        self.tracker = tracker
        self._locate = locate
        self._next_t: float | None = None
        self._zones: list[Zone] = []
        self._complete = False

    def __call__(self, s: Sample) -> None:
        if self._next_t is None or s.t >= self._next_t:
            self._next_t = s.t + OBSERVATION_PERIOD_S
            p = s.position
            if p is not None:
                self._zones = self.tracker.zones(self._locate.s_m, p.lat, p.lon, p.course_deg)
                self._complete = True
            else:
                self._zones, self._complete = [], False
        s.zones, s.zones_complete = self._zones, self._complete


class Control:
    """5. The controller: on/off by distance from the wheel's decision, zones and operator."""

    def __init__(
        self,
        controller: ApplicatorController,
        locate: Locate,
        operator: OperatorState,
        units: UnitSystem = UnitSystem.US,
    ) -> None:
        self.controller = controller
        self._locate, self._operator, self._units = locate, operator, units

    def __call__(self, s: Sample) -> None:
        assert s.est is not None
        s.control = out = self.controller.step(
            ControlInput(
                t=s.t,
                s_m=self._locate.s_m,
                speed_mps=self._locate.speed_mps,
                low_friction=s.est.low_friction and not s.force_dead,
                segments=[z for z in s.zones if z.reason is ApplicatorReason.GIS],
                spots=[z for z in s.zones if z.reason is ApplicatorReason.LOOKAHEAD],
                manual=self._operator.manual_for_controller(),
                zones_complete=s.zones_complete,
            )
        )
        for adv in out.advisories:
            self._operator.advise(adv.message(self._units), adv.show_s)


class Actuate:
    """6. The stage that switches the applicator: the controller's command goes to the
    hardware, and each change is recorded as an applicator event.

    Events are what the hardware was told (the controller's switches, the watchdog's
    switch-off on a stall, the switch-off at stop), so the server's record of where the
    applicator was on is the truck's. While ``held_off`` (a sensor stall) the controller's
    commands are not followed.
    """

    def __init__(
        self,
        applicator: Applicator,
        locate: Locate,
        outgoing: Outgoing,
        held_off: Callable[[], bool],
    ) -> None:
        self.applicator = applicator
        self._locate, self._outgoing, self._held_off = locate, outgoing, held_off
        self.on = False
        self.reason = ApplicatorReason.NONE

    def __call__(self, s: Sample) -> None:
        assert s.control is not None
        out = s.control
        if not self._held_off():
            on, reason = out.command.on, out.command.reason
            if on != self.on:
                # an off command names the treatment that ended, as the controller's switch does
                why = out.switches[-1].reason if out.switches else reason
                self.command(on, why, s.t, s.position)
            self.on, self.reason = on, reason
        self.applicator.tick(s.t, self._locate.s_m, self._locate.speed_mps)

    def command(
        self, on: bool, reason: ApplicatorReason, t: float, position: Position | None
    ) -> None:
        """Send ``on``/off to the applicator at sample time ``t``; record the event."""
        log.info(
            "applicator %s (%s) at t=%.3f s=%.1f m",
            "ON" if on else "OFF",
            reason,
            t,
            self._locate.s_m,
        )
        self.applicator.command(on, reason, t)
        self.on, self.reason = on, (reason if on else ApplicatorReason.NONE)
        self._outgoing.events.append(
            ApplicatorEventIn(
                t=utc(t),
                event="applicator_on" if on else "applicator_off",
                reason=reason,
                lat=position.lat if position else None,
                lon=position.lon if position else None,
            )
        )

    def switch_off_after_last_sample(self, position: Position | None) -> None:
        """Off, stamped just after the last sample (a stall, the stop): sample time only."""
        if self.on and self._locate.t_prev is not None:
            t = self._locate.t_prev + AFTER_LAST_SAMPLE_S
            self.command(False, self.reason, t, position)


class Observe:
    """7. An observation for the upload 5 times a second, where there is a μ to report.

    An unlocated one (no GPS) is counted, not uploaded.
    """

    def __init__(
        self,
        locate: Locate,
        controller: ApplicatorController,
        outgoing: Outgoing,
        calibrated: bool,
    ) -> None:
        self._locate, self._controller, self._outgoing = locate, controller, outgoing
        self._calibrated = calibrated
        self.correction: WheelCorrectionAdvice | None = None
        """the fleet's correction an admin accepted (route package): reported μ is its
        ``gain * mu + offset_mu``"""
        self._next_t: float | None = None
        self._due = False
        self.unlocated = 0

    def __call__(self, s: Sample) -> None:
        if self._next_t is None or s.t >= self._next_t:
            self._next_t = s.t + OBSERVATION_PERIOD_S
            self._due = True
        assert s.est is not None
        if self._due and math.isfinite(s.est.mu) and not s.force_dead:  # else the next one
            self._due = False
            mu = s.est.mu if self.correction is None else self.correction.apply(s.est.mu)
            self._observe(s, mu)

    def _observe(self, s: Sample, mu: float) -> None:
        p = s.position
        if p is None:
            self.unlocated += 1
            return
        quality = []
        if p.method == "extrapolated" and p.age_s > 1.5:
            quality.append(QualityFlag.DEAD_RECKONED)
        if s.est is not None and not s.est.accel_ok:
            quality.append(QualityFlag.ACCEL_FALLBACK)
        if s.gap:
            quality.append(QualityFlag.SENSOR_GAP)
        if self._calibrated:
            quality.append(QualityFlag.CALIBRATED)
        on = self._controller.on
        self._outgoing.observations.append(
            ObservationIn(
                t=utc(s.t),
                fix_time=utc(p.fix_t),
                lat=p.lat,
                lon=p.lon,
                mu=min(max(mu, 0.0), 1.5),
                speed_mps=min(self._locate.speed_mps, 70.0),
                heading_deg=(p.course_deg % 360.0) if p.course_deg is not None else None,
                alt_m=_altitude(p.altitude_m),
                applicator_on=on,
                applicator_reason=self._controller.reason if on else ApplicatorReason.NONE,
                quality=quality,
            )
        )


def run_stages(stages: Sequence[Stage], x: SensorSample) -> Sample:
    """One sample through every stage, in order."""
    s = Sample(x)
    for stage in stages:
        stage(s)
    return s
