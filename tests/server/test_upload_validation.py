"""Every kind of bad upload answers a problem naming the field and record index; nothing is kept."""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from server.app import create_app
from server.models import Role
from server.settings import Settings
from tests.server.fleet import Accounts, body, counts, iso, make_batch

URL = "/api/v1/uploads"
Mutation = Callable[[dict[str, Any]], None]


def _set(path: tuple[Any, ...], value: Any) -> Mutation:
    def mutate(batch: dict[str, Any]) -> None:
        target = batch
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return mutate


def _far_future() -> str:
    return iso(datetime.now(UTC) + timedelta(days=2))


def _swap_times(batch: dict[str, Any]) -> None:
    obs = batch["observations"]
    obs[3]["t"], obs[2]["t"] = obs[2]["t"], obs[3]["t"]


def _repeat_time(batch: dict[str, Any]) -> None:
    batch["observations"][3]["t"] = batch["observations"][2]["t"]


def _drop_mu(batch: dict[str, Any]) -> None:
    del batch["observations"][3]["mu"]


CASES = [
    (
        "lat-range",
        _set(("observations", 3, "lat"), 90.5),
        "observations[3].lat",
        3,
        "less_than_equal",
    ),
    (
        "lon-range",
        _set(("observations", 3, "lon"), -180.1),
        "observations[3].lon",
        3,
        "greater_than_equal",
    ),
    ("mu-high", _set(("observations", 3, "mu"), 1.51), "observations[3].mu", 3, "less_than_equal"),
    (
        "mu-negative",
        _set(("observations", 3, "mu"), -0.01),
        "observations[3].mu",
        3,
        "greater_than_equal",
    ),
    (
        "t-future",
        lambda b: _set(("observations", 3, "t"), _far_future())(b),
        "observations[3].t",
        3,
        "time_in_future",
    ),
    (
        "fix-future",
        lambda b: _set(("observations", 3, "fix_time"), _far_future())(b),
        "observations[3].fix_time",
        3,
        "time_in_future",
    ),
    (
        "t-unset-clock",
        _set(("observations", 3, "t"), "1970-01-01T00:00:03Z"),
        "observations[3].t",
        3,
        "time_too_early",
    ),
    (
        "t-naive",
        _set(("observations", 3, "t"), "2026-12-13T10:00:00"),
        "observations[3].t",
        3,
        "timezone_aware",
    ),
    ("t-unsorted", _swap_times, "observations[3].t", 3, "unsorted_time"),
    ("t-duplicate", _repeat_time, "observations[3].t", 3, "duplicate_time"),
    (
        "reason-unknown",
        _set(("observations", 3, "applicator_reason"), "hunch"),
        "observations[3].applicator_reason",
        3,
        "enum",
    ),
    (
        "quality-unknown",
        _set(("observations", 3, "quality"), ["shiny"]),
        "observations[3].quality[0]",
        3,
        "enum",
    ),
    (
        "event-unknown",
        _set(("events", 1, "event"), "applicator_maybe"),
        "events[1].event",
        1,
        "literal_error",
    ),
    ("event-reason", _set(("events", 1, "reason"), "whim"), "events[1].reason", 1, "enum"),
    (
        "extra-field",
        _set(("observations", 3, "colour"), "red"),
        "observations[3].colour",
        3,
        "extra_forbidden",
    ),
    ("missing-mu", _drop_mu, "observations[3].mu", 3, "missing"),
    (
        "speed-negative",
        _set(("observations", 3, "speed_mps"), -1.0),
        "observations[3].speed_mps",
        3,
        "greater_than_equal",
    ),
    ("batch-id", _set(("batch_id",), "not-a-uuid"), "batch_id", None, "uuid_parsing"),
]


@pytest.mark.parametrize(
    ("mutate", "field", "index", "kind"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_record_is_named(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    mutate: Mutation,
    field: str,
    index: int | None,
    kind: str,
) -> None:
    batch = make_batch(6)
    mutate(batch)
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    r = client.post(URL, content=body(batch), headers=headers)
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    problem = r.json()
    assert problem["status"] == 422 and problem["title"] == "Invalid input"
    assert [(e["field"], e["index"], e["type"]) for e in problem["errors"]] == [
        (field, index, kind)
    ]
    assert field in problem["detail"]
    assert counts(session) == dict.fromkeys(counts(session), 0)


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_named(
    client: TestClient, accounts: Accounts, session: Session, token: str
) -> None:
    text = json.dumps(make_batch(6)).replace('"mu": ', '"mu": @', 1)
    first_mu = text.index("@")
    end = text.index(",", first_mu)
    raw = (text[:first_mu] + token + text[end:]).encode()
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    r = client.post(URL, content=raw, headers=headers)
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["field"] == "observations[0].mu"
    assert r.json()["errors"][0]["type"] == "finite_number"
    assert counts(session)["observations"] == 0


def test_malformed_json_is_422_not_500(client: TestClient, accounts: Accounts) -> None:
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    r = client.post(URL, content=b'{"batch_id": ', headers=headers)
    assert r.status_code == 422
    assert r.json()["errors"][0]["type"] == "json_invalid"


@pytest.fixture()
def small_app(settings: Settings) -> FastAPI:
    return create_app(settings.model_copy(update={"max_upload_bytes": 50_000}))


def test_oversized_bodies_are_413_compressed_or_not(small_app: FastAPI, session: Session) -> None:
    accounts = Accounts(session, small_app.state.settings.secret_key)
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    big = body(make_batch(400))
    assert len(big) > 50_000
    with TestClient(small_app) as client:
        r = client.post(URL, content=big, headers=headers)
        assert r.status_code == 413 and "50000" in r.json()["detail"]
        # no Content-Length: the limit holds while streaming
        r = client.post(URL, content=iter([big[:30_000], big[30_000:]]), headers=headers)
        assert r.status_code == 413
        # small on the wire, too big once inflated (a gzip bomb)
        bomb = gzip.compress(b" " * 5_000_000)
        assert len(bomb) < 50_000
        gz = {**headers, "Content-Encoding": "gzip"}
        r = client.post(URL, content=bomb, headers=gz)
        assert r.status_code == 413 and "decompressed" in r.json()["detail"]
        ok = body(make_batch(50))
        assert client.post(URL, content=ok, headers=headers).status_code == 201
    assert counts(session)["observations"] == 50
