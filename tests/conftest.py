"""Fixtures shared by every test: a real PostGIS, fresh migrated databases, the app."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import Engine

from server.db import make_engine
from server.settings import Settings
from tests.postgis import PostgisServer, fresh_database, migrated_template, start_postgis_server


@pytest.fixture(scope="session")
def postgis_server() -> Iterator[PostgisServer]:
    yield from start_postgis_server()


@pytest.fixture(scope="session")
def template_db(postgis_server: PostgisServer) -> str:
    return migrated_template(postgis_server)


@pytest.fixture()
def database_url(postgis_server: PostgisServer, template_db: str) -> Iterator[str]:
    """URL of a fresh database migrated to head (cloned from the migrated template)."""
    yield from fresh_database(postgis_server, template_db)


@pytest.fixture()
def empty_database_url(postgis_server: PostgisServer) -> Iterator[str]:
    """URL of a fresh database with no migrations applied."""
    yield from fresh_database(postgis_server, None)


@pytest.fixture()
def engine(database_url: str) -> Iterator[Engine]:
    eng = make_engine(database_url, pool_size=2)
    yield eng
    eng.dispose()


@pytest.fixture()
def settings(database_url: str, tmp_path_factory: pytest.TempPathFactory) -> Settings:
    return Settings(
        database_url=database_url,
        data_dir=tmp_path_factory.mktemp("data"),
        secret_key="test-secret",
        tile_url="",
        map_refresh_interval_s=0,  # deterministic: the map refreshes on read (worker: own test)
        alert_interval_s=0,  # deterministic: tests step the alert worker with their own clock
    )
