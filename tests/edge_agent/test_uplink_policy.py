"""The uplink's retry policy against the real fleet server (uvicorn, real PostGIS).

* The server's database is down: uploads answer 503 with Retry-After; the truck keeps the
  batch and retries it (honouring Retry-After) until the database is back.
* The server refuses a batch with a 4xx (here 422, an unset device clock): the batch is
  set aside in the outbox with the server's message logged, and never sent again.
"""

from __future__ import annotations

import logging
import random
import socket
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from sqlalchemy import text

from domain.upload import ObservationIn
from domain.vocabulary import ApplicatorKind
from edge_agent.outbox import Outbox
from edge_agent.uplink import Outcome, Uplink, UplinkConfig
from server.db import make_engine, make_session_factory
from server.errors import DATABASE_RETRY_AFTER_S
from server.schemas.trucks import TruckCreate
from server.services import trucks as truck_service
from server.settings import Settings
from tests.browser.conftest import LiveServer, run_live_server


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens there once closed


@pytest.fixture()
def server(settings: Settings) -> Iterator[LiveServer]:
    yield from run_live_server(settings)


@pytest.fixture()
def server_without_database(settings: Settings) -> Iterator[LiveServer]:
    dead = f"postgresql+psycopg://nobody@127.0.0.1:{_closed_port()}/frictionmap"
    yield from run_live_server(settings.model_copy(update={"database_url": dead}))


@pytest.fixture()
def token(settings: Settings) -> str:
    assert settings.database_url is not None
    engine = make_engine(settings.database_url, pool_size=1)
    with make_session_factory(engine)() as session:
        created = truck_service.create_truck(
            session,
            TruckCreate(
                name="plow-9", applicator_kind=ApplicatorKind.CONVENTIONAL, wheel_to_applicator_m=4
            ),
        )
    engine.dispose()
    return created.token


def outbox(tmp_path: Path, start: datetime, n: int = 5) -> Outbox:
    box = Outbox(tmp_path / "outbox.sqlite")
    box.put(
        "run-1",
        [
            ObservationIn(t=start + timedelta(seconds=i), lat=45.0, lon=-93.2 + 1e-5 * i, mu=0.5)
            for i in range(n)
        ],
    )
    return box


def uplink(box: Outbox, base_url: str, token: str) -> Uplink:
    config = UplinkConfig(base_url=base_url, token=token, backoff_base_s=0.5, backoff_max_s=30)
    return Uplink(box, config, rng=random.Random(1))


def test_database_outage_is_503_and_the_batch_is_retried_until_stored(
    tmp_path: Path,
    server: LiveServer,
    server_without_database: LiveServer,
    token: str,
    settings: Settings,
) -> None:
    box = outbox(tmp_path, datetime.now(UTC) - timedelta(minutes=5))
    down = uplink(box, server_without_database.base_url, token)
    for _attempt in (1, 2):
        result = down.upload_once()
        assert result.outcome is Outcome.RETRY and result.status == 503, result
        assert result.retry_after_s == DATABASE_RETRY_AFTER_S
        assert down.wait_s(result) >= DATABASE_RETRY_AFTER_S  # Retry-After honoured
        assert box.backlog().pending_batches == 1 and box.quarantined() == []
    up = uplink(box, server.base_url, token)
    result = up.upload_once()
    assert result.outcome is Outcome.ACKED, result
    assert box.backlog().pending_batches == 0
    assert settings.database_url is not None
    engine = make_engine(settings.database_url, pool_size=1)
    with engine.connect() as conn:
        assert conn.execute(text("SELECT count(*) FROM observations")).scalar_one() == 5
    engine.dispose()


def test_a_batch_refused_with_4xx_is_set_aside_with_the_reason_never_retried(
    tmp_path: Path, server: LiveServer, token: str, caplog: pytest.LogCaptureFixture
) -> None:
    box = outbox(tmp_path, datetime(2006, 6, 1, tzinfo=UTC))  # a receiver past a GPS rollover
    link = uplink(box, server.base_url, token)
    with caplog.at_level(logging.ERROR, logger="edge_agent.uplink"):
        result = link.upload_once()
    assert result.outcome is Outcome.QUARANTINED and result.status == 422, result
    [(_, reason)] = box.quarantined()
    assert reason.startswith("422") and "time_too_early" in reason
    assert any("time_too_early" in r.getMessage() for r in caplog.records)
    assert link.wait_s(result) == 0.0
    assert link.upload_once().outcome is Outcome.IDLE  # not sent again
