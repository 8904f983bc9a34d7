"""ETag / If-None-Match on the map reads: a refresh that finds nothing new costs a 304."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from fastapi.testclient import TestClient

from server.models import Role
from server.services.http_cache import matches
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import ORIGIN, RunPlan, create_route, upload_run
from tests.server.test_tiles import tile_of

NOW = datetime.now(UTC).replace(microsecond=0)
SINCE = iso(NOW - timedelta(hours=6))
Z = 14
X, Y = tile_of(*ORIGIN, Z)
MAP_READS = [
    "/api/v1/maps/pieces",
    "/api/v1/maps/spots",
    f"/api/v1/maps/tiles/{Z}/{X}/{Y}.mvt",
]


@pytest.fixture()
def seeded(client: TestClient, accounts: Accounts) -> dict:
    route = create_route(client, accounts)
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-1"),
        RunPlan(NOW - timedelta(hours=2), [(300.0, 375.0, 0.2)], seed=1),
        "run-1",
    )
    return route


def _get(client: TestClient, accounts: Accounts, path: str, etag: str | None = None, **params):
    headers = accounts.headers(Role.SUPERVISOR)
    if etag:
        headers["If-None-Match"] = etag
    return client.get(path, params={"since": SINCE, **params}, headers=headers)


@pytest.mark.parametrize("path", MAP_READS)
def test_the_same_read_again_is_a_304_without_body_until_an_upload_changes_the_data(
    client: TestClient, accounts: Accounts, seeded: dict, path: str
) -> None:
    first = _get(client, accounts, path)
    assert first.status_code == 200 and first.content
    etag = first.headers["ETag"]
    assert etag.startswith('W/"')

    again = _get(client, accounts, path, etag)
    assert again.status_code == 304 and again.content == b""
    assert again.headers["ETag"] == etag

    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-2"),
        RunPlan(NOW - timedelta(hours=1), [], base_mu=0.6, seed=2),
        "run-2",
    )
    after = _get(client, accounts, path, etag)
    assert after.status_code == 200 and after.content
    assert after.headers["ETag"] != etag
    assert _get(client, accounts, path, after.headers["ETag"]).status_code == 304


def test_a_route_edit_changes_the_etag(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    etag = _get(client, accounts, MAP_READS[0]).headers["ETag"]
    r = client.patch(
        f"/api/v1/routes/{seeded['id']}",
        json={"description": "plowed first"},
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 200, r.text
    assert _get(client, accounts, MAP_READS[0], etag).status_code == 200


def test_the_etag_covers_the_parameters(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    etag = _get(client, accounts, MAP_READS[0]).headers["ETag"]
    other = _get(client, accounts, MAP_READS[0], etag, observed_only="true")
    assert other.status_code == 200 and other.headers["ETag"] != etag
    later = _get(client, accounts, MAP_READS[0], etag, since=iso(NOW - timedelta(hours=1)))
    assert later.status_code == 200 and later.headers["ETag"] != etag


def test_a_read_without_since_moves_with_the_clock_and_gets_no_etag(
    client: TestClient, accounts: Accounts, seeded: dict
) -> None:
    r = client.get(MAP_READS[0], headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200 and "ETag" not in r.headers
    assert r.headers["Cache-Control"] == "private, no-cache"


def test_no_304_without_authentication(
    client: TestClient, seeded: dict, accounts: Accounts
) -> None:
    etag = _get(client, accounts, MAP_READS[0]).headers["ETag"]
    r = client.get(MAP_READS[0], params={"since": SINCE}, headers={"If-None-Match": etag})
    assert r.status_code == 401


def test_if_none_match_is_compared_weakly_in_a_list() -> None:
    tag = 'W/"abc"'
    assert matches('"x", W/"abc"', tag) and matches('"abc"', tag) and matches("*", tag)
    assert not matches('W/"abd"', tag) and not matches(None, tag) and not matches("", tag)
