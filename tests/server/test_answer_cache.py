"""Map answers kept by ETag: the same question at the same data version is computed once;
new data (a new data version) is computed afresh; a window without ``since`` is not kept.

The proof that an answer came from the cache: the current state is changed behind the
data version's back (a direct UPDATE, which no real path does), and the answer does not
show it until an upload moves the version."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from server.services.answer_cache import AnswerCache
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import ORIGIN, RunPlan, create_route, upload_run
from tests.server.mvt import decode
from tests.server.test_tiles import tile_of

NOW = datetime.now(UTC).replace(microsecond=0)
SINCE = iso(NOW - timedelta(hours=6))
X, Y = tile_of(*ORIGIN, 12)


@pytest.fixture()
def seeded(client: TestClient, accounts: Accounts) -> None:
    create_route(client, accounts)
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-1"),
        RunPlan(NOW - timedelta(hours=2), [(300.0, 375.0, 0.2)], seed=1),
        "run-1",
    )


def _min_mu(client: TestClient, accounts: Accounts, path: str, **params: str) -> float:
    r = client.get(path, params=params, headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200, r.text
    if path.endswith(".mvt"):
        return min(f["min_mu"] for f in decode(r.content)["pieces"] if "min_mu" in f)
    return min(
        f["properties"]["min_mu"]
        for f in r.json()["features"]
        if f["properties"]["min_mu"] is not None
    )


def _tamper(session: Session) -> None:
    session.execute(text("UPDATE road_piece_hours SET min_mu = 0.001"))
    session.execute(text("UPDATE road_piece_days SET min_mu = 0.001"))
    session.execute(text("UPDATE road_piece_since SET min_mu = 0.001"))
    session.commit()


@pytest.mark.parametrize("path", ["/api/v1/maps/pieces", f"/api/v1/maps/tiles/12/{X}/{Y}.mvt"])
def test_the_same_question_at_the_same_data_version_is_answered_from_memory(
    client: TestClient, accounts: Accounts, session: Session, seeded: None, path: str
) -> None:
    first = _min_mu(client, accounts, path, since=SINCE)
    assert 0.1 < first < 0.3
    _tamper(session)
    assert _min_mu(client, accounts, path, since=SINCE) == first  # kept: same version
    assert _min_mu(client, accounts, path) == pytest.approx(0.001)  # no since: not kept
    upload_run(  # new data: a new version, computed afresh (the tampered hours show)
        client,
        accounts.headers(Role.TRUCK, "plow-2"),
        RunPlan(NOW - timedelta(hours=1), [], base_mu=0.6, seed=2, length_m=100.0),
        "run-2",
    )
    assert _min_mu(client, accounts, path, since=SINCE) == pytest.approx(0.001)


def test_the_cache_keeps_the_recently_used_within_its_bytes() -> None:
    cache = AnswerCache(max_bytes=350)
    for k in "abc":
        cache.put(k, k.encode() * 100)
    assert cache.get("a") == b"a" * 100  # a is now the most recent
    cache.put("d", b"d" * 100)  # over 350 bytes: the least recently used (b) goes
    assert cache.get("b") is None
    assert [cache.get(k) is not None for k in "acd"] == [True, True, True]
    cache.put("e", b"e" * 176)  # more than half the cache: not kept
    assert cache.get("e") is None and cache.get(None) is None
