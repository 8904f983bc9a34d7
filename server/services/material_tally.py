"""The material tally kept in the database: per run, UTC hour, route and material, the sums
the material report adds up (``run_material_hours``), and what each run's tally was
computed from (``run_material_state``).

A run's state is ``passes.RUN_STATE`` (its data, its truck's geometry, the routes, their
segments and publications) with its truck's spread rates and the μ threshold. A run whose
stored state differs from its current one (or that has none) is *stale*: the map refresh
tallies it again (``material.refresh_tally``) and until then the material report analyses
it per read, as it did before the tally existed. Deleting a run deletes its tally (foreign
keys). This module only stores and reads; the accounting is ``server.services.material``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.services.passes import RUN_STATE, RUN_STATE_FROM

SUMS = (
    "km_driven",
    "lane_km_driven",
    "lane_km_treated",
    "low_mu_lane_km",
    "low_mu_treated_lane_km",
    "unrated_lane_km",
    "material_kg",
    "on_low_mu_kg",
    "on_segments_kg",
    "waste_kg",
    "always_on_kg",
)
"""the summed lengths (km, lane-km) and masses (kg) of one tally"""

NO_ROUTE = -1
"""``route_id`` of pieces on no route"""

_STATE = f"concat_ws('|', {RUN_STATE}, coalesce(rt.v, ''), CAST(:thr AS double precision))"
_STATE_FROM = (
    f"{RUN_STATE_FROM} LEFT JOIN (SELECT truck_id, count(*) || ' ' || max(id) AS v "
    "FROM truck_spread_rates GROUP BY truck_id) rt ON rt.truck_id = r.truck_id"
)
_STALE_SQL = text(
    f"SELECT r.id FROM {_STATE_FROM} "
    "WHERE (CAST(:since AS timestamptz) IS NULL OR r.ended_at IS NULL OR r.ended_at >= :since) "
    "AND (CAST(:until AS timestamptz) IS NULL OR r.started_at IS NULL OR r.started_at < :until) "
    "AND (CAST(:truck AS int) IS NULL OR r.truck_id = :truck) AND NOT EXISTS ("
    f" SELECT 1 FROM run_material_state m WHERE m.run_id = r.id AND m.state = {_STATE}) "
    "ORDER BY r.id DESC"
)
_STATE_OF_SQL = text(f"SELECT {_STATE} FROM {_STATE_FROM} WHERE r.id = :r")


@dataclass(frozen=True)
class Part:
    """One run's sums for one hour, route (``NO_ROUTE``: none) and material."""

    run_id: int
    truck_id: int
    hour: datetime
    route_id: int
    material: str
    sums: dict[str, float]

    @property
    def order(self) -> tuple[int, datetime, int, str]:
        return (self.run_id, self.hour, self.route_id, self.material)


def stale(
    session: Session,
    threshold: float,
    *,
    since: datetime | None = None,
    until: datetime | None = None,
    truck_id: int | None = None,
) -> list[int]:
    """The runs whose tally is missing or out of date, newest first: all, or those whose
    device times (``started_at``..``ended_at``) reach into ``[since, until)``, of one
    truck if given."""
    params = {"thr": threshold, "since": since, "until": until, "truck": truck_id}
    return list(session.execute(_STALE_SQL, params).scalars())


_LOCK_CLASS = 0x6D746C79  # advisory lock space of the tally ("mtly"), one key per run


def claim(session: Session, run_id: int) -> bool:
    """Take the run for tallying until the transaction ends; False when another process
    (the map worker, a request's refresh) has it: two writers would collide on the keys."""
    return bool(
        session.execute(
            text("SELECT pg_try_advisory_xact_lock(:c, CAST(:r % 2147483647 AS int))"),
            {"c": _LOCK_CLASS, "r": run_id},
        ).scalar_one()
    )


def state_of(session: Session, run_id: int, threshold: float) -> str | None:
    """The run's current state, None for no such run. Read it *before* analysing the run:
    data arriving meanwhile then makes the stored tally stale, never wrongly fresh."""
    return session.execute(_STATE_OF_SQL, {"r": run_id, "thr": threshold}).scalar_one_or_none()


def store(session: Session, run_id: int, state: str, parts: list[Part]) -> None:
    """Replace the run's tally (in the caller's transaction)."""
    session.execute(text("DELETE FROM run_material_hours WHERE run_id = :r"), {"r": run_id})
    if parts:
        session.execute(
            text(
                "INSERT INTO run_material_hours (run_id, hour, route_id, material, truck_id, "
                f"{', '.join(SUMS)}) VALUES (:run_id, :hour, :route_id, :material, :truck_id, "
                f"{', '.join(':' + k for k in SUMS)})"
            ),
            [
                {
                    "run_id": p.run_id,
                    "hour": p.hour,
                    "route_id": p.route_id,
                    "material": p.material,
                    "truck_id": p.truck_id,
                    **p.sums,
                }
                for p in parts
            ],
        )
    session.execute(
        text(
            "INSERT INTO run_material_state (run_id, state) VALUES (:r, :s) "
            "ON CONFLICT (run_id) DO UPDATE SET state = EXCLUDED.state, tallied_at = now()"
        ),
        {"r": run_id, "s": state},
    )


def read(
    session: Session,
    since_hour: datetime,
    until_hour: datetime,
    *,
    truck_id: int | None = None,
    exclude: Iterable[int] = (),
) -> list[Part]:
    """The stored parts of the hours in ``[since_hour, until_hour)`` (one truck's if
    given), leaving out the runs in ``exclude`` (the stale ones)."""
    rows = session.execute(
        text(
            "SELECT run_id, truck_id, hour, route_id, material, "
            f"{', '.join(SUMS)} FROM run_material_hours "
            "WHERE hour >= :a AND hour < :b "
            "AND (CAST(:truck AS int) IS NULL OR truck_id = :truck) "
            "AND NOT (run_id = ANY(:skip))"
        ),
        {"a": since_hour, "b": until_hour, "truck": truck_id, "skip": list(exclude)},
    ).all()
    return [
        Part(
            r.run_id,
            r.truck_id,
            r.hour,
            r.route_id,
            r.material,
            {k: float(getattr(r, k)) for k in SUMS},
        )
        for r in rows
    ]
