"""The agent: the report's dual real-time loop (§3.6) wired to control, recording and upload.

* the **sensor loop** (250 Hz): each sample goes through the per-sample pipeline
  (:mod:`edge_agent.runtime.pipeline`: record, estimate, locate, zones, control,
  actuate - the stage that switches the applicator - and observe); once a second what it
  produced goes to the outbox;
* the **GPS loop** (1 Hz): reads the receiver and queues its sentences; the sensor loop
  takes them in before its next samples (so fixes and samples stay in time order however
  busy the machine is): recorded, parsed, the causal positioner updated (dead-reckoned
  past the last fix, interpolated when a fix arrives ahead of the samples);
* the **watchdog** (10 Hz): :mod:`edge_agent.runtime.watchdog`.

:class:`Agent` builds the stages, runs the loops in threads (:meth:`Agent.start`) and is
the operator screen's and the tests' one handle (tests feed it samples and lines with
:meth:`on_samples` / :meth:`on_nmea`). Every state change an operator should see is in
:meth:`Agent.state`; the operator's own choices are :mod:`edge_agent.runtime.operator`.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from domain.route_package import RoutePackage
from edge_agent.applicator import Applicator
from edge_agent.calibration import Calibration
from edge_agent.control import ApplicatorController, ControllerConfig, LandingModel, ManualMode
from edge_agent.estimator import EstimatorConfig, FrictionEstimator, make_estimator
from edge_agent.gps import Fix, NmeaParser
from edge_agent.outbox import Outbox
from edge_agent.runlog import RunMeta, RunWriter, SensorSample
from edge_agent.runtime.config import AgentConfig
from edge_agent.runtime.operator import MapRecording, Mode, OperatorState
from edge_agent.runtime.pipeline import (
    Actuate,
    Control,
    Estimate,
    LivePositioner,
    Locate,
    Observe,
    Outgoing,
    Record,
    Stage,
    Zones,
    run_stages,
)
from edge_agent.runtime.route import ZoneTracker
from edge_agent.runtime.sources import GpsSource, SensorSource
from edge_agent.runtime.watchdog import Watchdog
from edge_agent.uplink import Uplink

__all__ = ["Agent", "AgentState", "MapRecording", "Mode"]

log = logging.getLogger(__name__)

FLUSH_PERIOD_S = 1.0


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
        # a replay's GPS keeps pace with its samples only when read in the same loop
        self._gps_in_sensor_loop = bool(getattr(gps, "paced_by_sensor_loop", False))
        self.outbox, self.uplink = outbox, uplink
        self.calibration_id = calibration_id
        self.base_calibration_id = calibration_id
        """the truck's own calibration; a fleet correction goes on top of it"""
        self.route_status = route_status
        self._clock = clock
        self.run_id = run_dir.name
        self.recorder = RunWriter(run_dir, meta)
        self.parser = NmeaParser()
        self.operator = OperatorState(clock)
        self.outgoing = Outgoing()
        landing = LandingModel(
            meta.wheel_to_applicator_m,
            meta.applicator.kind,
            meta.applicator.delay_s,
            cfg.truck.drop_height_m,
        )
        c = cfg.control
        self.controller = ApplicatorController(
            ControllerConfig(
                landing,
                detection_delay_s=cfg.estimator.detection_delay_s,
                pre_m=c.pre_m,
                post_m=c.post_m,
                min_on_s=c.min_on_s,
                merge_gap_m=c.merge_gap_m,
            )
        )
        # One anti-chatter rule on the truck: the controller's minimum on-time
        # ([control] min_on_s), which covers every reason to treat. The estimator's own
        # (its decisions, what replay writes as events) would hold a wheel-found patch
        # open on top of it, so the truck's estimator decides without one.
        estimator = make_estimator(
            cfg.estimator.method,
            meta,
            calibration,
            EstimatorConfig(threshold_mu=cfg.estimator.mu_threshold, min_on_s=0.0),
        )
        # the stages, each owning its state; the order is the per-sample path
        self.positioner = LivePositioner(cfg.gps.max_age_s)
        self.record = Record(self.recorder)
        self.estimate = Estimate(estimator)
        self.locate = Locate(self.positioner, meta.sample_rate_hz)
        self.zones_stage = Zones(zones, self.locate)
        self.control = Control(self.controller, self.locate, self.operator, cfg.screen.units)
        self.actuate = Actuate(applicator, self.locate, self.outgoing, lambda: self.stalled)
        self.observe = Observe(
            self.locate, self.controller, self.outgoing, calibrated=calibration_id is not None
        )
        self._take_correction(zones.package)
        self.stages: list[Stage] = [
            self.record,
            self.estimate,
            self.locate,
            self.zones_stage,
            self.control,
            self.actuate,
            self.observe,
        ]
        self.watch = Watchdog(
            clock,
            self.estimate,
            self.locate,
            self.positioner,
            self.actuate,
            self.operator,
            outbox,
            uplink,
        )
        self._lock = threading.RLock()
        self._last_flush_wall = clock()
        self._threads: list[threading.Thread] = []
        self._gps_lines: queue.SimpleQueue[list[str]] = queue.SimpleQueue()
        self._stop = threading.Event()

    # -- what the stages own, by name -------------------------------------------------

    @property
    def estimator(self) -> FrictionEstimator:
        return self.estimate.estimator

    @property
    def zones(self) -> ZoneTracker:
        return self.zones_stage.tracker

    @property
    def stalled(self) -> bool:
        return self.watch.stalled

    @property
    def samples(self) -> int:
        return self.record.samples

    @property
    def unlocated_observations(self) -> int:
        return self.observe.unlocated

    @property
    def mode(self) -> str:
        return self.operator.mode

    @property
    def manual(self) -> ManualMode:
        return self.operator.manual

    @property
    def recording(self) -> MapRecording | None:
        return self.operator.recording

    # -- the sensor loop ----------------------------------------------------------------

    def on_samples(self, samples: Sequence[SensorSample]) -> None:
        with self._lock:
            if samples:
                self.watch.samples_arrived()
                self.parser.hint_time(samples[0].t)  # dates a GGA-only receiver's fixes
            for sample in samples:
                run_stages(self.stages, sample)
            if self._clock() - self._last_flush_wall >= FLUSH_PERIOD_S:
                self.flush()

    def flush(self) -> None:
        """Queue what was gathered into the outbox (one transaction) and flush the log."""
        with self._lock:
            self._last_flush_wall = self._clock()
            self.outgoing.flush(self.outbox, self.run_id, self.calibration_id)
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
                self.operator.on_fix(fix)
            if lines:
                self.recorder.gps.flush()
        return fixes

    # -- the watchdog -------------------------------------------------------------------

    def watchdog(self) -> dict[str, str]:
        """Check every source of trouble; returns the current warnings (code -> text)."""
        with self._lock:
            return self.watch.check()

    # -- the operator -------------------------------------------------------------------

    def set_mode(self, mode: str) -> None:
        with self._lock:
            self.operator.set_mode(mode)

    def set_route(self, zones: ZoneTracker, status: str) -> None:
        """A refreshed route package (the zones already handed to the controller stay)."""
        with self._lock:
            self.zones_stage.tracker, self.route_status = zones, status
            self._take_correction(zones.package)

    def _take_correction(self, package: RoutePackage | None) -> None:
        """Apply the fleet's wheel correction the package carries (an admin accepted it),
        when it was made for this truck's own calibration; drop one no longer carried.
        What was observed before goes out under the calibration id it was measured with."""
        advice = package.wheel_correction if package is not None else None
        if advice is not None and advice.base_calibration_id != self.base_calibration_id:
            log.warning(
                "fleet wheel correction %s is for calibration %r, the truck runs %r: ignored",
                advice.calibration_id,
                advice.base_calibration_id,
                self.base_calibration_id,
            )
            advice = None
        new_id = advice.calibration_id if advice is not None else self.base_calibration_id
        if new_id != self.calibration_id:
            self.outgoing.flush(self.outbox, self.run_id, self.calibration_id)
            log.info("calibration id %r -> %r (fleet correction)", self.calibration_id, new_id)
        self.observe.correction, self.calibration_id = advice, new_id

    def set_manual(self, manual: ManualMode) -> None:
        with self._lock:
            self.operator.set_manual(manual)

    def mark(self, kind: str) -> dict[str, Any]:
        """One tap in map-creation mode: the current position marked as ``kind``."""
        with self._lock:
            return self.operator.mark(kind, self.locate.position)

    def state(self) -> AgentState:
        with self._lock:
            backlog = self.outbox.backlog()
            p = self.locate.position
            upload = "off"
            if self.uplink is not None:
                upload = self.uplink.last.outcome.value if self.uplink.last else "starting"
            rec = self.operator.recording
            on, reason = self.actuate.on, self.actuate.reason
            return AgentState(
                mode=self.operator.mode,
                applicator_on=on,
                reason=reason.value if on else "none",
                manual=self.operator.manual.value,
                mu=self.estimate.mu,
                speed_mps=self.locate.speed_mps if self.locate.t_prev is not None else None,
                lat=p.lat if p else None,
                lon=p.lon if p else None,
                position=p.method if p else "none",
                backlog_observations=backlog.observations,
                backlog_events=backlog.events,
                quarantined_batches=backlog.quarantined_batches,
                dropped_observations=backlog.dropped_observations,
                warnings=list(self.watch.warnings.values()),
                alarms=sorted(self.watch.warnings),
                advisory=self.operator.advisory,
                untreated_m=self.controller.untreated_m,
                patches=self.controller.patches,
                samples=self.record.samples,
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
        loops = [("sensor-loop", self._sensor_loop), ("watchdog", self._watchdog_loop)]
        if not self._gps_in_sensor_loop:
            loops.append(("gps-loop", self._gps_loop))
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
                if self._gps_in_sensor_loop:
                    lines += self.gps.read()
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
            self.actuate.switch_off_after_last_sample(self.locate.position)
            self.flush()
            self.recorder.close()
        self.applicator.close()
        self.sensors.close()
        self.gps.close()

    def save_recording(self, directory: Path) -> Path | None:
        """Write the last map recording as GeoJSON (to send to the server as a route draft)."""
        rec = self.operator.recording or self.operator.last_recording
        if rec is None:
            return None
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"route-draft-{int(rec.started_at)}.geojson"
        path.write_text(json.dumps(rec.geojson(self.meta.truck_id)))
        return path
