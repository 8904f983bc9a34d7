"""Fleet figures for a time window: km driven, km below the μ threshold, the share of it
treated, and the untreated slippery spots (from the per-run-hour aggregates); and the
material laid, where, and what an always-on applicator would have used
(``server.services.material``, over the same whole hours)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.errors import InvalidInputError
from server.services import material
from server.services.friction_map import Window
from server.services.utc_buckets import ceil_utc, floor_utc

_SQL = """
WITH h AS (
    SELECT truck_id, sum(distance_m) AS d, sum(low_m) AS low, sum(low_treated_m) AS low_t
    FROM run_hour_stats
    WHERE hour >= date_trunc('hour', CAST(:since AS timestamptz), 'UTC') AND hour < :until
    GROUP BY truck_id
), s AS (
    SELECT truck_id, count(*) AS spots, count(*) FILTER (WHERE status <> 'fully') AS untreated,
           sum(untreated_m) AS untreated_m
    FROM slippery_spots
    WHERE t_start >= date_trunc('hour', CAST(:since AS timestamptz), 'UTC')
      AND date_trunc('hour', t_start, 'UTC') < :until
    GROUP BY truck_id
)
SELECT coalesce(h.truck_id, s.truck_id) AS truck_id, t.name AS truck,
       coalesce(h.d, 0) AS d, coalesce(h.low, 0) AS low, coalesce(h.low_t, 0) AS low_t,
       coalesce(s.spots, 0) AS spots, coalesce(s.untreated, 0) AS untreated,
       coalesce(s.untreated_m, 0) AS untreated_m
FROM h FULL JOIN s ON s.truck_id = h.truck_id
JOIN trucks t ON t.id = coalesce(h.truck_id, s.truck_id)
ORDER BY t.name
"""


def _figures(
    d: float, low: float, low_t: float, spots: int, untreated: int, um: float
) -> dict[str, Any]:
    return {
        "km_driven": round(d / 1000, 3),
        "km_below_threshold": round(low / 1000, 3),
        "km_below_treated": round(low_t / 1000, 3),
        "share_treated": round(low_t / low, 4) if low > 0 else None,
        "slippery_spots": spots,
        "untreated_spots": untreated,
        "untreated_m": round(um, 1),
    }


def _whole_hours(window: Window) -> Window:
    """The window as the hourly aggregates read it: from the hour ``since`` falls in to the
    end of the hour ``until`` falls in."""
    return Window(floor_utc(window.since), ceil_utc(window.until))


def fleet_figures(session: Session, window: Window, threshold: float) -> dict[str, Any]:
    rows = session.execute(text(_SQL), {"since": window.since, "until": window.until}).all()
    try:
        laid: dict[str, Any] | None = material.material_report(
            session, _whole_hours(window), threshold
        )
    except InvalidInputError:  # more runs than are counted at once: say so, don't guess
        laid = None
    by_truck = material.by_truck(laid) if laid is not None else {}
    per_truck = [
        {
            "truck_id": r.truck_id,
            "truck": r.truck,
            **_figures(r.d, r.low, r.low_t, r.spots, r.untreated, r.untreated_m),
            "material": by_truck.get(r.truck_id, material.nothing_laid()) if laid else None,
        }
        for r in rows
    ]
    total = _figures(
        sum(r.d for r in rows),
        sum(r.low for r in rows),
        sum(r.low_t for r in rows),
        sum(r.spots for r in rows),
        sum(r.untreated for r in rows),
        sum(r.untreated_m for r in rows),
    )
    total["material"] = laid["total"] if laid is not None else None
    return {**window.members(), "mu_threshold": threshold, **total, "trucks": per_truck}
