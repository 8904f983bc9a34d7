"""All server settings in one pydantic-settings object, read from the environment."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import AliasChoices, Field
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
    data_dir: Path = Field(
        default=Path(".data"),
        description="Folder of the embedded local PostGIS cluster (used when no DATABASE_URL).",
    )
    local_db_port: int = Field(default=54329, description="TCP port of the embedded cluster.")
    host: str = "127.0.0.1"
    port: int = 8000
    secret_key: str = Field(
        default="change-me-in-production",
        description="Key that signs browser session cookies.",
    )
    cookie_secure: bool = Field(
        default=False, description="Mark the session cookie Secure (set behind HTTPS)."
    )
    max_upload_bytes: int = Field(default=8 * 1024 * 1024, description="Largest accepted body.")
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
    units: UnitSystem = Field(
        default=UnitSystem.US,
        description="Units the pages show: us (mi, ft, mph) or metric (km, m, km/h).",
    )

    def resolved_database_url(self) -> str:
        """The database URL, or the embedded cluster's URL when none is configured."""
        if self.database_url:
            return normalise_database_url(self.database_url)
        from server.localdb import LocalCluster

        return LocalCluster(self.data_dir / "postgres", port=self.local_db_port).url("frictionmap")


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
