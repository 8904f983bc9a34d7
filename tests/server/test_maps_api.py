"""The friction map on real PostGIS with known data: pieces, spots, figures, observations."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.models import Role
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import ICE, RunPlan, create_route, lonlat_at, upload_run

NOW = datetime.now(UTC).replace(microsecond=0)
RUN1 = NOW - timedelta(hours=3)
RUN2 = NOW - timedelta(hours=1)


@pytest.fixture()
def seeded(client: TestClient, accounts: Accounts) -> dict:
    """Route 'north' (1 km, 20 pieces); plow-1 finds ice at 300-375 m and treats only its
    first half; an hour later plow-2 drives it again on μ 0.6 all along."""
    route = create_route(client, accounts)
    run1 = upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-1"),
        RunPlan(RUN1, [(ICE[0], ICE[1], 0.2)], on_off_m=[(300.0, 337.5)], seed=1),
        "run-ice",
    )
    run2 = upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-2"),
        RunPlan(RUN2, [], base_mu=0.6, seed=2),
        "run-later",
    )
    return {"route": route, "run1": run1, "run2": run2}


def _get(client: TestClient, accounts: Accounts, path: str, **params) -> dict:
    r = client.get(path, params=params, headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200, r.text
    return r.json()


def test_a_piece_shows_the_latest_and_the_minimum_mu(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    fc = _get(client, accounts, "/api/v1/maps/pieces")
    pieces = {f["properties"]["seq"]: f["properties"] for f in fc["features"]}
    assert len(pieces) == 20 and fc["meta"]["mu_threshold"] == 0.4
    icy = pieces[6]  # 300..350 m
    assert (icy["start_m"], icy["end_m"]) == (300.0, 350.0)
    np.testing.assert_allclose(icy["latest_mu"], 0.6, atol=0.08)
    np.testing.assert_allclose(icy["min_mu"], 0.2, atol=0.08)
    assert icy["last_truck"] == "plow-2" and icy["treated"] is True
    assert icy["observations"] == 2 * 50 * 10 // 10  # 50 m at 1 obs per metre, two runs
    dry = pieces[12]
    np.testing.assert_allclose(dry["min_mu"], 0.6, atol=0.08)
    assert dry["treated"] is False
    assert datetime.fromisoformat(dry["last_observed_at"]) >= RUN2


def test_the_window_selects_runs_and_the_bbox_pieces(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    only_first = _get(
        client,
        accounts,
        "/api/v1/maps/pieces",
        since=iso(RUN1 - timedelta(minutes=5)),
        until=iso(RUN1 + timedelta(minutes=30)),
    )
    first = {f["properties"]["seq"]: f["properties"] for f in only_first["features"]}
    np.testing.assert_allclose(first[6]["latest_mu"], 0.2, atol=0.08)  # all ice
    np.testing.assert_allclose(first[7]["latest_mu"], 0.8, atol=0.08)  # leaves it at 375 m
    np.testing.assert_allclose(first[7]["min_mu"], 0.2, atol=0.08)
    assert first[6]["last_truck"] == "plow-1"
    lon, lat = lonlat_at(np.array([0.0, 400.0]))
    bbox = f"{lon[0] - 0.001},{lat[0] - 0.0001},{lon[1] + 0.001},{lat[1]}"
    part = _get(client, accounts, "/api/v1/maps/pieces", bbox=bbox)
    assert {f["properties"]["seq"] for f in part["features"]} == set(range(9))


def test_seeded_ice_is_one_spot_partly_treated_with_the_right_untreated_length(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    fc = _get(client, accounts, "/api/v1/maps/spots")
    assert len(fc["features"]) == 1 and fc["meta"]["total"] == 1
    spot = fc["features"][0]["properties"]
    np.testing.assert_allclose(spot["length_m"], ICE[1] - ICE[0], atol=1.0)
    np.testing.assert_allclose(spot["start_m"], ICE[0], atol=1.0)
    assert spot["truck"] == "plow-1" and spot["run_id"] == seeded["run1"]
    # on at 300 m, off at 337.5 m: the zero-velocity applicator 3.5 m behind the wheel with a
    # 0.387 s delay at 10 m/s lands everything 0.37 m further on, so half is untreated
    assert spot["treatment"] == "partly"
    np.testing.assert_allclose(spot["untreated_m"], 37.5, atol=1.0)
    np.testing.assert_allclose(spot["treated_m"], 37.5, atol=1.0)
    assert abs(datetime.fromisoformat(spot["seen_at"]) - (RUN1 + timedelta(seconds=30))) < (
        timedelta(seconds=1)
    )
    coords = fc["features"][0]["geometry"]["coordinates"]
    assert len(coords) > 50
    untreated = _get(client, accounts, "/api/v1/maps/spots", untreated="true")
    assert len(untreated["features"]) == 1
    none = _get(client, accounts, "/api/v1/maps/spots", truck_id=accounts.truck_ids["plow-2"])
    assert none["features"] == []


def test_fleet_figures(client: TestClient, accounts: Accounts, seeded: dict) -> None:
    fig = _get(client, accounts, "/api/v1/maps/figures")
    np.testing.assert_allclose(fig["km_driven"], 2.0, atol=0.01)
    np.testing.assert_allclose(fig["km_below_threshold"], 0.075, atol=0.001)
    np.testing.assert_allclose(fig["share_treated"], 0.5, atol=0.02)
    assert fig["untreated_spots"] == 1 and fig["slippery_spots"] == 1
    by_truck = {t["truck"]: t for t in fig["trucks"]}
    np.testing.assert_allclose(by_truck["plow-2"]["km_driven"], 1.0, atol=0.01)
    assert by_truck["plow-2"]["km_below_threshold"] == 0
    assert by_truck["plow-2"]["share_treated"] is None


def test_observations_are_paged_in_time_order_within_bbox_and_window(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    seen, cursor, pages = [], None, 0
    while True:
        params = {"limit": 700, **({"cursor": cursor} if cursor else {})}
        page = _get(client, accounts, "/api/v1/maps/observations", **params)
        seen += [f["properties"]["t"] for f in page["features"]]
        pages += 1
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert len(seen) == 2000 and len(set(seen)) == 2000 and pages == 3
    assert seen == sorted(seen, key=datetime.fromisoformat)
    lon, lat = lonlat_at(np.array([0.0, 100.0]))
    bbox = f"{lon[0] - 0.001},{lat[0] - 0.0001},{lon[1] + 0.001},{lat[1]}"
    near = _get(client, accounts, "/api/v1/maps/observations", bbox=bbox, limit=10000)
    assert 200 <= len(near["features"]) <= 202  # 0..100 m at 1 m spacing, two runs
    props = near["features"][0]["properties"]
    assert {"mu", "t", "run_id", "truck_id", "applicator_on"} <= set(props)


def test_late_batches_requeue_their_run(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    """A run driven later over the ice, uploaded after the map was read, shows up at once."""
    assert len(_get(client, accounts, "/api/v1/maps/spots")["features"]) == 1
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-2"),
        RunPlan(NOW - timedelta(hours=2), [(500.0, 520.0, 0.1)], seed=3),
        "run-late",
    )
    spots = _get(client, accounts, "/api/v1/maps/spots")["features"]
    assert len(spots) == 2
    late = next(s["properties"] for s in spots if s["properties"]["truck"] == "plow-2")
    np.testing.assert_allclose(late["length_m"], 20.0, atol=1.0)
    assert late["treatment"] == "not"


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"bbox": "1,2,3"}, "bbox"),
        ({"bbox": "10,50,5,60"}, "bbox"),
        ({"since": "2026-01-02T00:00:00Z", "until": "2026-01-01T00:00:00Z"}, "since"),
        ({"since": "2026-01-02T00:00:00"}, "since"),
    ],
)
def test_bad_queries_name_the_field(
    client: TestClient, accounts: Accounts, params: dict, field: str
) -> None:
    r = client.get("/api/v1/maps/pieces", params=params, headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 422
    assert r.headers["content-type"].startswith("application/problem+json")
    assert r.json()["errors"][0]["field"] == field


@pytest.mark.parametrize(
    "path",
    [
        "/api/v1/maps/pieces",
        "/api/v1/maps/spots",
        "/api/v1/maps/figures",
        "/api/v1/maps/observations",
        "/api/v1/segments",
    ],
)
def test_map_reads_need_a_reader_role(client: TestClient, accounts: Accounts, path: str) -> None:
    assert client.get(path).status_code == 401
    assert client.get(path, headers=accounts.headers(Role.TRUCK)).status_code == 403
    for role in (Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR):
        assert client.get(path, headers=accounts.headers(role)).status_code == 200


def test_a_run_that_fails_to_refresh_does_not_stop_the_map(
    client: TestClient, accounts: Accounts, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Fault injection: refreshing one run raises; reads still answer, the other run is
    on the map, and the failing run stays queued for the next refresh."""
    from sqlalchemy import text

    from server.services import map_refresh

    create_route(client, accounts)
    bad = upload_run(client, accounts.headers(Role.TRUCK, "plow-1"), RunPlan(RUN1, []), "bad")
    good = upload_run(client, accounts.headers(Role.TRUCK, "plow-2"), RunPlan(RUN2, []), "good")
    real = map_refresh.refresh_run

    def flaky(session, run_id: int, threshold: float) -> None:  # noqa: ANN001
        if run_id == bad:
            raise RuntimeError("injected")
        real(session, run_id, threshold)

    monkeypatch.setattr(map_refresh, "refresh_run", flaky)
    for _ in range(2):  # the first read may stop at the failing run; the next one goes on
        fig = _get(client, accounts, "/api/v1/maps/figures")
    by_truck = {t["truck"] for t in fig["trucks"]}
    assert by_truck == {"plow-2"}
    session = client.app.state.session_factory()
    queued = session.execute(text("SELECT run_id FROM map_refresh_queue")).scalars().all()
    session.close()
    assert queued == [bad] and good not in queued
    monkeypatch.setattr(map_refresh, "refresh_run", real)
    fig = _get(client, accounts, "/api/v1/maps/figures")
    assert {t["truck"] for t in fig["trucks"]} == {"plow-1", "plow-2"}
