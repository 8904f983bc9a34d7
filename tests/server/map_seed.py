"""Known map data for the issue-6 tests: a 1 km route north, runs along it with an ice patch.

Positions are placed at exact distances along the route in a local transverse Mercator, so
expected lengths are known: the route starts at ``ORIGIN`` and runs due north.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta

import numpy as np
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from server.services.route_geometry import LocalProjection
from tests.server.fleet import Accounts, iso

ORIGIN = (-93.2650, 44.9778)
PROJ = LocalProjection(*ORIGIN)
ROUTE_M = 1000.0
SPEED_MPS = 10.0
RATE_HZ = 10.0
ICE = (300.0, 375.0)
"""the ice patch of the first run, metres along the route"""


def lonlat_at(north_m: float | np.ndarray, east_m: float | np.ndarray = 0.0) -> tuple:
    north = np.atleast_1d(np.asarray(north_m, dtype=float))
    east = np.broadcast_to(np.asarray(east_m, dtype=float), north.shape)
    return PROJ.inverse(east, north)


def route_line(length_m: float = ROUTE_M) -> list[list[float]]:
    lon, lat = lonlat_at(np.array([0.0, length_m / 2, length_m]))
    return [[float(a), float(b), 250.0] for a, b in zip(lon, lat, strict=True)]


def create_route(client: TestClient, accounts: Accounts, name: str = "north", **extra) -> dict:
    r = client.post(
        "/api/v1/routes",
        json={
            "name": name,
            "geometry": {"type": "LineString", "coordinates": route_line()},
            **extra,
        },
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 201, r.text
    return r.json()


@dataclass
class RunPlan:
    """A run north along the route: μ per metre, applicator commands at wheel positions."""

    start: datetime
    mu_at: Sequence[tuple[float, float, float]]
    """(from_m, to_m, mu) stretches; elsewhere ``base_mu``"""
    base_mu: float = 0.8
    on_off_m: Sequence[tuple[float, float]] = ()
    """(on_m, off_m): the applicator commanded on when the wheel is at on_m, off at off_m"""
    noise: float = 0.02
    seed: int = 0
    length_m: float = ROUTE_M


def upload_run(client: TestClient, headers: dict[str, str], plan: RunPlan, run_id: str) -> int:
    rng = np.random.default_rng(plan.seed)
    t_s = np.arange(0.0, plan.length_m / SPEED_MPS, 1 / RATE_HZ)
    s = SPEED_MPS * t_s
    mu = np.full(s.size, plan.base_mu)
    for a, b, m in plan.mu_at:
        mu[(s >= a) & (s < b)] = m
    mu = np.clip(mu + rng.normal(0.0, plan.noise, s.size), 0.0, 1.5)
    lon, lat = lonlat_at(s)
    on = np.zeros(s.size, dtype=bool)
    for a, b in plan.on_off_m:
        on |= (s >= a) & (s < b)
    obs = [
        {
            "t": iso(plan.start + timedelta(seconds=float(t))),
            "lat": float(la),
            "lon": float(lo),
            "mu": round(float(m), 4),
            "speed_mps": SPEED_MPS,
            "heading_deg": 0.0,
            "applicator_on": bool(o),
            "applicator_reason": "friction" if o else "none",
        }
        for t, lo, la, m, o in zip(t_s, lon, lat, mu, on, strict=True)
    ]
    events = []
    for a, b in plan.on_off_m:
        for pos, kind in ((a, "applicator_on"), (b, "applicator_off")):
            events.append(
                {
                    "t": iso(plan.start + timedelta(seconds=pos / SPEED_MPS)),
                    "event": kind,
                    "reason": "friction",
                }
            )
    batch = {"batch_id": str(uuid.uuid4()), "run_id": run_id, "observations": obs, "events": events}
    r = client.post("/api/v1/uploads", json=batch, headers=headers)
    assert r.status_code in (200, 201), r.text
    return int(r.json()["run_id"])


def table_rows(session: Session, tables: Sequence[str]) -> dict[str, list[tuple]]:
    """Every row of each table, sorted: to compare derived tables kept run by run with a
    rebuild."""
    return {
        t: sorted(tuple(r) for r in session.execute(text(f"SELECT * FROM {t}")).all())
        for t in tables
    }
