"""Build an :class:`Agent` from ``truck.toml``: sources, applicator, outbox, uplink, package."""

from __future__ import annotations

import logging
import subprocess
import sys
import tempfile
from datetime import UTC, datetime
from pathlib import Path

import httpx

from edge_agent.applicator import Applicator, SerialRelayApplicator, SimulatedApplicator
from edge_agent.calibration import Calibration, load_calibration
from edge_agent.control import LandingModel
from edge_agent.outbox import Outbox
from edge_agent.runlog import ApplicatorMeta, RunMeta
from edge_agent.runtime.agent import Agent
from edge_agent.runtime.config import AgentConfig, ConfigError
from edge_agent.runtime.route import RoutePackageStore, ZoneTracker
from edge_agent.runtime.sources import (
    FileGpsSource,
    GpsSource,
    NoGps,
    ReplaySource,
    SensorSource,
    SerialGpsSource,
    SerialSensorSource,
)
from edge_agent.uplink import Uplink, UplinkConfig

log = logging.getLogger(__name__)


def _meta_from_config(cfg: AgentConfig) -> RunMeta:
    t = cfg.truck
    return RunMeta(
        truck_id=t.id,
        sample_rate_hz=t.sample_rate_hz,
        wheel_to_applicator_m=t.wheel_to_applicator_m,
        vertical_load_n=t.vertical_load_n,
        slip_angle_deg=t.slip_angle_deg,
        applicator=ApplicatorMeta(kind=t.applicator_kind, delay_s=t.applicator_delay_s),
    )


def simulate_to_run(scenario: Path, out_dir: Path) -> Path:
    """The lab's simulator on ``scenario`` into ``out_dir``; returns the run directory.

    Runs ``edge-agent simulate`` in a child process: the agent then replays the run log
    like any other, and its own process never loads the lab nor keeps the simulator's
    arrays (the truck's memory stays the truck's). Needs ``frictionmap[lab]``.
    """
    cmd = [sys.executable, "-m", "edge_agent.cli", "simulate", str(scenario)]
    proc = subprocess.run(
        [*cmd, "--out", str(out_dir), "--no-calibration"], capture_output=True, text=True
    )
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"]
        why = lines[-1].removeprefix("error: ")
        if "ModuleNotFoundError" in proc.stderr:
            why += " (sensors.source = 'sim' needs the lab: pip install 'frictionmap[lab]')"
        raise ConfigError(f"sensors.scenario {scenario}: {why}")
    return out_dir


def make_sources(cfg: AgentConfig, work: Path) -> tuple[SensorSource, GpsSource, RunMeta]:
    """The sensor and GPS sources; replay and simulation bring their truck's meta."""
    s = cfg.sensors
    meta = _meta_from_config(cfg)
    sensors: SensorSource
    gps: GpsSource
    replay: ReplaySource | None = None
    if s.source == "replay":
        assert s.run_dir is not None
        replay = ReplaySource(s.run_dir, speed=s.speed)
    elif s.source == "sim":
        assert s.scenario is not None
        replay = ReplaySource(simulate_to_run(s.scenario, work / "sim"), speed=s.speed)
    if replay is not None:
        sensors, meta = replay, replay.meta
    else:
        assert s.port is not None
        sensors = SerialSensorSource(s.port, meta.sample_rate_hz, s.baudrate)
    g = cfg.gps
    if g.source == "sensors":
        gps = replay.gps if replay is not None else NoGps()
    elif g.source == "serial":
        assert g.port is not None
        gps = SerialGpsSource(g.port, g.baudrate)
    elif g.source == "file":
        assert g.path is not None
        gps = FileGpsSource(g.path)
    else:
        gps = NoGps()
    return sensors, gps, meta


def make_applicator(cfg: AgentConfig, meta: RunMeta) -> Applicator:
    if cfg.applicator.driver == "serial":
        assert cfg.applicator.port is not None
        return SerialRelayApplicator(cfg.applicator.port, cfg.applicator.baudrate)
    return SimulatedApplicator(
        LandingModel(
            meta.wheel_to_applicator_m,
            meta.applicator.kind,
            meta.applicator.delay_s,
            cfg.truck.drop_height_m,
        )
    )


def load_package(cfg: AgentConfig, token: str | None) -> tuple[ZoneTracker, str]:
    store = RoutePackageStore(cfg.storage.dir / "packages")
    if cfg.server.url and token:
        with httpx.Client(timeout=cfg.server.timeout_s) as client:
            package = store.refresh(
                client, cfg.server.url.rstrip("/") + cfg.server.package_path, token
            )
    else:
        package = store.cached()
        store.status = "cached (no server configured)" if package else "no package"
    c = cfg.control
    tracker = ZoneTracker(package, c.route_match_m, c.zones_ahead_m, c.lookahead_margin_m)
    return tracker, store.status


def build_agent(cfg: AgentConfig) -> Agent:
    """Everything the truck runs, from its configuration (raises ConfigError/OSError)."""
    storage = cfg.storage.dir
    storage.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="edge-agent-", dir=storage))
    sensors, gps, meta = make_sources(cfg, work)
    calibration: Calibration | None = None
    calibration_id = None
    if cfg.estimator.calibration is not None:
        calibration = load_calibration(cfg.estimator.calibration)
        calibration_id = cfg.estimator.calibration.stem[:64]
    token = cfg.server.resolved_token()
    outbox = Outbox(storage / "outbox.sqlite", max_observations=cfg.storage.max_observations)
    uplink = None
    if cfg.server.url and token:
        uplink = Uplink(
            outbox,
            UplinkConfig(
                base_url=cfg.server.url,
                token=token,
                path=cfg.server.upload_path,
                timeout_s=cfg.server.timeout_s,
            ),
        )
    tracker, status = load_package(cfg, token)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    run_dir = storage / "runs" / f"{meta.truck_id}-{stamp}"
    return Agent(
        cfg,
        meta,
        sensors,
        gps,
        make_applicator(cfg, meta),
        outbox,
        uplink,
        tracker,
        run_dir,
        calibration=calibration,
        calibration_id=calibration_id,
        route_status=status,
    )
