"""Simulated trucks of known wheel bias and gain driving one route, uploaded as trucks do.

The road's true μ varies piece by piece and changes from one round to the next (a new
surface each hour); in a round every truck drives the whole route a few minutes after the
one before. A wheel reads ``mu + bias + (gain - 1) (mu - MU_PIVOT) + noise``.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from datetime import datetime, timedelta

import httpx
import numpy as np

from tests.server.fleet import iso
from tests.server.map_seed import ROUTE_M, SPEED_MPS, lonlat_at

MU_PIVOT = 0.55
RATE_HZ = 5.0


@dataclass(frozen=True)
class Wheel:
    name: str
    bias_mu: float = 0.0
    gain: float = 1.0
    calibration_id: str | None = None

    def reads(self, mu: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
        out = mu + self.bias_mu + (self.gain - 1.0) * (mu - MU_PIVOT)
        return np.clip(out + rng.normal(0.0, noise, mu.size), 0.0, 1.5)


def surface(round_no: int, s_m: np.ndarray) -> np.ndarray:
    """True μ along the route in a round: one level per 50 m piece, 0.25 to 0.85."""
    rng = np.random.default_rng(1000 + round_no)
    levels = rng.uniform(0.25, 0.85, int(ROUTE_M // 50) + 1)
    return levels[(s_m // 50).astype(int)]


def drive_round(
    client: httpx.Client,
    headers: dict[str, dict[str, str]],
    wheels: list[Wheel],
    start: datetime,
    round_no: int,
    *,
    gap_s: float = 180.0,
    noise: float = 0.02,
    seed: int = 0,
) -> None:
    """Every wheel drives the route once, ``gap_s`` after the previous one, and uploads."""
    t_s = np.arange(0.0, ROUTE_M / SPEED_MPS, 1 / RATE_HZ)
    s = SPEED_MPS * t_s
    lon, lat = lonlat_at(s)
    true_mu = surface(round_no, s)
    for k, wheel in enumerate(wheels):
        rng = np.random.default_rng(seed * 1000 + round_no * 10 + k)
        mu = wheel.reads(true_mu, rng, noise)
        t0 = start + timedelta(seconds=k * gap_s)
        obs = [
            {
                "t": iso(t0 + timedelta(seconds=float(t))),
                "lat": float(la),
                "lon": float(lo),
                "mu": round(float(m), 4),
                "speed_mps": SPEED_MPS,
                "heading_deg": 0.0,
            }
            for t, lo, la, m in zip(t_s, lon, lat, mu, strict=True)
        ]
        batch = {
            "batch_id": str(uuid.uuid4()),
            "run_id": f"{wheel.name}-r{round_no}-{wheel.calibration_id or 'base'}",
            "calibration_id": wheel.calibration_id,
            "observations": obs,
        }
        r = client.post("/api/v1/uploads", json=batch, headers=headers[wheel.name])
        assert r.status_code in (200, 201), r.text
