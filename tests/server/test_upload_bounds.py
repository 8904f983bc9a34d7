"""A batch's times are bounded: plausible (not before 2008, not minutes ahead of receipt)
and within 24 h of each other, so one upload cannot make hundreds of partitions or a run
that starts in 2000. Refused batches store nothing, partitions included."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from domain.upload import EARLIEST_TIME, MAX_BATCH_SPAN_S, MAX_FUTURE_S
from server.models import Role
from server.services import partitions
from tests.server.fleet import Accounts, body, counts, iso, make_batch

URL = "/api/v1/uploads"


def _post(client: TestClient, accounts: Accounts, batch: dict) -> object:
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    return client.post(URL, content=body(batch), headers=headers)


def test_a_batch_from_2000_to_now_is_refused_and_makes_no_partition(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(3, events=0)
    batch["observations"][0]["t"] = "2000-01-01T00:00:00Z"
    batch["observations"][0]["fix_time"] = "2000-01-01T00:00:00Z"
    before, months = counts(session), partitions.list_months(session.connection())
    r = _post(client, accounts, batch)
    assert r.status_code == 422, r.text
    problem = r.json()
    assert problem["errors"][0]["field"] == "observations[0].t"
    assert EARLIEST_TIME.isoformat() in problem["errors"][0]["message"]
    session.rollback()
    assert counts(session) == before
    assert partitions.list_months(session.connection()) == months


def test_a_batch_spanning_more_than_a_day_is_refused_with_the_limit_in_the_message(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    now = datetime.now(UTC)
    batch = make_batch(3, start=now - timedelta(days=400), step_s=200 * 86400, events=0)
    before, months = counts(session), partitions.list_months(session.connection())
    r = _post(client, accounts, batch)
    assert r.status_code == 422, r.text
    problem = r.json()
    assert problem["errors"][0]["type"] == "batch_span"
    assert f"at most {MAX_BATCH_SPAN_S:.0f} s" in problem["errors"][0]["message"]
    session.rollback()
    assert counts(session) == before
    assert partitions.list_months(session.connection()) == months


def test_events_count_toward_the_span(client: TestClient, accounts: Accounts) -> None:
    batch = make_batch(3, events=1)
    batch["events"][0]["t"] = iso(datetime.now(UTC) - timedelta(days=3))
    r = _post(client, accounts, batch)
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["type"] == "batch_span"


def test_a_time_minutes_ahead_of_receipt_is_refused_naming_the_limit(
    client: TestClient, accounts: Accounts
) -> None:
    start = datetime.now(UTC) + timedelta(seconds=MAX_FUTURE_S + 120)
    r = _post(client, accounts, make_batch(3, start=start, events=0))
    assert r.status_code == 422, r.text
    error = r.json()["errors"][0]
    assert error["type"] == "time_in_future" and f"{MAX_FUTURE_S}" in error["message"]


def test_a_batch_across_a_month_end_makes_just_those_two_months(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    now = datetime.now(UTC)
    month_start = now.replace(day=1, hour=0, minute=0, second=0, microsecond=0)
    start = month_start - timedelta(minutes=30)  # 30 min before this month began
    before = set(partitions.list_months(session.connection()))
    r = _post(client, accounts, make_batch(4, start=start, step_s=1200, events=0))
    assert r.status_code == 201, r.text
    session.rollback()
    made = set(partitions.list_months(session.connection())) - before
    expected = {partitions.partition_name(*partitions.month_of(t)) for t in (start, month_start)}
    assert made <= expected
    assert expected <= made | before


def test_months_touched_skips_months_without_rows() -> None:
    times = [datetime(2026, 1, 31, tzinfo=UTC), datetime(2026, 3, 1, tzinfo=UTC)]
    assert partitions.months_touched(times) == [(2026, 1), (2026, 3)]
