"""POST /api/v1/uploads on a real PostGIS: stored whole, idempotent, late batches in order."""

from __future__ import annotations

import copy
import gzip
import json
import uuid
from datetime import UTC, datetime, timedelta

from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from tests.server.fleet import Accounts, body, counts, make_batch

URL = "/api/v1/uploads"


def _post(client: TestClient, accounts: Accounts, batch: dict, truck: str = "plow-1", **kw):
    headers = {**accounts.headers(Role.TRUCK, truck), "Content-Type": "application/json"}
    headers.update(kw.pop("headers", {}))
    return client.post(URL, content=kw.pop("content", None) or body(batch), headers=headers)


def test_upload_is_stored_whole_and_acknowledged(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(25, events=3)
    r = _post(client, accounts, batch)
    assert r.status_code == 201, r.text
    ack = r.json()
    assert ack["observations_stored"] == 25 and ack["events_stored"] == 3
    assert ack["duplicate"] is False
    assert counts(session) == {
        "runs": 1,
        "upload_batches": 1,
        "observations": 25,
        "applicator_events": 3,
    }
    row = session.execute(
        text(
            "SELECT ST_SRID(geom), ST_Y(geom), mu, fix_time < t, received_at > t, quality, "
            "calibration_id FROM observations ORDER BY t LIMIT 1"
        )
    ).one()
    assert row[0] == 4326 and abs(row[1] - 44.9778) < 1e-9
    assert abs(row[2] - batch["observations"][0]["mu"]) < 1e-6
    assert row[3] is True and row[4] is True  # three clocks kept apart
    assert row[5] == ["calibrated"] and row[6] == "cal-2026-12"


def test_retry_is_idempotent_even_reserialised(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(10)
    first = _post(client, accounts, batch)
    assert first.status_code == 201
    again = _post(client, accounts, batch)
    assert again.status_code == 200
    assert again.json()["duplicate"] is True
    assert again.json()["run_id"] == first.json()["run_id"]
    # the same content sent differently (key order, gzip, +00:00 offsets) is the same batch
    reordered = {k: batch[k] for k in reversed(list(batch))}
    for o in reordered["observations"]:
        o["t"] = o["t"].replace("Z", "+00:00")
    gz = gzip.compress(json.dumps(reordered).encode())
    third = _post(client, accounts, batch, content=gz, headers={"Content-Encoding": "gzip"})
    assert third.status_code == 200 and third.json()["duplicate"] is True
    assert counts(session)["observations"] == 10
    assert counts(session)["upload_batches"] == 1


def test_same_batch_id_with_other_content_is_409(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(10)
    assert _post(client, accounts, batch).status_code == 201
    changed = copy.deepcopy(batch)
    changed["observations"][4]["mu"] = 0.11
    r = _post(client, accounts, changed)
    assert r.status_code == 409
    assert r.headers["content-type"].startswith("application/problem+json")
    assert "different content" in r.json()["detail"]
    mu = session.execute(text("SELECT mu FROM observations ORDER BY t OFFSET 4 LIMIT 1")).scalar()
    assert abs(mu - batch["observations"][4]["mu"]) < 1e-6


def test_batch_id_of_another_truck_is_409(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(5)
    assert _post(client, accounts, batch, truck="plow-1").status_code == 201
    r = _post(client, accounts, batch, truck="plow-2")
    assert r.status_code == 409 and "another truck" in r.json()["detail"]
    assert counts(session)["observations"] == 5


def test_overlapping_observations_under_a_new_batch_id_are_409_and_store_nothing(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    start = datetime.now(UTC) - timedelta(hours=1)
    assert _post(client, accounts, make_batch(10, start=start)).status_code == 201
    overlapping = make_batch(10, start=start + timedelta(seconds=7), events=0)
    r = _post(client, accounts, overlapping)
    assert r.status_code == 409
    assert r.json()["detail"].startswith("observations[0].t")
    assert counts(session) == {
        "runs": 1,
        "upload_batches": 1,
        "observations": 10,
        "applicator_events": 2,
    }


def test_a_rejected_batch_leaves_nothing(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    accounts.truck()
    before = counts(session)
    batch = make_batch(30)
    batch["observations"][17]["lat"] = 91.0
    r = _post(client, accounts, batch)
    assert r.status_code == 422
    assert r.json()["errors"][0]["field"] == "observations[17].lat"
    assert counts(session) == before == dict.fromkeys(before, 0)
    last = session.execute(text("SELECT last_report_at FROM trucks")).scalar()
    assert last is None


def test_each_truck_writes_only_its_own_runs(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    assert _post(client, accounts, make_batch(5, run_id="shift-a"), truck="plow-1").is_success
    assert _post(client, accounts, make_batch(6, run_id="shift-a"), truck="plow-2").is_success
    rows = session.execute(
        text(
            "SELECT t.name, r.observation_count FROM runs r JOIN trucks t ON t.id = r.truck_id "
            "ORDER BY t.name"
        )
    ).all()
    assert [tuple(r) for r in rows] == [("plow-1", 5), ("plow-2", 6)]


def test_late_batch_is_stored_in_time_order_and_does_not_rewind_position(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    start = datetime.now(UTC) - timedelta(hours=2)
    early = make_batch(10, start=start, seed=1)
    late_arriving_first = make_batch(10, start=start + timedelta(seconds=10), seed=2)
    assert _post(client, accounts, late_arriving_first).status_code == 201
    assert _post(client, accounts, early).status_code == 201  # back into coverage
    run_id = session.execute(text("SELECT id FROM runs")).scalar_one()
    headers = accounts.headers(Role.SUPERVISOR)
    feature = client.get(f"/api/v1/runs/{run_id}/track", headers=headers).json()
    times = feature["properties"]["coordinateProperties"]["t"]
    expected = [o["t"] for o in early["observations"] + late_arriving_first["observations"]]
    assert [datetime.fromisoformat(t) for t in times] == [
        datetime.fromisoformat(t) for t in expected
    ]
    run = client.get(f"/api/v1/runs/{run_id}", headers=headers).json()
    assert datetime.fromisoformat(run["started_at"]) == start
    assert run["observation_count"] == 20
    truck = client.get("/api/v1/trucks", headers=headers).json()[0]
    newest = late_arriving_first["observations"][-1]
    assert truck["state"]["position"]["lat"] == newest["lat"]
    assert datetime.fromisoformat(truck["state"]["position_time"]) == datetime.fromisoformat(
        newest["fix_time"]
    )


def test_future_dated_fix_does_not_freeze_last_position(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    now = datetime.now(UTC)
    # 4 min ahead: within MAX_FUTURE_S (5 min), so kept, but past the 60 s position tolerance
    ahead = make_batch(3, start=now + timedelta(minutes=4), run_id="bad-clock")
    assert _post(client, accounts, ahead).status_code == 201
    headers = accounts.headers(Role.SUPERVISOR)
    state = client.get("/api/v1/trucks", headers=headers).json()[0]["state"]
    assert state["position"] is None  # stored, but never the last position
    assert state["last_report_at"] is not None
    normal = make_batch(4, start=now - timedelta(minutes=1), run_id="good-clock")
    normal["observations"][-1]["lat"] = 45.5
    assert _post(client, accounts, normal).status_code == 201
    state = client.get("/api/v1/trucks", headers=headers).json()[0]["state"]
    assert state["position"]["lat"] == 45.5
    assert counts(session)["observations"] == 7


def test_gzip_bodies_are_accepted_and_bad_encodings_named(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(50)
    gz = gzip.compress(body(batch))
    r = _post(client, accounts, batch, content=gz, headers={"Content-Encoding": "gzip"})
    assert r.status_code == 201, r.text
    assert counts(session)["observations"] == 50
    r = _post(client, accounts, batch, content=gz[:-9], headers={"Content-Encoding": "gzip"})
    assert r.status_code == 400 and "gzip" in r.json()["detail"]
    r = _post(client, accounts, batch, content=b"not gzip", headers={"Content-Encoding": "gzip"})
    assert r.status_code == 400
    r = _post(client, accounts, batch, content=gz, headers={"Content-Encoding": "br"})
    assert r.status_code == 415 and "br" in r.json()["detail"]
    r = _post(client, accounts, batch, headers={"Content-Type": "text/plain"})
    assert r.status_code == 415
    assert counts(session)["observations"] == 50


def test_uploads_need_a_valid_truck_token(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    data = body(make_batch(3))
    json_type = {"Content-Type": "application/json"}
    r = client.post(URL, content=data, headers=json_type)
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    bad = {**json_type, "Authorization": "Bearer fmt_not-a-real-token"}
    assert client.post(URL, content=data, headers=bad).status_code == 401
    for role in (Role.SUPERVISOR, Role.ADMIN, Role.OPERATOR):
        r = client.post(URL, content=data, headers={**json_type, **accounts.headers(role)})
        assert r.status_code == 403, role
    old = accounts.headers(Role.TRUCK)
    rotated = client.post(
        f"/api/v1/trucks/{accounts.truck_ids['plow-1']}/token",
        headers=accounts.headers(Role.ADMIN),
    ).json()["token"]
    assert client.post(URL, content=data, headers={**json_type, **old}).status_code == 401
    new = {**json_type, "Authorization": f"Bearer {rotated}"}
    assert client.post(URL, content=data, headers=new).status_code == 201
    assert counts(session)["observations"] == 3


def test_a_deactivated_trucks_token_stops_at_once(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    headers = {**accounts.headers(Role.TRUCK), "Content-Type": "application/json"}
    truck = f"/api/v1/trucks/{accounts.truck_ids['plow-1']}"
    admin = accounts.headers(Role.ADMIN)
    assert client.patch(truck, json={"is_active": False}, headers=admin).status_code == 200
    r = client.post(URL, content=body(make_batch(3, run_id="off")), headers=headers)
    assert r.status_code == 401, r.text
    assert client.patch(truck, json={"is_active": True}, headers=admin).status_code == 200
    r = client.post(URL, content=body(make_batch(3, run_id="on")), headers=headers)
    assert r.status_code == 201, r.text
    assert counts(session)["observations"] == 3


def test_events_only_batch_and_empty_batch(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(0, events=2)
    assert _post(client, accounts, batch).status_code == 201
    assert counts(session)["applicator_events"] == 2
    empty = make_batch(0, events=0)
    r = _post(client, accounts, empty)
    assert r.status_code == 422 and r.json()["errors"][0]["type"] == "empty_batch"


def test_batch_spanning_a_month_boundary_lands_in_two_partitions(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    start = datetime(2026, 10, 31, 23, 59, 55, tzinfo=UTC)
    r = _post(client, accounts, make_batch(10, start=start, batch_id=uuid.uuid4()))
    assert r.status_code == 201, r.text
    rows = session.execute(
        text("SELECT tableoid::regclass::text, count(*) FROM observations GROUP BY 1 ORDER BY 1")
    ).all()
    assert [tuple(r) for r in rows] == [("observations_2026_10", 5), ("observations_2026_11", 5)]


def test_free_text_is_escaped_in_copy(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(3)
    batch["calibration_id"] = "cal\t2026\\12\nB"
    assert _post(client, accounts, batch).status_code == 201
    stored = session.execute(text("SELECT DISTINCT calibration_id FROM observations")).scalars()
    assert list(stored) == ["cal\t2026\\12\nB"]


def test_altitude_is_stored_and_part_of_the_batch_content(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    batch = make_batch(6)
    for k, o in enumerate(batch["observations"]):
        if k != 2:  # one fix without altitude
            o["alt_m"] = 270.5 + k
    assert _post(client, accounts, batch).status_code == 201
    stored = session.execute(text("SELECT alt_m FROM observations ORDER BY t")).scalars().all()
    assert stored == [270.5, 271.5, None, 273.5, 274.5, 275.5]
    assert _post(client, accounts, batch).json()["duplicate"] is True
    changed = copy.deepcopy(batch)
    changed["observations"][3]["alt_m"] = 300.0
    assert _post(client, accounts, changed).status_code == 409
    bad = make_batch(2)
    bad["observations"][1]["alt_m"] = 12_000.0
    r = _post(client, accounts, bad)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "observations[1].alt_m"
    gpx = client.get(
        f"/api/v1/maps/runs/{_post(client, accounts, batch).json()['run_id']}/export.gpx",
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert gpx.status_code == 200, gpx.text
    assert gpx.text.count("<ele>") == 5 and "<ele>270.50</ele>" in gpx.text
