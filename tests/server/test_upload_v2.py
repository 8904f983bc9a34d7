"""``upload-batch/2`` (columnar) beside ``upload-batch/1``: same rows, same digest, same
kind of problems (column and index), nothing stored on a refusal."""

from __future__ import annotations

import gzip
import json
import uuid
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.upload import (
    UPLOAD_V1_MEDIA_TYPE,
    UPLOAD_V2_MEDIA_TYPE,
    UploadBatch,
    columnar_from_v1,
    unix_us,
)
from server.models import Role
from server.services.columnar import parse_v2
from server.services.copy_format import prepare_v1
from tests.server.fleet import Accounts, body, counts, make_batch

URL = "/api/v1/uploads"
ROW = (
    "SELECT o.t, o.fix_time, ST_AsText(o.geom), o.mu, o.speed_mps, o.heading_deg, o.alt_m, "
    "o.spread_rate_kg_per_lane_km, "
    "o.applicator_on, o.applicator_reason, o.quality, o.calibration_id, o.truck_id = r.truck_id "
    "FROM observations o JOIN runs r ON r.id = o.run_id WHERE r.client_run_id = :run ORDER BY o.t"
)


def _headers(accounts: Accounts, media_type: str, gz: bool = False) -> dict[str, str]:
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": media_type}
    return {**headers, "Content-Encoding": "gzip"} if gz else headers


def _v2(batch: dict[str, Any]) -> bytes:
    return json.dumps(columnar_from_v1(batch)).encode()


def _varied(n: int, run_id: str) -> dict[str, Any]:
    """A batch with every optional field sometimes missing, altitudes and spread rates on
    some rows."""
    batch = make_batch(n, run_id=run_id)
    for i, o in enumerate(batch["observations"]):
        if i % 3 == 0:
            o.pop("fix_time")
            o["speed_mps"] = None
        if i % 4 == 1:
            o["alt_m"] = 250.5 + i
            o["quality"] = ["calibrated", "dead_reckoned"]
        if i % 7 == 3:
            o["spread_rate_kg_per_lane_km"] = 70.5 + i
        if i % 5 == 2:
            o.pop("heading_deg")
            o["quality"] = []
    return batch


def test_v2_stores_the_same_rows_as_v1(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    v1, v2 = _varied(40, "run-v1"), _varied(40, "run-v2")
    v2["observations"] = [dict(o) for o in v1["observations"]]
    r1 = client.post(URL, content=body(v1), headers=_headers(accounts, UPLOAD_V1_MEDIA_TYPE))
    r2 = client.post(
        URL, content=gzip.compress(_v2(v2)), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE, True)
    )
    assert (r1.status_code, r2.status_code) == (201, 201), r2.text
    assert r2.json()["observations_stored"] == 40 and r2.json()["events_stored"] == 2
    rows1 = session.execute(text(ROW), {"run": "run-v1"}).all()
    rows2 = session.execute(text(ROW), {"run": "run-v2"}).all()
    assert len(rows2) == 40 and rows1 == rows2
    assert {r[-1] for r in rows2} == {True}  # truck_id (the Citus key) is the run's
    assert rows2[0][1] is None and rows2[1][6] == 251.5 and rows2[2][10] == []
    assert rows2[3][7] == 73.5 and rows2[0][7] is None  # spread rate where the controller knew it
    assert counts(session)["applicator_events"] == 4


def test_same_content_in_either_format_is_one_batch(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    """A truck may switch formats between retries: the digest is of the content."""
    batch = _varied(30, "run-x")
    first = client.post(URL, content=body(batch), headers=_headers(accounts, UPLOAD_V1_MEDIA_TYPE))
    again = client.post(URL, content=_v2(batch), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE))
    assert (first.status_code, again.status_code) == (201, 200)
    assert again.json()["duplicate"] is True
    batch["observations"][7]["mu"] = 0.123
    other = client.post(URL, content=_v2(batch), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE))
    assert other.status_code == 409
    assert counts(session)["observations"] == 30


def test_truck_state_moves_with_a_v2_batch(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(10, events=0)
    r = client.post(URL, content=_v2(batch), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE))
    assert r.status_code == 201
    last = batch["observations"][-1]
    row = session.execute(
        text("SELECT last_mu, ST_Y(last_position), last_position_time FROM trucks")
    ).one()
    assert row[0] == pytest.approx(last["mu"], abs=1e-6)
    assert row[1] == pytest.approx(last["lat"], abs=1e-9)
    assert row[2] == datetime.fromisoformat(last["fix_time"])


def test_a_new_month_gets_its_partition(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    start = datetime(2025, 3, 31, 23, 59, 50, tzinfo=UTC)  # crosses into April
    batch = make_batch(20, start=start, events=0)
    r = client.post(URL, content=_v2(batch), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE))
    assert r.status_code == 201, r.text
    parts = session.execute(
        text(
            "SELECT relname FROM pg_class WHERE relname LIKE 'observations_2025_0%' "
            "AND relkind = 'r' ORDER BY 1"
        )
    ).scalars()
    assert list(parts) == ["observations_2025_03", "observations_2025_04"]


Mutation = Callable[[dict[str, Any]], None]


def _set(column: str, index: int, value: Any) -> Mutation:
    def mutate(doc: dict[str, Any]) -> None:
        doc["observations"][column][index] = value

    return mutate


def _swap(doc: dict[str, Any]) -> None:
    t = doc["observations"]["t_us"]
    t[2], t[3] = t[3], t[2]


def _far_future() -> int:
    return unix_us(datetime.now(UTC) + timedelta(days=2))


CASES: list[tuple[str, Mutation, str, int | None, str]] = [
    ("lat-range", _set("lat", 3, 90.5), "observations.lat[3]", 3, "less_than_equal"),
    ("lon-range", _set("lon", 3, -180.1), "observations.lon[3]", 3, "greater_than_equal"),
    ("mu-high", _set("mu", 4, 1.51), "observations.mu[4]", 4, "less_than_equal"),
    ("heading-360", _set("heading_deg", 1, 360.0), "observations.heading_deg[1]", 1, "less_than"),
    ("mu-string", _set("mu", 3, "0.5"), "observations.mu[3]", 3, "number_type"),
    ("mu-bool", _set("mu", 3, True), "observations.mu[3]", 3, "number_type"),
    ("mu-null", _set("mu", 2, None), "observations.mu[2]", 2, "missing"),
    ("mu-huge", _set("mu", 2, 10**400), "(body)", None, "json_invalid"),  # orjson: not a double
    ("t-float", _set("t_us", 3, 1.5e15), "observations.t_us[3]", 3, "integer_type"),
    (
        "t-future",
        lambda d: _set("t_us", 5, _far_future())(d),
        "observations.t_us[5]",
        5,
        "time_in_future",
    ),  # fmt: skip
    ("t-unset-clock", _set("t_us", 0, 3_000_000), "observations.t_us[0]", 0, "time_too_early"),
    (
        "fix-future",
        lambda d: _set("fix_time_us", 4, _far_future())(d),
        "observations.fix_time_us[4]",
        4,
        "time_in_future",
    ),  # fmt: skip
    ("t-unsorted", _swap, "observations.t_us[3]", 3, "unsorted_time"),
    (
        "reason-unknown",
        _set("applicator_reason", 3, "hunch"),
        "observations.applicator_reason[3]",
        3,
        "enum",
    ),  # fmt: skip
    ("on-number", _set("applicator_on", 1, 1), "observations.applicator_on[1]", 1, "boolean_type"),
    ("quality-unknown", _set("quality", 3, ["shiny"]), "observations.quality[3][0]", 3, "enum"),
    (
        "column-unknown",
        lambda d: d["observations"].update(colour=[1] * 6),
        "observations.colour",
        None,
        "extra_forbidden",
    ),  # fmt: skip
    (
        "column-short",
        lambda d: d["observations"]["lat"].pop(),
        "observations.lat",
        None,
        "length_mismatch",
    ),  # fmt: skip
    ("column-missing", lambda d: d["observations"].pop("mu"), "observations.mu", None, "missing"),
    ("event-reason", lambda d: d["events"][1].update(reason="whim"), "events[1].reason", 1, "enum"),
    ("batch-id", lambda d: d.update(batch_id="nope"), "batch_id", None, "uuid_parsing"),
    ("not-columns", lambda d: d.update(observations=[1]), "observations", None, "dict_type"),
]


@pytest.mark.parametrize(
    ("mutate", "field", "index", "kind"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_column_is_named(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    mutate: Mutation,
    field: str,
    index: int | None,
    kind: str,
) -> None:
    doc = columnar_from_v1(make_batch(6))
    mutate(doc)
    r = client.post(
        URL, content=json.dumps(doc).encode(), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE)
    )
    assert r.status_code == 422, r.text
    problem = r.json()
    assert [(e["field"], e["index"], e["type"]) for e in problem["errors"]] == [
        (field, index, kind)
    ]
    assert field in problem["detail"]
    assert counts(session) == dict.fromkeys(counts(session), 0)


@pytest.mark.parametrize("raw", [b'{"batch_id": ', b"[1, 2]", b'{"run_id": "r", "mu": NaN}'])
def test_malformed_v2_is_422(client: TestClient, accounts: Accounts, raw: bytes) -> None:
    r = client.post(URL, content=raw, headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE))
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["field"] == "(body)"


def test_empty_v2_batch_is_refused(client: TestClient, accounts: Accounts) -> None:
    doc = {"batch_id": str(uuid.uuid4()), "run_id": "r", "observations": {"t_us": [],
           "lat": [], "lon": [], "mu": []}}  # fmt: skip
    r = client.post(URL, content=json.dumps(doc), headers=_headers(accounts, UPLOAD_V2_MEDIA_TYPE))
    assert r.status_code == 422 and r.json()["errors"][0]["type"] == "empty_batch"


def test_unknown_media_type_is_415_listing_both(client: TestClient, accounts: Accounts) -> None:
    r = client.post(URL, content=body(make_batch(3)), headers=_headers(accounts, "text/csv"))
    assert r.status_code == 415
    assert r.headers["accept-post"] == f"{UPLOAD_V2_MEDIA_TYPE}, {UPLOAD_V1_MEDIA_TYPE}"


def test_the_token_is_checked_before_the_body(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    """The route reads the body before its one worker-thread call, but answers as the
    dependency chain did: no or a bad token 401, a user's 403, before 415, 400 or 422."""
    bad_bodies = [
        ({"Content-Type": "text/csv"}, b"t,lat\n"),
        ({"Content-Type": UPLOAD_V2_MEDIA_TYPE, "Content-Encoding": "gzip"}, b"not gzip"),
        ({"Content-Type": UPLOAD_V2_MEDIA_TYPE}, b'{"batch_id": 1}'),
    ]
    callers = [
        ({}, 401),
        ({"Authorization": "Bearer fmt_not-a-real-token"}, 401),
        (accounts.headers(Role.SUPERVISOR), 403),
    ]
    for headers, content in bad_bodies:
        for caller, status in callers:
            r = client.post(URL, content=content, headers={**headers, **caller})
            assert r.status_code == status, (headers, caller, r.text)
        r = client.post(URL, content=content, headers={**headers, **accounts.headers(Role.TRUCK)})
        assert r.status_code in (400, 415, 422), r.text
    assert counts(session)["observations"] == 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_v2_rows_and_digest_are_v1s_byte_for_byte(seed: int) -> None:
    """The numpy formatter against the per-record one, on batches with every kind of gap."""
    batch = _varied(57, f"run-{seed}")
    batch["observations"] = batch["observations"][seed:]
    now = datetime.now(UTC)
    one = prepare_v1(UploadBatch.model_validate(batch), now, 60.0)
    two = parse_v2(_v2(batch), now, 60.0)
    assert two.digest == one.digest
    assert two.copy_rows(12, 3, now) == one.copy_rows(12, 3, now)
    assert two.newest_position == one.newest_position
    assert (two.first_t, two.last_t, two.months) == (one.first_t, one.last_t, one.months)
    assert two.observation_times() == one.observation_times()
