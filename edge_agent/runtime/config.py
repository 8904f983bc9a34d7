"""``truck.toml``: the agent's configuration, validated with clear errors naming the key.

See ``examples/truck.toml`` for every key with a comment; ``docs/edge-agent.md`` for how
they fit together.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from domain.landing import DROP_HEIGHT_DEFAULT_M
from domain.units import UnitSystem
from domain.vocabulary import MU_THRESHOLD_DEFAULT, ApplicatorKind


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TruckSection(_Section):
    id: str = Field(min_length=1, max_length=64)
    sample_rate_hz: float = Field(default=250.0, gt=0)
    wheel_to_applicator_m: float = Field(default=6.0, ge=0, le=50)
    vertical_load_n: float = Field(default=900.0, gt=0)
    slip_angle_deg: float = Field(default=6.0)
    applicator_kind: ApplicatorKind = ApplicatorKind.ZERO_VELOCITY
    applicator_delay_s: float = Field(default=0.25, ge=0, le=5)
    drop_height_m: float = Field(default=DROP_HEIGHT_DEFAULT_M, ge=0, le=5)


class EstimatorSection(_Section):
    method: Literal["lms", "xcorr", "bqmf", "lowpass"] = "lms"
    calibration: Path | None = None
    detection_delay_s: float = Field(default=0.15, ge=0, le=2)
    """Estimator latency (report §3.4 measured 150 ms): wheel-found patches are back-dated."""
    mu_threshold: float = Field(default=MU_THRESHOLD_DEFAULT, gt=0, lt=1.5)


class ControlSection(_Section):
    pre_m: float = Field(default=0.5, ge=0)
    post_m: float = Field(default=0.5, ge=0)
    min_on_s: float = Field(default=0.5, ge=0)
    merge_gap_m: float = Field(default=3.0, ge=0)
    lookahead_margin_m: float = Field(default=3.0, ge=0)
    """Look-ahead spots are widened by this much at each end (GPS error)."""
    route_match_m: float = Field(default=25.0, gt=0)
    """The truck is on a route when within this distance of its line."""
    zones_ahead_m: float = Field(default=400.0, gt=0)


class SensorsSection(_Section):
    source: Literal["sim", "replay", "serial"]
    scenario: Path | None = None
    run_dir: Path | None = None
    port: str | None = None
    baudrate: int = 230400
    speed: float = Field(default=1.0, gt=0, le=100)
    """Replay / simulation speed relative to real time."""

    @model_validator(mode="after")
    def _needs(self) -> SensorsSection:
        need = {"sim": "scenario", "replay": "run_dir", "serial": "port"}[self.source]
        if getattr(self, need) is None:
            raise ValueError(f"sensors.source = {self.source!r} needs sensors.{need}")
        return self


class GpsSection(_Section):
    source: Literal["serial", "file", "none", "sensors"] = "sensors"
    """``sensors``: the GPS sentences come with the sensor source (replay, simulator)."""
    port: str | None = None
    path: Path | None = None
    baudrate: int = 4800
    max_age_s: float = Field(default=3.0, gt=0)
    """Without a fix for this long the GPS counts as lost."""

    @model_validator(mode="after")
    def _needs(self) -> GpsSection:
        if self.source == "serial" and self.port is None:
            raise ValueError("gps.source = 'serial' needs gps.port")
        if self.source == "file" and self.path is None:
            raise ValueError("gps.source = 'file' needs gps.path")
        return self


class ApplicatorSection(_Section):
    driver: Literal["sim", "serial"] = "sim"
    port: str | None = None
    baudrate: int = 9600

    @model_validator(mode="after")
    def _needs(self) -> ApplicatorSection:
        if self.driver == "serial" and self.port is None:
            raise ValueError("applicator.driver = 'serial' needs applicator.port")
        return self


class ServerSection(_Section):
    url: str | None = None
    token: str | None = None
    token_file: Path | None = None
    upload_path: str = "/api/v1/uploads"
    package_path: str = "/api/v1/routes/packages/mine"
    route_draft_path: str = "/api/v1/routes/drafts"
    timeout_s: float = Field(default=10.0, gt=0)

    def resolved_token(self) -> str | None:
        if self.token is not None:
            return self.token
        if self.token_file is not None:
            try:
                return self.token_file.read_text().strip()
            except OSError as exc:
                raise ConfigError(f"server.token_file {self.token_file}: {exc}") from exc
        return None


class StorageSection(_Section):
    dir: Path = Path("truck-data")
    max_observations: int = Field(default=2_000_000, ge=1)


class ScreenSection(_Section):
    enabled: bool = True
    host: str = "127.0.0.1"
    port: int = Field(default=8470, ge=0, le=65535)
    force_on_timeout_s: float = Field(
        default=120.0, gt=0, le=3600, description="Force ON goes back to auto after this"
    )
    units: UnitSystem = UnitSystem.US


class AgentConfig(_Section):
    truck: TruckSection
    estimator: EstimatorSection = EstimatorSection()
    control: ControlSection = ControlSection()
    sensors: SensorsSection
    gps: GpsSection = GpsSection()
    applicator: ApplicatorSection = ApplicatorSection()
    server: ServerSection = ServerSection()
    storage: StorageSection = StorageSection()
    screen: ScreenSection = ScreenSection()


class ConfigError(ValueError):
    """The configuration file is unusable; the message names the file and the key."""


def load_config(path: Path) -> AgentConfig:
    """Read and validate ``truck.toml``; relative paths are relative to its folder."""
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    try:
        cfg = AgentConfig.model_validate(raw)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '(top)'}: {err['msg']}"
            for err in exc.errors()
        )
        raise ConfigError(f"{path}: {problems}") from None
    base = path.parent
    for section, key in (
        (cfg.estimator, "calibration"),
        (cfg.sensors, "scenario"),
        (cfg.sensors, "run_dir"),
        (cfg.gps, "path"),
        (cfg.server, "token_file"),
    ):
        value = getattr(section, key)
        if value is not None and not value.is_absolute():
            setattr(section, key, base / value)
    cfg.storage.dir = cfg.storage.dir.expanduser()
    if not cfg.storage.dir.is_absolute():
        cfg.storage.dir = base / cfg.storage.dir
    return cfg
