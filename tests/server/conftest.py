"""Server test fixtures: the app on a fresh migrated PostGIS database, a client, accounts."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from server.app import create_app
from server.settings import Settings
from tests.server.fleet import Accounts


@pytest.fixture()
def app(settings: Settings) -> FastAPI:
    return create_app(settings)


@pytest.fixture()
def client(app: FastAPI) -> Iterator[TestClient]:
    with TestClient(app) as c:
        yield c


@pytest.fixture()
def session(app: FastAPI) -> Iterator[Session]:
    s = app.state.session_factory()
    yield s
    s.close()


@pytest.fixture()
def accounts(session: Session, settings: Settings) -> Accounts:
    return Accounts(session, settings.secret_key)
