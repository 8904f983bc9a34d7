"""The material tally the map refresh keeps (``material_tally``): the report read from it
equals the report from analysing every run, for whole-hour and partial windows, and it
follows what it depends on (a spread rate, a segment, a publication, a route's geometry,
more data for a run, a deleted run), against the real server and database.

The runs (``material_seed``, 100 s each) are placed across hour boundaries so the hourly
cuts are exercised.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import astuple
from datetime import datetime, timedelta
from typing import Any

import numpy as np
import pytest
import shapely
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from server.services import map_refresh, material, material_tally, passes
from server.services.friction_map import Window
from server.services.map_refresh import SNAP_TOLERANCE_M
from server.services.passes import RouteRef, _snap
from server.settings import Settings
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import RunPlan, route_line
from tests.server.material_seed import upload
from tests.server.test_material import BRIDGE, ICE, T0, _set_rate, _setup

WHOLE = Window(T0 - timedelta(hours=1), T0 + timedelta(hours=2))
WINDOWS = [
    WHOLE,
    Window(T0 - timedelta(seconds=25), T0 + timedelta(hours=1, seconds=10)),  # partial ends
    Window(T0 + timedelta(seconds=5), T0 + timedelta(seconds=40)),  # inside one hour
    Window(T0, T0 + timedelta(hours=1)),
]


def _plan(start: datetime) -> RunPlan:
    return RunPlan(start=start, mu_at=[(*ICE, 0.2)], on_off_m=((300.0, 380.0), BRIDGE), noise=0.0)


@pytest.fixture()
def seeded(client: TestClient, accounts: Accounts) -> Iterator[dict[str, Any]]:
    route_id = _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="salt",
        kg_per_lane_km=100,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    accounts.truck("plow-2")
    one, two = accounts.headers(Role.TRUCK, "plow-1"), accounts.headers(Role.TRUCK, "plow-2")
    runs = {
        "a": upload(client, one, _plan(T0 - timedelta(seconds=40)), "a"),  # across 06:00
        "b": upload(client, one, _plan(T0 + timedelta(minutes=20)), "b"),
        "c": upload(
            client, two, _plan(T0 + timedelta(minutes=59, seconds=30)), "c", rate_kg_per_lane_km=80
        ),
    }
    yield {"route_id": route_id, "runs": runs, "one": one}


def _refresh(session: Session, settings: Settings) -> None:
    """The map refresh with no time budget (the map worker's, the bench's): the queue,
    then every stale tally."""
    map_refresh.refresh_pending(session, settings.mu_threshold)


def _analysed(session: Session, window: Window, threshold: float) -> dict[str, Any]:
    """The report with no tally at all: every run analysed, as before the tally existed."""
    session.execute(text("DELETE FROM run_material_state"))
    try:
        return material.material_report(session, window, threshold)
    finally:
        session.rollback()


def _tallied(
    session: Session, window: Window, threshold: float, monkeypatch: pytest.MonkeyPatch
) -> dict[str, Any]:
    """The report with the tally fresh; a whole-hour window must not analyse any run."""
    assert material_tally.stale(session, threshold) == []
    whole = all(t == t.replace(minute=0, second=0, microsecond=0) for t in astuple(window))
    with monkeypatch.context() as m:
        if whole:

            def refuse(*_: Any) -> None:
                raise AssertionError("a whole-hour window analysed a run")

            m.setattr(passes, "run_pass", refuse)
        out = material.material_report(session, window, threshold)
    session.rollback()
    return out


def _check(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    settings: Settings,
    monkeypatch: pytest.MonkeyPatch,
) -> dict[str, Any]:
    """Refresh, then every window's tallied report equals its analysed one; returns the
    whole window's."""
    _refresh(session, settings)
    thr = settings.mu_threshold
    for w in WINDOWS:
        assert _tallied(session, w, thr, monkeypatch) == _analysed(session, w, thr), w
    return _tallied(session, WHOLE, thr, monkeypatch)


def test_the_tally_equals_the_analysis(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    settings: Settings,
    seeded: dict[str, Any],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    report = _check(client, accounts, session, settings, monkeypatch)
    assert report["total"]["passes"] == 3
    assert report["total"]["material_kg"] > 0
    stored = session.execute(
        text("SELECT run_id, count(DISTINCT hour) FROM run_material_hours GROUP BY run_id")
    ).all()
    by_run = dict(stored)
    assert by_run[seeded["runs"]["a"]] == 2 and by_run[seeded["runs"]["c"]] == 2  # split
    # the fleet figures carry the same material, read from the tally
    fig = client.get(
        "/api/v1/maps/figures",
        params={"since": iso(WHOLE.since), "until": iso(WHOLE.until)},
        headers=accounts.headers(Role.SUPERVISOR),
    ).json()
    assert fig["material"] == report["total"]


def test_the_tally_follows_what_it_depends_on(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    settings: Settings,
    seeded: dict[str, Any],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    first = _check(client, accounts, session, settings, monkeypatch)["total"]
    thr = settings.mu_threshold

    # a new spread rate from 06:10: run b (06:20) now lays 150 kg per lane-km
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="brine",
        kg_per_lane_km=150,
        valid_from=iso(T0 + timedelta(minutes=10)),
    )
    assert material_tally.stale(session, thr) == [seeded["runs"]["b"], seeded["runs"]["a"]]
    session.rollback()
    rated = _check(client, accounts, session, settings, monkeypatch)
    assert rated["total"]["material_kg"] > first["material_kg"]
    assert {r["material"] for r in rated["rows"]} == {"salt", "brine", "unspecified"}

    # the bridge segment deleted: its material becomes waste
    op = accounts.headers(Role.OPERATOR)
    route_id = seeded["route_id"]
    segs = client.get(f"/api/v1/routes/{route_id}/segments", headers=op).json()
    [bridge] = segs["items"] if isinstance(segs, dict) else segs
    r = client.delete(f"/api/v1/routes/{route_id}/segments/{bridge['id']}", headers=op)
    assert r.status_code == 204, r.text
    no_bridge = _check(client, accounts, session, settings, monkeypatch)["total"]
    assert no_bridge["on_segments_kg"] == 0 < rated["total"]["on_segments_kg"]
    assert no_bridge["waste_kg"] > rated["total"]["waste_kg"]

    # published with a segment over the ice and the first stretch: published segments count
    body = {"kind": "curve", "start_m": 100.0, "end_m": 400.0}
    r = client.post(f"/api/v1/routes/{route_id}/segments", json=body, headers=op)
    assert r.status_code == 201, r.text
    assert client.post(f"/api/v1/routes/{route_id}/publish", headers=op).status_code == 200
    published = _check(client, accounts, session, settings, monkeypatch)["total"]
    assert published["on_segments_kg"] > 0

    # the route moved 800 m east: the runs are on no route any more
    moved = [[lon + 0.01, lat, *rest] for lon, lat, *rest in route_line()]
    r = client.patch(
        f"/api/v1/routes/{route_id}",
        json={"geometry": {"type": "LineString", "coordinates": moved}},
        headers=op,
    )
    assert r.status_code == 200, r.text
    off = _check(client, accounts, session, settings, monkeypatch)
    assert {row["route_id"] for row in off["rows"]} == {None}
    assert off["total"]["on_segments_kg"] == 0

    # more of run b arrives (a second batch, later): its tally follows
    upload(client, seeded["one"], _plan(T0 + timedelta(minutes=30)), "b")
    longer = _check(client, accounts, session, settings, monkeypatch)["total"]
    assert longer["km_driven"] == pytest.approx(off["total"]["km_driven"] + 1.0, abs=0.01)

    # a deleted run takes its tally with it
    session.execute(text("DELETE FROM runs WHERE id = :r"), {"r": seeded["runs"]["c"]})
    session.commit()
    gone = _check(client, accounts, session, settings, monkeypatch)["total"]
    assert gone["passes"] == 2
    left = session.execute(
        text("SELECT count(*) FROM run_material_hours WHERE run_id = :r"),
        {"r": seeded["runs"]["c"]},
    ).scalar_one()
    assert left == 0


def test_a_stale_run_is_analysed_not_read(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    settings: Settings,
    seeded: dict[str, Any],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Before the refresh has tallied a change, the report analyses the stale runs: it is
    never out of date."""
    thr = settings.mu_threshold
    _check(client, accounts, session, settings, monkeypatch)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="salt",
        kg_per_lane_km=300,
        valid_from=iso(T0 - timedelta(hours=2)),
    )
    assert material_tally.stale(session, thr) != []
    session.rollback()
    # a map read that shows no material does not spend its time on the tally
    sup = accounts.headers(Role.SUPERVISOR)
    window = {"since": iso(WHOLE.since), "until": iso(WHOLE.until)}
    assert client.get("/api/v1/maps/pieces", params=window, headers=sup).status_code == 200
    assert material_tally.stale(session, thr) != []
    session.rollback()
    now = material.material_report(session, WHOLE, thr)
    session.rollback()
    assert now == _analysed(session, WHOLE, thr)
    assert now["total"]["material_kg"] > 0
    plow_1 = accounts.truck_ids["plow-1"]
    stored = session.execute(
        text("SELECT sum(material_kg) FROM run_material_hours WHERE truck_id = :t"),
        {"t": plow_1},
    ).scalar_one()
    session.rollback()
    # 300 instead of 100 kg per lane-km: three times what the stale tally holds
    assert material.by_truck(now)[plow_1]["material_kg"] == pytest.approx(3 * stored, rel=1e-6)
    # the material read itself brings the tally up to date, and answers the same
    r = client.get("/api/v1/fleet/material", params=window, headers=sup)
    assert r.status_code == 200, r.text
    assert material_tally.stale(session, thr) == []
    assert r.json()["total"] == now["total"]


def test_snapping_by_tree_equals_measuring_every_point_against_every_route() -> None:
    """What filling the tally costs is mostly snapping; the tree of route segments must
    give the same routes and positions as measuring every point against every route."""
    rng = np.random.default_rng(7)
    lines = [
        shapely.LineString([(0, 0), (500, 3), (1000, 0)]),
        shapely.LineString([(0, 8), (1000, 8)]),  # shares road with the first
        shapely.LineString([(300, -400), (320, 400)]),  # crosses both
    ]
    near = [(RouteRef(k + 1, f"r{k}", ()), line) for k, line in enumerate(lines)]
    x, y = rng.uniform(-20, 1020, 4000), rng.uniform(-60, 60, 4000)
    points = np.asarray(shapely.points(x, y), dtype=object)
    route_of, on_route, along_by = _snap(points, near)
    best = np.full(points.size, np.inf)
    want = np.full(points.size, -1)
    for ref, line in near:
        dist = shapely.distance(points, line)
        on = dist <= SNAP_TOLERANCE_M
        closer = on & (dist < best)
        want[closer], best[closer] = ref.id, dist[closer]
        assert np.array_equal(on_route[ref.id], on)
        assert np.array_equal(along_by[ref.id][on], shapely.line_locate_point(line, points[on]))
    assert np.array_equal(route_of, want)
    assert {1, 2, 3, -1} <= set(route_of.tolist())
