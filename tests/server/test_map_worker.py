"""The background worker keeps the friction map current without any map read."""

from __future__ import annotations

import time
from datetime import UTC, datetime, timedelta

from fastapi.testclient import TestClient
from sqlalchemy import text

from server.app import create_app
from server.models.users import Role
from server.settings import Settings
from tests.server.fleet import Accounts
from tests.server.map_seed import RunPlan, create_route, upload_run


def _queued(client: TestClient) -> int:
    with client.app.state.session_factory() as s:  # type: ignore[attr-defined]
        return int(s.execute(text("SELECT count(*) FROM map_refresh_queue")).scalar_one())


def _spots(client: TestClient) -> int:
    with client.app.state.session_factory() as s:  # type: ignore[attr-defined]
        return int(s.execute(text("SELECT count(*) FROM slippery_spots")).scalar_one())


def _upload_icy_run(client: TestClient, settings: Settings) -> None:
    with client.app.state.session_factory() as session:  # type: ignore[attr-defined]
        accounts = Accounts(session, settings.secret_key)
        create_route(client, accounts)
        start = datetime.now(UTC) - timedelta(minutes=5)
        upload_run(
            client, accounts.headers(Role.TRUCK), RunPlan(start, [(200.0, 300.0, 0.15)]), "r1"
        )


def test_worker_drains_the_queue_between_reads(settings: Settings) -> None:
    with TestClient(create_app(settings.model_copy(update={"map_refresh_interval_s": 0.2}))) as c:
        _upload_icy_run(c, settings)
        deadline = time.monotonic() + 20
        while _queued(c) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _queued(c) == 0
        assert _spots(c) == 1  # the icy stretch became a spot with no map request made


def test_without_the_worker_the_queue_waits_for_a_read(settings: Settings) -> None:
    with TestClient(create_app(settings.model_copy(update={"map_refresh_interval_s": 0}))) as c:
        _upload_icy_run(c, settings)
        time.sleep(1.0)
        assert _queued(c) == 1 and _spots(c) == 0
