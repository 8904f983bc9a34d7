"""Seed for the feed's tests: a route driven by a truck, a run along it over an ice patch,
a bridge segment, and a route no truck drives (its segment is not published).

Times are whole minutes, so the feed's cutoff (rounded down to a minute) lands exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import text

from server.models import Role
from tests.server.fleet import Accounts
from tests.server.map_seed import (
    ROUTE_M,
    SPEED_MPS,
    RunPlan,
    create_route,
    route_line,
    upload_run,
)

TRUCK_NAME = "Zamboni-Plow-4711"
"""a name that cannot occur in a response by chance"""
OTHER_TRUCK = "Quokka-Truck-0815"
RUN_ID = "run-zz-secret-77"
TRUCK_ID0 = 987_651
RUN_S = ROUTE_M / SPEED_MPS
"""the run takes 100 s"""


@dataclass
class Feed:
    app: FastAPI
    client: TestClient
    accounts: Accounts
    t0: datetime
    """start of the run (a whole minute)"""
    created: datetime
    """about when the routes and segments were made (database now)"""
    route_id: int
    truck_ids: list[int]
    truck_names: list[str]
    truck_tokens: list[str]
    delay_s: float

    def at(self, t: datetime) -> None:
        """Set the feed's clock."""
        self.app.state.ogc.clock = lambda: t

    def all_visible(self) -> None:
        """A clock at which the run, its spot and the segments are all older than the delay."""
        self.at(max(self.t0 + timedelta(seconds=RUN_S), self.created) + self.delay())

    def delay(self) -> timedelta:
        return timedelta(seconds=self.delay_s + 180)


def whole_minute(t: datetime) -> datetime:
    return t.replace(second=0, microsecond=0)


def seed_feed(app: FastAPI, client: TestClient, accounts: Accounts) -> Feed:
    # truck ids no other number in a response can equal by chance (see the leak test)
    accounts.session.execute(text(f"ALTER TABLE trucks ALTER COLUMN id RESTART WITH {TRUCK_ID0}"))
    accounts.session.commit()
    token = accounts.truck(TRUCK_NAME)
    accounts.truck(OTHER_TRUCK)
    truck_id = accounts.truck_ids[TRUCK_NAME]
    created = datetime.now(UTC)
    route = create_route(client, accounts, "north", truck_ids=[truck_id])
    editor = accounts.headers(Role.OPERATOR)
    r = client.post(
        f"/api/v1/routes/{route['id']}/segments",
        json={"kind": "bridge", "start_m": 100, "end_m": 200},
        headers=editor,
    )
    assert r.status_code == 201, r.text
    far = [[lon + 0.05, lat, z] for lon, lat, z in route_line()]
    r = client.post(
        "/api/v1/routes",
        json={"name": "nobody drives this", "geometry": {"type": "LineString", "coordinates": far}},
        headers=editor,
    )
    assert r.status_code == 201, r.text
    lonely = r.json()
    r = client.post(
        f"/api/v1/routes/{lonely['id']}/segments",
        json={"kind": "stop_sign", "start_m": 10, "end_m": 30},
        headers=editor,
    )
    assert r.status_code == 201, r.text
    t0 = whole_minute(created - timedelta(hours=2))
    upload_run(
        client,
        {"Authorization": f"Bearer {token}"},
        RunPlan(start=t0, mu_at=[(300.0, 375.0, 0.15)]),
        RUN_ID,
    )
    names = [TRUCK_NAME, OTHER_TRUCK]
    return Feed(
        app=app,
        client=client,
        accounts=accounts,
        t0=t0,
        created=created,
        route_id=int(route["id"]),
        truck_ids=[accounts.truck_ids[n] for n in names],
        truck_names=names,
        truck_tokens=[accounts.truck_tokens[n] for n in names],
        delay_s=app.state.settings.public_feed_delay_s,
    )
