"""Where material landed (the treated layer), slippery spots grouped by place with their
passes, a later treated pass clearing a place, and a supervisor's acknowledgement."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
from fastapi.testclient import TestClient

from server.models import Role
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import ICE, RunPlan, create_route, upload_run

NOW = datetime.now(UTC).replace(microsecond=0)
ICE2 = (700.0, 760.0)


def _get(client: TestClient, accounts: Accounts, path: str, since: datetime) -> dict:
    r = client.get(
        path,
        params={"since": iso(since), "until": iso(NOW + timedelta(minutes=1))},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    return r.json()


def test_treated_layer_shows_what_the_spot_list_says(
    client: TestClient, accounts: Accounts
) -> None:
    create_route(client, accounts)
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-1"),
        RunPlan(NOW - timedelta(hours=1), [(ICE[0], ICE[1], 0.2)], on_off_m=[(300.0, 337.5)]),
        "run-ice",
    )
    since = NOW - timedelta(hours=2)
    (spot,) = _get(client, accounts, "/api/v1/maps/spots", since)["features"]
    p = spot["properties"]
    assert p["treatment"] == "partly" and p["untreated_m"] > 20
    treated = _get(client, accounts, "/api/v1/maps/treated", since)["features"]
    assert treated, "no treated stretch"
    assert {f["properties"]["truck"] for f in treated} == {"plow-1"}
    # the run's only treatment overlaps the spot by what the spot calls treated
    total = sum(f["properties"]["length_m"] for f in treated)
    np.testing.assert_allclose(total, 37.5, atol=2.0)
    np.testing.assert_allclose(p["treated_m"] + p["untreated_m"], p["length_m"], atol=0.05)
    np.testing.assert_allclose(min(total, p["length_m"]), p["treated_m"], atol=2.0)
    # a window before the run has none
    early = client.get(
        "/api/v1/maps/treated",
        params={"since": iso(NOW - timedelta(hours=5)), "until": iso(NOW - timedelta(hours=4))},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert early.status_code == 200 and early.json()["features"] == []


def test_passes_group_by_place_and_a_treated_pass_clears_it(
    client: TestClient, accounts: Accounts
) -> None:
    create_route(client, accounts)
    plans = [
        ("plow-1", NOW - timedelta(minutes=50), [(*ICE, 0.2), (*ICE2, 0.25)], []),
        ("plow-2", NOW - timedelta(minutes=30), [(*ICE, 0.2), (*ICE2, 0.25)], []),
        ("plow-1", NOW - timedelta(minutes=10), [(*ICE, 0.2)], [(250.0, 420.0)]),
    ]
    for i, (truck, start, ice, on) in enumerate(plans):
        upload_run(
            client,
            accounts.headers(Role.TRUCK, truck),
            RunPlan(start, [(a, b, m) for a, b, m in ice], on_off_m=on, seed=i),
            f"pass-{i}",
        )
    since = NOW - timedelta(hours=1)
    spots = _get(client, accounts, "/api/v1/maps/spots", since)["features"]
    assert len(spots) == 5  # one per pass and place
    places = _get(client, accounts, "/api/v1/maps/spots/places", since)["features"]
    assert len(places) == 2
    by_status = {f["properties"]["status"]: f["properties"] for f in places}
    cleared, still = by_status["cleared"], by_status["open"]
    assert [x["truck"] for x in cleared["passes"]] == ["plow-1", "plow-2", "plow-1"]
    assert [x["treatment"] for x in cleared["passes"]] == ["fully", "not", "not"]
    assert cleared["truck"] == "plow-2"  # located by its latest untreated pass
    assert cleared["cleared_by"]["truck"] == "plow-1"
    assert [x["truck"] for x in still["passes"]] == ["plow-2", "plow-1"]
    assert still["cleared_by"] is None and still["acknowledged"] is None


def test_a_supervisor_acknowledges_a_spot(client: TestClient, accounts: Accounts) -> None:
    create_route(client, accounts)
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-1"),
        RunPlan(NOW - timedelta(minutes=20), [(*ICE, 0.2)]),
        "run-ice",
    )
    since = NOW - timedelta(hours=1)
    (place,) = _get(client, accounts, "/api/v1/maps/spots/places", since)["features"]
    spot_id = place["properties"]["spot_id"]
    url = f"/api/v1/maps/spots/{spot_id}/acknowledgement"
    sup = accounts.headers(Role.SUPERVISOR)
    r = client.put(url, json={"note": "sent plow-2 back"}, headers=sup)
    assert r.status_code == 200, r.text
    assert r.json()["by"] == "supervisor-user" and r.json()["note"] == "sent plow-2 back"
    (place,) = _get(client, accounts, "/api/v1/maps/spots/places", since)["features"]
    ack = place["properties"]["acknowledged"]
    assert ack["by"] == "supervisor-user" and ack["note"] == "sent plow-2 back"
    # trucks may not; an unknown spot is a 404; an overlong note a 422 naming the field
    assert client.put(url, json={}, headers=accounts.headers(Role.TRUCK)).status_code == 403
    missing = client.put("/api/v1/maps/spots/999999/acknowledgement", json={}, headers=sup)
    assert missing.status_code == 404
    long = client.put(url, json={"note": "x" * 501}, headers=sup)
    assert long.status_code == 422 and "note" in long.text
    huge = client.put(f"/api/v1/maps/spots/{2**70}/acknowledgement", json={}, headers=sup)
    assert huge.status_code == 422
