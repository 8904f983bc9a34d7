"""What raises an alert: an untreated spot on a route, a truck gone silent, a drifting wheel.

Each trigger gives its alert a dedupe key, so judging the same thing again (map refresh
redoes a run whenever more of it arrives; the worker looks for offline trucks every few
seconds; cross-calibration runs again) never alerts twice.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import RowMapping, func, select, text
from sqlalchemy.orm import Session

from server.models.alerts import AlertKind
from server.services import fleet_calibration
from server.services.alerts import store
from server.services.friction_map import Window
from server.settings import Settings

log = logging.getLogger(__name__)

ROUTE_TOLERANCE_M = 15.0
"""a spot this close to a route is on it (map refresh's snap tolerance)"""
SETTLE_MARGIN_M = 50.0
"""a spot is judged once the wheel is this far (plus the wheel-to-applicator distance)
past its end: until then material may still land on it"""

_UNTREATED_ON_ROUTES = text(
    """
    SELECT sp.id, sp.run_id, sp.truck_id, tr.name AS truck, r.id AS route_id,
           r.name AS route, sp.t_start, sp.t_end, sp.length_m, sp.min_mu, sp.threshold,
           sp.status, sp.treated_m, sp.untreated_m,
           ST_X(ST_LineInterpolatePoint(sp.geom, 0.5)) AS lon,
           ST_Y(ST_LineInterpolatePoint(sp.geom, 0.5)) AS lat
    FROM slippery_spots sp
    JOIN trucks tr ON tr.id = sp.truck_id
    JOIN routes r ON sp.geom && ST_Expand(ST_Force2D(r.geom), :deg)
      AND ST_DWithin(sp.geom::geography, ST_Force2D(r.geom)::geography, :tol)
    WHERE sp.run_id = :run AND sp.status <> 'fully' AND sp.end_m <= :settled_m
    ORDER BY sp.t_start, r.id
    """
)


def spots_judged(
    session: Session, run_id: int, run_end_m: float, wheel_to_applicator_m: float
) -> int:
    """Alert each untreated spot of the run that lies on a route, once per (spot, route).

    Called by map refresh after it stored the run's spots (``run_end_m``: how far the run
    has driven so far). A failure here is logged and leaves the map refresh alone.
    Returns the number of new alerts."""
    settled_m = run_end_m - wheel_to_applicator_m - SETTLE_MARGIN_M
    try:
        with session.begin_nested():
            rows = session.execute(
                _UNTREATED_ON_ROUTES,
                {
                    "run": run_id,
                    "settled_m": settled_m,
                    "tol": ROUTE_TOLERANCE_M,
                    "deg": 2 * ROUTE_TOLERANCE_M / 60_000,
                },
            ).all()
            return sum(_spot_alert(session, r._mapping) is not None for r in rows)
    except Exception:
        log.exception("alerts for the spots of run %s failed; the map goes on", run_id)
        return 0


def _spot_alert(session: Session, r: RowMapping) -> int | None:
    t_start: datetime = r["t_start"]
    details = {
        "spot_id": r["id"],
        "run_id": r["run_id"],
        "truck_id": r["truck_id"],
        "truck": r["truck"],
        "route_id": r["route_id"],
        "route": r["route"],
        "seen_at": t_start.isoformat(),
        "seen_until": r["t_end"].isoformat(),
        "length_m": round(float(r["length_m"]), 1),
        "min_mu": round(float(r["min_mu"]), 3),
        "mu_threshold": round(float(r["threshold"]), 3),
        "treatment": r["status"],
        "treated_m": round(float(r["treated_m"]), 1),
        "untreated_m": round(float(r["untreated_m"]), 1),
        "lon": round(float(r["lon"]), 6),
        "lat": round(float(r["lat"]), 6),
    }
    return store.raise_alert(
        session,
        AlertKind.UNTREATED_SPOT,
        # keyed like spot acknowledgements (run, start): map refresh rebuilds spot ids
        f"spot:{r['run_id']}:{t_start.isoformat()}:route:{r['route_id']}",
        occurred_at=r["t_end"],
        details=details,
        route_id=r["route_id"],
        truck_id=r["truck_id"],
    )


_SILENT_TRUCKS = text(
    """
    SELECT t.id, t.name, t.route_id, t.last_report_at, t.last_position_time,
           t.last_speed_mps, ST_X(t.last_position) AS lon, ST_Y(t.last_position) AS lat
    FROM trucks t
    WHERE t.is_active AND t.last_report_at IS NOT NULL
      AND t.last_report_at <= :silent_since AND t.last_report_at > :shift_since
      AND coalesce(t.last_speed_mps, 0) >= :moving
    ORDER BY t.id
    """
)


def check_offline(
    session: Session,
    now: datetime,
    offline_after_s: float,
    shift_s: float,
    moving_mps: float,
) -> int:
    """Alert each truck that reported during the shift (within ``shift_s`` of ``now``),
    was moving, and has sent nothing for ``offline_after_s``: once per silence (keyed by
    its last report). ``now`` is the worker's clock. Returns the number of new alerts."""
    rows = session.execute(
        _SILENT_TRUCKS,
        {
            "silent_since": now - timedelta(seconds=offline_after_s),
            "shift_since": now - timedelta(seconds=shift_s),
            "moving": moving_mps,
        },
    ).all()
    new = 0
    for r in rows:
        last: datetime = r.last_report_at
        details = {
            "truck_id": r.id,
            "truck": r.name,
            "route_id": r.route_id,
            "last_report_at": last.isoformat(),
            "last_position_time": r.last_position_time and r.last_position_time.isoformat(),
            "last_speed_mps": r.last_speed_mps,
            "lon": r.lon,
            "lat": r.lat,
            "offline_after_s": offline_after_s,
            "silent_s": round((now - last).total_seconds(), 1),
        }
        alert_id = store.raise_alert(
            session,
            AlertKind.TRUCK_OFFLINE,
            f"offline:{r.id}:{last.isoformat()}",
            occurred_at=last + timedelta(seconds=offline_after_s),
            details=details,
            route_id=r.route_id,
            truck_id=r.id,
        )
        new += alert_id is not None
    return new


def alert_wheel_flagged(
    session: Session,
    truck_id: int,
    details: Mapping[str, Any],
    *,
    at: datetime | None = None,
) -> int | None:
    """Alert that cross-calibration flagged the truck's wheel (``details``: the fit's
    figures, as JSON-able values). Once per truck and UTC day of ``at`` (default: the
    database's now), so a fit re-run the same day does not alert again. Returns the new
    alert's id, or None (already alerted today, or an unknown truck)."""
    truck = store.truck_route(session, truck_id)
    if truck is None:
        return None
    name, route_id = truck
    when = at if at is not None else session.execute(select(func.now())).scalar_one()
    return store.raise_alert(
        session,
        AlertKind.WHEEL_FLAGGED,
        f"wheel:{truck_id}:{when.astimezone(UTC):%Y-%m-%d}",
        occurred_at=when,
        details={
            "truck_id": truck_id,
            "truck": name,
            "route_id": route_id,
            **json.loads(json.dumps(dict(details), default=str)),
        },
        route_id=route_id,
        truck_id=truck_id,
    )


def check_wheels(session: Session, now: datetime, settings: Settings) -> int:
    """Alert every truck whose current wheel cross-calibration flags over the window before
    ``now`` (``alert_wheel_window_s``; once per truck and UTC day). Returns the new alerts."""
    window = Window(now - timedelta(seconds=settings.alert_wheel_window_s), now)
    cfg = fleet_calibration.CalibrationConfig.from_settings(settings)
    new = 0
    for wheel in fleet_calibration.flagged_trucks(session, window, cfg):
        details = {
            "bias": wheel.bias_mu,
            "gain": wheel.gain,
            "pairs": wheel.pairs,
            "calibration_id": wheel.calibration_id,
            "reasons": list(wheel.reasons),
        }
        if alert_wheel_flagged(session, wheel.truck_id, details, at=now) is not None:
            new += 1
    return new
