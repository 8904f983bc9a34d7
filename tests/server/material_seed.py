"""Runs for the material and shift-report tests, uploaded through the real upload path.

Built on ``map_seed`` (a 1 km route due north, 10 m/s, 10 observations a second, so the
wheel is at ``10 · t`` metres): μ exactly as planned (no noise), applicator commands at
given wheel positions, and optionally the spread rate a controller reports. Truck
``plow-1`` is zero-velocity with L = 3.5 m, so a command at wheel position x lands at
``x + 10 · 0.387 − 3.5 = x + 0.37`` m.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from datetime import timedelta

import numpy as np
from fastapi.testclient import TestClient

from domain.vocabulary import APPLICATOR_DELAY_S_DEFAULT
from tests.server.fleet import iso
from tests.server.map_seed import RATE_HZ, SPEED_MPS, RunPlan, lonlat_at

L_M = 3.5
LAND_SHIFT_M = SPEED_MPS * APPLICATOR_DELAY_S_DEFAULT - L_M
"""how far past the wheel's position at the command its material lands (0.37 m)"""


def low_edges(a: float, b: float, base: float = 0.8, low: float = 0.2, thr: float = 0.4) -> tuple:
    """Where a noiseless μ step from ``base`` to ``low`` on [a, b) crosses the threshold:
    interpolated between the 1 m samples either side (``slippery_spots.find_stretches``)."""
    f = (base - thr) / (base - low)
    return a - 1 + f, b - 1 + (1 - f)


def upload(
    client: TestClient,
    headers: dict[str, str],
    plan: RunPlan,
    run_id: str,
    *,
    rate_kg_per_lane_km: float | None = None,
    path: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
) -> int:
    """Upload the plan's run; ``path`` maps the wheel's distance to (north, east) metres of
    the local projection (default: due north along the route)."""
    step_m = SPEED_MPS / RATE_HZ
    s = np.arange(int(round(plan.length_m / step_m))) * step_m  # whole metres, exactly
    t_s = s / SPEED_MPS
    mu = np.full(s.size, plan.base_mu)
    for a, b, m in plan.mu_at:
        mu[(s >= a) & (s < b)] = m
    lon, lat = lonlat_at(*path(s)) if path else lonlat_at(s)
    extra = (
        {} if rate_kg_per_lane_km is None else {"spread_rate_kg_per_lane_km": rate_kg_per_lane_km}
    )
    obs = [
        {
            "t": iso(plan.start + timedelta(seconds=float(t))),
            "lat": float(la),
            "lon": float(lo),
            "mu": float(m),
            "speed_mps": SPEED_MPS,
            **extra,
        }
        for t, lo, la, m in zip(t_s, lon, lat, mu, strict=True)
    ]
    events = [
        {
            "t": iso(plan.start + timedelta(seconds=pos / SPEED_MPS)),
            "event": kind,
            "reason": "friction",
        }
        for a, b in plan.on_off_m
        for pos, kind in ((a, "applicator_on"), (b, "applicator_off"))
    ]
    batch = {"batch_id": str(uuid.uuid4()), "run_id": run_id, "observations": obs, "events": events}
    r = client.post("/api/v1/uploads", json=batch, headers=headers)
    assert r.status_code in (200, 201), r.text
    return int(r.json()["run_id"])
