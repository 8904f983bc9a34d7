"""Vector tiles (ST_AsMVT) of pieces and observations, decoded and checked."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import pytest
from fastapi.testclient import TestClient

from server.models import Role
from tests.server.fleet import Accounts
from tests.server.map_seed import ORIGIN, RunPlan, create_route, lonlat_at, upload_run
from tests.server.mvt import decode


def tile_of(lon: float, lat: float, z: int) -> tuple[int, int]:
    n = 1 << z
    x = int((lon + 180) / 360 * n)
    y = int((1 - math.asinh(math.tan(math.radians(lat))) / math.pi) / 2 * n)
    return x, y


@pytest.fixture()
def seeded(client: TestClient, accounts: Accounts) -> None:
    create_route(client, accounts)
    upload_run(
        client,
        accounts.headers(Role.TRUCK),
        RunPlan(datetime.now(UTC) - timedelta(hours=1), [(300.0, 375.0, 0.2)], seed=9),
        "tile-run",
    )


def _tile(client: TestClient, accounts: Accounts, z: int, x: int, y: int, **params) -> bytes:
    r = client.get(
        f"/api/v1/maps/tiles/{z}/{x}/{y}.mvt",
        params=params,
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/vnd.mapbox-vector-tile"
    return r.content


def test_zoomed_out_tile_has_every_piece_and_a_grid_of_observations(
    client: TestClient, accounts: Accounts, seeded: None
) -> None:
    x, y = tile_of(*ORIGIN, 10)  # a 39 km tile holds the whole 1 km route
    assert set(decode(_tile(client, accounts, 10, x, y))) == {"pieces"}  # zoomed out: pieces
    layers = decode(_tile(client, accounts, 10, x, y, layers="pieces,observations"))
    assert set(layers) == {"pieces", "observations"}
    pieces = layers["pieces"]  # zoomed out: lines of 8 consecutive pieces (generalised)
    assert len(pieces) == 3 and all(p["_type"] == 2 for p in pieces)
    assert sum(p["pieces"] for p in pieces) == 20
    assert min(p["min_mu"] for p in pieces) < 0.3
    cells = layers["observations"]
    assert sum(c["count"] for c in cells) == 1000  # every observation counted once
    assert len(cells) < 100  # ... in a handful of 16-pixel cells
    assert min(c["min_mu"] for c in cells) < 0.3


def test_zoomed_in_tile_has_raw_observations(
    client: TestClient, accounts: Accounts, seeded: None
) -> None:
    lon, lat = lonlat_at(330.0)
    x, y = tile_of(float(lon[0]), float(lat[0]), 17)  # ~300 m across
    layers = decode(_tile(client, accounts, 17, x, y, layers="observations"))
    assert set(layers) == {"observations"}
    obs = layers["observations"]
    assert 50 < len(obs) <= 1000 and all(o["_type"] == 1 for o in obs)
    assert {"mu", "t", "run_id", "applicator_on"} <= set(obs[0])


def test_empty_and_bad_tiles(client: TestClient, accounts: Accounts, seeded: None) -> None:
    assert _tile(client, accounts, 10, 0, 0) == b""
    sup = accounts.headers(Role.SUPERVISOR)
    bad = client.get("/api/v1/maps/tiles/3/8/1.mvt", headers=sup)
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "x"
    bad = client.get("/api/v1/maps/tiles/3/1/1.mvt", params={"layers": "roads"}, headers=sup)
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "layers"
    assert client.get("/api/v1/maps/tiles/3/1/1.mvt").status_code == 401


def test_treated_layer_in_tiles_is_where_material_landed(
    client: TestClient, accounts: Accounts
) -> None:
    """The tiles' ``treated`` layer holds the same landed stretches as GET /maps/treated."""
    create_route(client, accounts)
    start = datetime.now(UTC) - timedelta(hours=1)
    plan = RunPlan(start, [(300.0, 375.0, 0.2)], on_off_m=[(300.0, 337.5)], seed=9)
    upload_run(client, accounts.headers(Role.TRUCK), plan, "treated-run")
    x, y = tile_of(*ORIGIN, 10)
    assert "treated" not in decode(_tile(client, accounts, 10, x, y))  # asked for only
    layers = decode(_tile(client, accounts, 10, x, y, layers="pieces,treated"))
    assert list(layers) == ["treated", "pieces"]  # treated first: drawn under the pieces
    window = {"since": start.isoformat(), "until": datetime.now(UTC).isoformat()}
    geojson = client.get(
        "/api/v1/maps/treated", params=window, headers=accounts.headers(Role.SUPERVISOR)
    ).json()["features"]
    tiled = layers["treated"]
    assert len(tiled) == len(geojson) >= 1 and all(f["_type"] == 2 for f in tiled)
    assert sorted(f["length_m"] for f in tiled) == sorted(
        f["properties"]["length_m"] for f in geojson
    )
    far = decode(_tile(client, accounts, 10, 0, 0, layers="treated"))
    assert far.get("treated", []) == []  # nothing landed on the other side of the world
