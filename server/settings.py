"""All server settings in one pydantic-settings object, read from the environment."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import AliasChoices, Field, FilePath, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

from domain.units import UnitSystem
from domain.vocabulary import MU_THRESHOLD_DEFAULT


class Settings(BaseSettings):
    """Server configuration.

    Every field can be set by an environment variable ``FRICTIONMAP_<NAME>``;
    the database URL also by the conventional ``DATABASE_URL``.
    """

    model_config = SettingsConfigDict(env_prefix="FRICTIONMAP_", extra="ignore")

    database_url: str | None = Field(
        default=None,
        validation_alias=AliasChoices("DATABASE_URL", "FRICTIONMAP_DATABASE_URL"),
        description="SQLAlchemy URL of the PostGIS database; unset = embedded local cluster.",
    )
    database_read_url: str | None = Field(
        default=None,
        validation_alias=AliasChoices("DATABASE_READ_URL", "FRICTIONMAP_DATABASE_READ_URL"),
        description="SQLAlchemy URL of a streaming hot standby of the database; maps, tiles, "
        "exports and runs read from it while it is up and caught up; unset = all on the primary.",
    )
    read_max_lag_s: float = Field(
        default=5.0,
        ge=0,
        description="reads fall back to the primary when the standby is behind and its last "
        "replayed commit is older than this",
    )
    read_check_interval_s: float = Field(
        default=1.0,
        ge=0,
        description="how long a check of the standby's state (up, lag) is reused; 0 = every read",
    )
    data_dir: Path = Field(
        default=Path(".data"),
        description="Folder of the embedded local PostGIS cluster (used when no DATABASE_URL).",
    )
    local_db_port: int = Field(default=54329, description="TCP port of the embedded cluster.")
    host: str = "127.0.0.1"
    port: int = 8000
    secret_key: str = Field(
        default="",
        description="Key that signs session cookies and user API tokens; empty = a random "
        "key generated on first start and kept in <data_dir>/secret_key (mode 0600).",
    )
    cookie_secure: bool = Field(
        default=False, description="Mark the session cookie Secure (set behind HTTPS)."
    )
    login_attempts_per_account: int = Field(
        default=10, ge=1, description="log-in attempts per user name per login_window_s"
    )
    login_attempts_per_address: int = Field(
        default=50, ge=1, description="log-in attempts per client address per login_window_s"
    )
    login_window_s: float = Field(default=300.0, gt=0, description="log-in throttling window")
    password_hash_slots: int = Field(
        default=4, ge=1, description="password hashes (argon2, 64 MiB each) run at once"
    )
    max_upload_bytes: int = Field(
        default=8 * 1024 * 1024,
        gt=0,
        description="Largest truck upload or route draft, compressed and decompressed.",
    )
    max_body_bytes: int = Field(
        default=1024 * 1024, gt=0, description="Largest body of every other request."
    )
    tile_url: str = Field(
        default="https://tile.openstreetmap.org/{z}/{x}/{y}.png",
        description="Base-map tile URL template; empty for no base map.",
    )
    map_refresh_interval_s: float = Field(
        default=2.0, ge=0, description="background friction-map refresh period; 0 = on read only"
    )
    mu_threshold: float = Field(
        default=MU_THRESHOLD_DEFAULT, description="μ below which road counts slippery."
    )
    public_feed: bool = Field(
        default=False,
        description="Serve the OGC API - Features feed under /ogc (and the /public map) to "
        "anonymous clients; off = signed-in users only.",
    )
    public_feed_delay_s: float = Field(
        default=1800.0,
        ge=0,
        description="The feed shows only data older than now minus this many seconds.",
    )
    units: UnitSystem = Field(
        default=UnitSystem.US,
        description="Units the pages show: us (mi, ft, mph) or metric (km, m, km/h).",
    )
    # cross-calibration of the fleet's wheels (server/services/fleet_calibration.py)
    fleet_calibration_bucket_s: float = Field(
        default=1800.0,
        ge=60,
        le=86_400,
        description="Passes over one road piece within one bucket of this many seconds "
        "(and no treatment between) read the same surface.",
    )
    fleet_calibration_bias_mu: float = Field(
        default=0.05, gt=0, le=1, description="A wheel's bias (μ) from this size is flagged."
    )
    fleet_calibration_gain: float = Field(
        default=0.08, gt=0, le=1, description="A wheel's gain off 1 by this much is flagged."
    )
    fleet_calibration_min_pairs: int = Field(
        default=30, ge=1, description="Pairs with other wheels a wheel needs to be judged."
    )

    alert_interval_s: float = Field(
        default=5.0,
        ge=0,
        description="how often the alert worker looks for offline trucks and sends due "
        "deliveries; 0 = no worker",
    )
    alert_offline_after_s: float = Field(
        default=600.0,
        gt=0,
        description="a truck that reported within the shift and then sent nothing for this "
        "long is offline",
    )
    alert_shift_s: float = Field(
        default=12 * 3600.0,
        gt=0,
        description="a truck counts as on shift when its last report is at most this old",
    )
    alert_offline_moving_mps: float = Field(
        default=1.0,
        ge=0,
        description="only a truck last seen moving at least this fast can go offline (one "
        "that parks and shuts down at the end of its shift stops first)",
    )
    alert_wheel_check_s: float = Field(
        default=3600.0,
        gt=0,
        description="how often the alert worker re-fits the fleet's wheels "
        "(cross-calibration over the last alert_wheel_window_s) to alert flagged ones",
    )
    alert_wheel_window_s: float = Field(
        default=7 * 86400.0,
        gt=0,
        le=31 * 86400.0,
        description="the window of that fit (the supervisor map's 'Wheels flagged' uses 7 days)",
    )
    alert_max_attempts: int = Field(
        default=8, ge=1, le=50, description="tries of one delivery before it is failed"
    )
    alert_retry_base_s: float = Field(
        default=30.0,
        gt=0,
        description="wait after the first failed try; doubled after each further failure",
    )
    alert_retry_max_s: float = Field(
        default=3600.0, gt=0, description="longest wait between two tries of a delivery"
    )
    alert_timeout_s: float = Field(
        default=10.0, gt=0, le=120, description="time limit of one webhook POST or SMTP session"
    )
    webhook_allow_private: bool = Field(
        default=False,
        description="let webhooks reach loopback, private and link-local addresses (off: "
        "refused at creation and at each delivery; see docs/server.md, alerts)",
    )
    smtp_host: str = Field(default="", description="SMTP server for alert e-mail; empty = none")
    smtp_port: int = Field(default=587, ge=1, le=65535)
    smtp_tls: Literal["starttls", "ssl", "none"] = Field(
        default="starttls",
        description="starttls (submission port 587), ssl (implicit TLS, 465) or none",
    )
    smtp_ca_file: FilePath | None = Field(
        default=None,
        description="PEM file of the CA certificates that sign the SMTP server's TLS "
        "certificate, trusted instead of the system's (a DOT's own CA); unset = the "
        "system's. The certificate and its host name are always checked.",
    )
    smtp_user: str = Field(
        default="", description="SMTP log-in; empty = no AUTH (never sent without TLS)"
    )
    smtp_password: SecretStr = Field(default=SecretStr(""))
    smtp_from: str = Field(
        default="frictionmap@localhost", description="From address of alert e-mail"
    )

    def resolved_database_url(self) -> str:
        """The database URL, or the embedded cluster's URL when none is configured."""
        if self.database_url:
            return normalise_database_url(self.database_url)
        from server.localdb import LocalCluster

        return LocalCluster(self.data_dir / "postgres", port=self.local_db_port).url("frictionmap")

    def resolved_read_url(self) -> str | None:
        """The standby's URL (psycopg driver), or None when reads go to the primary."""
        return normalise_database_url(self.database_read_url) if self.database_read_url else None


def normalise_database_url(url: str) -> str:
    """Use the psycopg 3 driver for plain ``postgresql://`` URLs."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (tests build their own ``Settings`` instead)."""
    return Settings()
