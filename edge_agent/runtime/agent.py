"""The agent: the report's dual real-time loop (§3.6) wired to control, recording and upload.

* the **sensor loop** (250 Hz): each sample goes through the estimator, the wheel's
  odometer advances by the GPS speed, the controller decides, the applicator is
  commanded, the sample is recorded, and every 0.2 s an observation is queued;
* the **GPS loop** (1 Hz): reads the receiver and queues its sentences; the sensor loop
  takes them in before its next samples (so fixes and samples stay in time order however
  busy the machine is): recorded, parsed, the causal positioner updated (dead-reckoned
  past the last fix, interpolated when a fix arrives ahead of the samples);
* the **watchdog** (10 Hz): sensor stream stalled (no sample processed for
  ``STALL_S``) -> the applicator is switched off and the operator told; accelerometer
  failed -> the estimator runs BQMF, flagged; GPS lost -> friction-only control (no new
  segments or look-ahead spots can be located; those already ahead stay, by odometer;
  the speed is held), observations cannot be located and are not uploaded; the
  load cell silent for ``LOAD_CELL_DEAD_S`` -> no μ, friction control stopped (segments
  and look-ahead still work); the applicator board not acknowledging, upload refused or a
  growing backlog -> warnings.

:class:`Agent` holds the logic and can be driven directly (tests feed it samples and
lines); :meth:`Agent.start` runs the loops in threads. Every state change an operator
should see is in :meth:`Agent.state`.
"""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from domain.upload import ALT_M_RANGE, ApplicatorEventIn, ObservationIn
from domain.vocabulary import ApplicatorReason, QualityFlag, SegmentKind
from edge_agent.applicator import Applicator
from edge_agent.calibration import Calibration
from edge_agent.control import (
    ApplicatorController,
    ControlInput,
    ControllerConfig,
    ControlOutput,
    LandingModel,
    ManualMode,
    Zone,
)
from edge_agent.estimator import EstimatorConfig, make_estimator
from edge_agent.gps import DeadReckoner, Fix, FixTrack, NmeaParser, Position
from edge_agent.outbox import Outbox
from edge_agent.runlog import RunMeta, RunWriter, SensorSample
from edge_agent.runtime.config import AgentConfig
from edge_agent.runtime.route import ZoneTracker
from edge_agent.runtime.sources import GpsSource, SensorSource
from edge_agent.uplink import Outcome, Uplink

log = logging.getLogger(__name__)

OBSERVATION_PERIOD_S = 0.2
"""5 observations per second (issue 8: at least 5/s)."""
FLUSH_PERIOD_S = 1.0
STALL_S = 0.5
LOAD_CELL_DEAD_S = 1.0
"""Lateral force missing this long: the estimator's held value is no measurement."""
ADVISORY_SHOW_S = 10.0
BACKLOG_WARN_S = 600.0
MARK_KINDS = (
    SegmentKind.STOP_SIGN,
    SegmentKind.BRIDGE,
    SegmentKind.INTERSECTION,
    SegmentKind.TRAFFIC_LIGHT,
    SegmentKind.WIND_DRIFT,
)


class Mode:
    STOPPED = "stopped"
    AUTO = "auto"
    MAP = "map"
    ALL = (STOPPED, AUTO, MAP)


@dataclass
class MapRecording:
    """Map-creation mode (report Fig 3.22-3.23): the GPS track and one-tap marks."""

    started_at: float
    track: list[tuple[float, float, float, float | None]] = field(default_factory=list)
    """(t, lat, lon, altitude_m) per fix."""
    marks: list[dict[str, Any]] = field(default_factory=list)

    def geojson(self, truck_id: str) -> dict[str, Any]:
        features: list[dict[str, Any]] = [
            {
                "type": "Feature",
                "geometry": {
                    "type": "LineString",
                    "coordinates": [
                        [lon, lat, alt if alt is not None else 0.0]
                        for _, lat, lon, alt in self.track
                    ],
                },
                "properties": {"kind": "route", "truck": truck_id},
            }
        ]
        for m in self.marks:
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "Point", "coordinates": [m["lon"], m["lat"]]},
                    "properties": {"kind": m["kind"], "t": m["t"]},
                }
            )
        return {"type": "FeatureCollection", "features": features}


@dataclass
class AgentState:
    """What the operator screen shows (JSON-ready)."""

    mode: str
    applicator_on: bool
    reason: str
    manual: str
    mu: float | None
    speed_mps: float | None
    lat: float | None
    lon: float | None
    position: str
    backlog_observations: int
    backlog_events: int
    quarantined_batches: int
    dropped_observations: int
    warnings: list[str]
    alarms: list[str]
    """the warnings' codes (``sensor_stall``, ``gps_lost``, ``applicator``, ...)"""
    advisory: str | None
    untreated_m: float
    patches: int
    samples: int
    route_package: str
    upload: str
    recording_points: int
    marks: int
    run_id: str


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


def _altitude(alt_m: float | None) -> float | None:
    """The fix's GGA altitude for the upload, or None when absent or implausible."""
    lo, hi = ALT_M_RANGE
    if alt_m is None or not math.isfinite(alt_m) or not lo <= alt_m <= hi:
        return None
    return float(alt_m)


def _utc(t: float) -> datetime:
    return datetime.fromtimestamp(t, UTC)


class Agent:
    """One truck's agent. Call :meth:`start` for the threads or drive the ``on_*`` methods."""

    def __init__(
        self,
        cfg: AgentConfig,
        meta: RunMeta,
        sensors: SensorSource,
        gps: GpsSource,
        applicator: Applicator,
        outbox: Outbox,
        uplink: Uplink | None,
        zones: ZoneTracker,
        run_dir: Path,
        calibration: Calibration | None = None,
        calibration_id: str | None = None,
        route_status: str = "no package",
        clock: Any = time.monotonic,
    ) -> None:
        self.cfg, self.meta = cfg, meta
        self.sensors, self.gps, self.applicator = sensors, gps, applicator
        self.outbox, self.uplink, self.zones = outbox, uplink, zones
        self.calibration_id = calibration_id
        self.route_status = route_status
        self._clock = clock
        self.run_id = run_dir.name
        self.recorder = RunWriter(run_dir, meta)
        self.estimator = make_estimator(
            cfg.estimator.method,
            meta,
            calibration,
            EstimatorConfig(threshold_mu=cfg.estimator.mu_threshold),
        )
        self.landing = LandingModel(
            meta.wheel_to_applicator_m,
            meta.applicator.kind,
            meta.applicator.delay_s,
            cfg.truck.drop_height_m,
        )
        c = cfg.control
        self.controller = ApplicatorController(
            ControllerConfig(
                self.landing,
                detection_delay_s=cfg.estimator.detection_delay_s,
                pre_m=c.pre_m,
                post_m=c.post_m,
                min_on_s=c.min_on_s,
                merge_gap_m=c.merge_gap_m,
            )
        )
        self.parser = NmeaParser()
        self.positioner = LivePositioner(cfg.gps.max_age_s)
        self._lock = threading.RLock()
        self.mode = Mode.AUTO
        self.manual = ManualMode.AUTO
        self._applied: tuple[bool, ApplicatorReason] = (False, ApplicatorReason.NONE)
        self._t_prev: float | None = None
        self.s_m = 0.0
        self._speed_mps = 0.0
        self._position: Position | None = None
        self._mu: float | None = None
        self._accel_ok = True
        self._zones: list[Zone] = []
        self._zones_located = False
        self._next_obs_t: float | None = None
        self._obs_due = False
        self._force_missing_since: float | None = None
        self._obs: list[ObservationIn] = []
        self._events: list[ApplicatorEventIn] = []
        self._last_flush_wall = clock()
        self._last_sample_wall: float | None = None
        self._stalled = False
        self._advisory: tuple[str, float] | None = None
        self.unlocated_observations = 0
        self.samples = 0
        self.recording: MapRecording | None = None
        self.last_recording: MapRecording | None = None
        self._warnings: dict[str, str] = {}
        self._threads: list[threading.Thread] = []
        self._gps_lines: queue.SimpleQueue[list[str]] = queue.SimpleQueue()
        self._stop = threading.Event()

    # -- the sensor loop ----------------------------------------------------------------

    def on_samples(self, samples: Sequence[SensorSample]) -> None:
        with self._lock:
            if samples:
                self._last_sample_wall = self._clock()
                if self._stalled:
                    self._stalled = False
                    log.warning("sensor samples flowing again: automatic control resumes")
            for sample in samples:
                self._one_sample(sample)
            if self._clock() - self._last_flush_wall >= FLUSH_PERIOD_S:
                self.flush()

    def _one_sample(self, x: SensorSample) -> None:
        self.recorder.sensors.write(*x)
        self.samples += 1
        est = self.estimator.step(x.t, x.force_lat_n, x.acc_vert_ms2, x.acc_lat_ms2, x.acc_long_ms2)
        gap = False
        if self._t_prev is not None:
            dt = x.t - self._t_prev
            gap = dt > 2.5 / self.meta.sample_rate_hz
            self.s_m += self._speed_mps * min(max(dt, 0.0), 1.0)
        self._t_prev = x.t
        if math.isnan(x.force_lat_n):
            if self._force_missing_since is None:
                self._force_missing_since = x.t
        else:
            self._force_missing_since = None
        force_dead = self._load_cell_dead()
        self._mu = est.mu if math.isfinite(est.mu) and not force_dead else None
        self._accel_ok = est.accel_ok
        position = self.positioner.at(x.t)
        self._position = position
        if position is not None and position.speed_mps is not None:
            self._speed_mps = max(0.0, position.speed_mps)
        if self._next_obs_t is None or x.t >= self._next_obs_t:
            self._next_obs_t = x.t + OBSERVATION_PERIOD_S
            if position is not None:  # located: these are all the zones there are
                self._zones = self.zones.zones(
                    self.s_m, position.lat, position.lon, position.course_deg
                )
                self._zones_located = True
            else:  # GPS lost: nothing new; the controller keeps what it has, by odometer
                self._zones, self._zones_located = [], False
            self._obs_due = True
        out = self.controller.step(
            ControlInput(
                t=x.t,
                s_m=self.s_m,
                speed_mps=self._speed_mps,
                low_friction=est.low_friction and not force_dead,
                segments=[z for z in self._zones if z.reason is ApplicatorReason.GIS],
                spots=[z for z in self._zones if z.reason is ApplicatorReason.LOOKAHEAD],
                manual=self._effective_manual(),
                zones_complete=self._zones_located,
            )
        )
        self._act(x.t, out, position)
        self.applicator.tick(x.t, self.s_m, self._speed_mps)
        if self._obs_due and math.isfinite(est.mu) and not force_dead:  # else the next one
            self._obs_due = False
            self._queue_observation(x.t, est.mu, position, gap)

    def _load_cell_dead(self) -> bool:
        since, now = self._force_missing_since, self._t_prev
        return since is not None and now is not None and now - since >= LOAD_CELL_DEAD_S

    def _effective_manual(self) -> ManualMode:
        if self.manual is not ManualMode.AUTO:
            return self.manual
        return ManualMode.AUTO if self.mode == Mode.AUTO else ManualMode.OFF

    def _act(self, t: float, out: ControlOutput, position: Position | None) -> None:
        for adv in out.advisories:
            log.warning("advisory: %s", adv.message)
            self._advisory = (adv.message, self._clock())
        if self._stalled:
            return
        on, reason = out.command.on, out.command.reason
        if on != self._applied[0]:
            # an off command names the treatment that ended, as the controller's switch does
            why = out.switches[-1].reason if out.switches else reason
            self._command(on, why, t, position)
        self._applied = (on, reason)

    def _command(
        self, on: bool, reason: ApplicatorReason, t: float, position: Position | None
    ) -> None:
        """Send a command to the applicator and record it as an applicator event.

        Events are what the hardware was told (controller switches, the watchdog's
        switch-off on a stall, the switch-off at stop), so the server's record of where
        the applicator was on is the truck's.
        """
        log.info(
            "applicator %s (%s) at t=%.3f s=%.1f m", "ON" if on else "OFF", reason, t, self.s_m
        )
        self.applicator.command(on, reason, t)
        self._applied = (on, reason if on else ApplicatorReason.NONE)
        self._events.append(
            ApplicatorEventIn(
                t=_utc(t),
                event="applicator_on" if on else "applicator_off",
                reason=reason,
                lat=position.lat if position else None,
                lon=position.lon if position else None,
            )
        )

    def _queue_observation(self, t: float, mu: float, position: Position | None, gap: bool) -> None:
        if position is None:
            self.unlocated_observations += 1
            return
        quality = []
        if position.method == "extrapolated" and position.age_s > 1.5:
            quality.append(QualityFlag.DEAD_RECKONED)
        if not self._accel_ok:
            quality.append(QualityFlag.ACCEL_FALLBACK)
        if gap:
            quality.append(QualityFlag.SENSOR_GAP)
        if self.calibration_id is not None:
            quality.append(QualityFlag.CALIBRATED)
        self._obs.append(
            ObservationIn(
                t=_utc(t),
                fix_time=_utc(position.fix_t),
                lat=position.lat,
                lon=position.lon,
                mu=min(max(mu, 0.0), 1.5),
                speed_mps=min(self._speed_mps, 70.0),
                heading_deg=(position.course_deg % 360.0)
                if position.course_deg is not None
                else None,
                alt_m=_altitude(position.altitude_m),
                applicator_on=self.controller.on,
                applicator_reason=self.controller.reason
                if self.controller.on
                else ApplicatorReason.NONE,
                quality=quality,
            )
        )

    def flush(self) -> None:
        """Queue what was gathered into the outbox (one transaction) and flush the log."""
        with self._lock:
            self._last_flush_wall = self._clock()
            obs, events = self._obs, self._events
            self._obs, self._events = [], []
            if obs or events:
                self.outbox.put(self.run_id, obs, events, calibration_id=self.calibration_id)
            self.recorder.sensors._f.flush()  # the writer itself flushes every 250 rows
            self.recorder.gps.flush()

    # -- the GPS loop -------------------------------------------------------------------

    def on_nmea(self, lines: Sequence[str]) -> list[Fix]:
        fixes: list[Fix] = []
        with self._lock:
            for line in lines:
                self.recorder.gps.write(line)
                fixes += self.parser.feed(line)
            for fix in fixes:
                self.positioner.update(fix)
                if self.recording is not None:
                    self.recording.track.append((fix.t, fix.lat, fix.lon, fix.altitude_m))
            if lines:
                self.recorder.gps.flush()
        return fixes

    # -- the watchdog -------------------------------------------------------------------

    def watchdog(self) -> dict[str, str]:
        """Check every source of trouble; returns the current warnings (code -> text)."""
        with self._lock:
            w: dict[str, str] = {}
            self._stall_check(self._clock(), w)
            self._sensor_warnings(w)
            self._gps_warnings(w)
            if not self.applicator.healthy:
                w["applicator"] = "applicator board not acknowledging commands"
            self._uplink_warnings(w)
            for code in w.keys() - self._warnings.keys():
                log.warning("warning: %s", w[code])
            for code in self._warnings.keys() - w.keys():
                log.info("cleared: %s", self._warnings[code])
            self._warnings = w
            return dict(w)

    def _stall_check(self, now: float, w: dict[str, str]) -> None:
        """No sample processed for STALL_S: switch the applicator off (unless forced on)."""
        last = self._last_sample_wall
        if last is None or now - last <= STALL_S:
            return
        w["sensor_stall"] = (
            f"no sensor samples for {now - last:.1f} s: friction control stopped, applicator OFF"
        )
        if self._stalled:
            return
        self._stalled = True
        if self.manual is not ManualMode.ON and self._applied[0] and self._t_prev is not None:
            # device time of the switch-off: the last sample's, plus the silence
            self._command(False, self._applied[1], self._t_prev + (now - last), None)

    def _sensor_warnings(self, w: dict[str, str]) -> None:
        if self._load_cell_dead() and self._t_prev is not None:
            assert self._force_missing_since is not None
            w["load_cell"] = (
                f"load cell silent for {self._t_prev - self._force_missing_since:.1f} s: "
                "no μ, friction control stopped (segments and look-ahead still on)"
            )
        if not self._accel_ok:
            w["accel_fallback"] = "accelerometer failed: μ from BQMF (no vibration canceller)"

    def _gps_warnings(self, w: dict[str, str]) -> None:
        if self._t_prev is not None and self.positioner.last_fix is None:
            w["gps_lost"] = (
                "no GPS fix yet: friction control only, distance from a held speed of "
                f"{self._speed_mps:.1f} m/s"
            )
        elif self._t_prev is not None and self._position is None:
            w["gps_lost"] = (
                "GPS lost: friction control continues; no new segments or look-ahead "
                "spots (those already ahead are kept by odometer); speed held at "
                f"{self._speed_mps:.1f} m/s"
            )
        elif self._position is not None and self._position.age_s > 1.5:
            w["gps_dead_reckoning"] = (
                f"GPS fix {self._position.age_s:.1f} s old: position dead-reckoned"
            )

    def _uplink_warnings(self, w: dict[str, str]) -> None:
        if self.uplink is None or self.uplink.last is None:
            return
        if self.uplink.last.outcome is Outcome.AUTH:
            w["upload_auth"] = "server refuses the truck's upload token"
        backlog = self.outbox.backlog()
        if backlog.oldest_age_s is not None and backlog.oldest_age_s > BACKLOG_WARN_S:
            w["upload_backlog"] = (
                f"upload backlog {backlog.records} records, oldest "
                f"{backlog.oldest_age_s / 60:.0f} min"
            )
        if backlog.quarantined_batches:
            w["upload_quarantine"] = (
                f"{backlog.quarantined_batches} batch(es) refused by the server, kept aside"
            )

    # -- the operator -------------------------------------------------------------------

    def set_mode(self, mode: str) -> None:
        if mode not in Mode.ALL:
            raise ValueError(f"mode must be one of {Mode.ALL}, got {mode!r}")
        with self._lock:
            log.info("operator: mode %s -> %s", self.mode, mode)
            if mode == Mode.MAP and self.recording is None:
                self.recording = MapRecording(started_at=time.time())
            if mode != Mode.MAP and self.recording is not None:
                self.last_recording, self.recording = self.recording, None
            self.mode = mode

    def set_route(self, zones: ZoneTracker, status: str) -> None:
        """A refreshed route package (the zones already handed to the controller stay)."""
        with self._lock:
            self.zones, self.route_status = zones, status

    def set_manual(self, manual: ManualMode) -> None:
        with self._lock:
            log.info("operator: manual override %s -> %s", self.manual, manual)
            self.manual = manual

    def mark(self, kind: str) -> dict[str, Any]:
        """One tap in map-creation mode: the current position marked as ``kind``."""
        try:
            seg = SegmentKind(kind)
        except ValueError:
            raise ValueError(f"unknown mark {kind!r}; expected one of {MARK_KINDS}") from None
        with self._lock:
            if self.recording is None:
                raise ValueError("marks are taken in map-creation mode only")
            p = self._position
            if p is None:
                raise ValueError("no GPS position to mark")
            mark = {"kind": seg.value, "lat": p.lat, "lon": p.lon, "t": p.t}
            self.recording.marks.append(mark)
            log.info("operator: marked %s at %.6f, %.6f", seg.value, p.lat, p.lon)
            return mark

    def state(self) -> AgentState:
        with self._lock:
            backlog = self.outbox.backlog()
            p = self._position
            advisory = None
            if self._advisory and self._clock() - self._advisory[1] < ADVISORY_SHOW_S:
                advisory = self._advisory[0]
            upload = "off"
            if self.uplink is not None:
                upload = self.uplink.last.outcome.value if self.uplink.last else "starting"
            rec = self.recording
            return AgentState(
                mode=self.mode,
                applicator_on=self._applied[0],
                reason=self._applied[1].value if self._applied[0] else "none",
                manual=self.manual.value,
                mu=self._mu,
                speed_mps=self._speed_mps if self._t_prev is not None else None,
                lat=p.lat if p else None,
                lon=p.lon if p else None,
                position=p.method if p else "none",
                backlog_observations=backlog.observations,
                backlog_events=backlog.events,
                quarantined_batches=backlog.quarantined_batches,
                dropped_observations=backlog.dropped_observations,
                warnings=list(self._warnings.values()),
                alarms=sorted(self._warnings),
                advisory=advisory,
                untreated_m=self.controller.untreated_m,
                patches=self.controller.patches,
                samples=self.samples,
                route_package=self.route_status,
                upload=upload,
                recording_points=len(rec.track) if rec else 0,
                marks=len(rec.marks) if rec else 0,
                run_id=self.run_id,
            )

    def state_json(self) -> dict[str, Any]:
        return asdict(self.state())

    # -- threads ------------------------------------------------------------------------

    def start(self) -> None:
        loops = [
            ("sensor-loop", self._sensor_loop),
            ("gps-loop", self._gps_loop),
            ("watchdog", self._watchdog_loop),
        ]
        if self.uplink is not None:
            loops.append(("uplink", lambda: self.uplink.run(self._stop)))  # type: ignore[union-attr]
        for name, target in loops:
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)

    def _sensor_loop(self) -> None:
        """The 250 Hz loop; it also takes in the fixes the GPS loop queued, in order."""
        while not self._stop.is_set():
            samples: list[SensorSample] = []
            try:
                lines: list[str] = []
                while not self._gps_lines.empty():
                    lines += self._gps_lines.get_nowait()
                if lines:
                    self.on_nmea(lines)
                samples = self.sensors.read()
                self.on_samples(samples)
            except Exception:
                log.exception("sensor loop step failed")
            self._stop.wait(0.004 if not samples else 0.0)

    def _gps_loop(self) -> None:
        """The 1 Hz loop: reads the receiver (polled at 20 Hz) and queues its sentences."""
        while not self._stop.is_set():
            try:
                lines = self.gps.read()
                if lines:
                    self._gps_lines.put(lines)
            except Exception:
                log.exception("GPS loop step failed")
            self._stop.wait(0.05)

    def _watchdog_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.watchdog()
            except Exception:
                log.exception("watchdog step failed")
            self._stop.wait(0.1)

    @property
    def finished(self) -> bool:
        return self.sensors.finished

    def stop(self) -> None:
        """Stop the loops, switch the applicator off, flush everything to disk."""
        self._stop.set()
        for th in self._threads:
            th.join(timeout=5)
        with self._lock:
            while not self._gps_lines.empty():
                self.on_nmea(self._gps_lines.get_nowait())
            if self._applied[0] and self._t_prev is not None:
                self._command(False, self._applied[1], self._t_prev + 1e-3, self._position)
            self.flush()
            self.recorder.close()
        self.applicator.close()
        self.sensors.close()
        self.gps.close()

    def save_recording(self, directory: Path) -> Path | None:
        """Write the last map recording as GeoJSON (to send to the server as a route draft)."""
        rec = self.recording or self.last_recording
        if rec is None:
            return None
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"route-draft-{int(rec.started_at)}.geojson"
        path.write_text(json.dumps(rec.geojson(self.meta.truck_id)))
        return path
