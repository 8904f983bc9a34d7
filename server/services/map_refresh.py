"""Keeping the friction-map aggregates up to date, run by run.

Statement triggers on ``observations`` and ``applicator_events`` queue every run that got
rows (``map_refresh_queue``). A refresh takes queued runs one at a time and recomputes
everything derived from that run, so reprocessing is harmless and a late batch simply
queues its run again:

* the run's distance along its track, where its material landed (``domain.landing`` with
  the truck's own values from the trucks table: applicator ``wheel_to_applicator_m``
  behind the wheel, its ``applicator_delay_s``, and for a conventional spinner the
  forward throw while the material falls from ``drop_height_m``; report §3.3), its
  slippery spots and their treatment (``slippery_spots``);
* km driven and km below the threshold per UTC hour (``run_hour_stats``);
* its observations snapped to the road pieces of every route within ``SNAP_TOLERANCE_M``
  (the nearest piece per route, found with a shapely STRtree in a local metric
  projection), aggregated per piece and hour (``road_piece_stats``), and from those the
  map's current state of every piece-hour the run had or has (``piece_state``: all runs
  per piece and hour, per day, and the latest);
* its observations per grid cell of each zoom below the raw zoom and per UTC hour, and
  the days of those cells over all runs (``observation_cells``: the zoomed-out tiles'
  observation grid);
* once the queue is empty, the material tally of every run whose tally is stale: its data,
  its truck, its spread rates, the routes, their segments or publications changed since
  it was tallied (``material.refresh_tally``, ``material_tally``).

The queue row is deleted *before* the run is read, in the same transaction, so an upload
that commits meanwhile queues the run again instead of being lost.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np
import shapely
from numpy.typing import NDArray
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.landing import LandingModel
from domain.vocabulary import ApplicatorKind
from server.services import observation_cells, piece_state
from server.services import slippery_spots as spots_logic
from server.services.alerts import triggers as alert_triggers
from server.services.route_geometry import LocalProjection
from server.services.utc_buckets import floor_utc

log = logging.getLogger(__name__)

SNAP_TOLERANCE_M = 15.0
"""an observation farther than this from every piece of a route is not on that route"""
MAX_STEP_M = 100.0
"""consecutive observations farther apart than this are a gap, not distance driven"""


@dataclass
class RunData:
    truck_id: int
    landing: LandingModel
    """where the truck's material lands: its own L, applicator kind, delay and drop height"""
    t: list[datetime]
    t_s: NDArray[np.float64]
    lon: NDArray[np.float64]
    lat: NDArray[np.float64]
    mu: NDArray[np.float64]
    applicator_on: NDArray[np.bool_]
    events: list[tuple[float, bool]]


def pending_runs(session: Session) -> int:
    return int(session.execute(text("SELECT count(*) FROM map_refresh_queue")).scalar_one())


def queue_runs_near(session: Session, route_id: int) -> None:
    """Queue every run with observations near a route (its pieces changed)."""
    session.execute(
        text(
            "INSERT INTO map_refresh_queue (run_id) "
            "SELECT DISTINCT o.run_id FROM observations o, routes r "
            "WHERE r.id = :rid AND ST_DWithin(o.geom, ST_Force2D(r.geom), :deg) "
            "ON CONFLICT (run_id) DO NOTHING"
        ),
        {"rid": route_id, "deg": SNAP_TOLERANCE_M / 60_000},
    )


def queue_all_runs(session: Session) -> None:
    """Queue every run (e.g. after the μ threshold setting changed)."""
    session.execute(
        text("INSERT INTO map_refresh_queue (run_id) SELECT id FROM runs ON CONFLICT DO NOTHING")
    )


def refresh_pending(
    session: Session, threshold: float, *, budget_s: float | None = None, tally: bool = True
) -> tuple[int, int]:
    """Process queued runs, each in its own transaction, until the queue is empty or
    ``budget_s`` has passed; then, with ``tally``, the stale material tallies in what is
    left of it (a map read that shows no material passes False: its answer must not wait
    for that). Returns (runs processed, runs still queued)."""
    started = time.monotonic()
    done = 0
    while budget_s is None or time.monotonic() - started < budget_s:
        run_id = session.execute(
            text(
                "DELETE FROM map_refresh_queue WHERE run_id = ("
                " SELECT run_id FROM map_refresh_queue ORDER BY queued_at, run_id"
                " LIMIT 1 FOR UPDATE SKIP LOCKED) RETURNING run_id"
            )
        ).scalar_one_or_none()
        if run_id is None:
            session.commit()
            if tally:
                _refresh_material(session, threshold, started, budget_s)
            return done, 0
        try:
            refresh_run(session, run_id, threshold)
            session.commit()
        except Exception:
            # a failing run must not stop the map: log it, put it at the back of the queue
            # (the rollback restored its row) and serve what is there
            session.rollback()
            log.exception("map refresh of run %s failed; it stays queued", run_id)
            session.execute(
                text("UPDATE map_refresh_queue SET queued_at = now() WHERE run_id = :r"),
                {"r": run_id},
            )
            session.commit()
            return done, pending_runs(session)
        done += 1
    return done, pending_runs(session)


def _refresh_material(
    session: Session, threshold: float, started: float, budget_s: float | None
) -> None:
    """With the queue empty, tally the runs whose material tally is stale, in what is left
    of the budget (``material.refresh_tally``)."""
    # imported here: the accounting reads runs through passes, which reads them through us
    from server.services import material

    material.refresh_tally(
        session, threshold, deadline=None if budget_s is None else started + budget_s
    )


def load_run(session: Session, run_id: int) -> RunData | None:
    """A run's observations, applicator events and truck geometry, for the judgements."""
    meta = session.execute(
        text(
            "SELECT r.truck_id, t.wheel_to_applicator_m, t.applicator_kind, "
            "t.applicator_delay_s, t.drop_height_m "
            "FROM runs r JOIN trucks t ON t.id = r.truck_id WHERE r.id = :r"
        ),
        {"r": run_id},
    ).one_or_none()
    if meta is None:
        return None
    rows = session.execute(
        text(
            "SELECT t, ST_X(geom), ST_Y(geom), mu, applicator_on FROM observations "
            "WHERE run_id = :r ORDER BY t"
        ),
        {"r": run_id},
    ).all()
    t0 = rows[0][0] if rows else datetime(2000, 1, 1, tzinfo=UTC)
    events = [
        ((t - t0).total_seconds(), ev == "applicator_on")
        for t, ev in session.execute(
            text("SELECT t, event FROM applicator_events WHERE run_id = :r ORDER BY t, id"),
            {"r": run_id},
        ).all()
    ]
    cols: list[tuple[object, ...]] = list(zip(*rows, strict=True)) if rows else [()] * 5
    times: list[datetime] = list(cols[0])  # type: ignore[arg-type]
    return RunData(
        truck_id=meta[0],
        landing=LandingModel(
            wheel_to_applicator_m=float(meta[1]),
            applicator_kind=ApplicatorKind(meta[2]),
            delay_s=float(meta[3]),
            drop_height_m=float(meta[4]),
        ),
        t=times,
        t_s=np.asarray([(t - t0).total_seconds() for t in times], dtype=float),
        lon=np.asarray(cols[1], dtype=float),
        lat=np.asarray(cols[2], dtype=float),
        mu=np.asarray(cols[3], dtype=float),
        applicator_on=np.asarray(cols[4], dtype=bool),
        events=events,
    )


def run_landing(run: RunData) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Distance travelled at each observation (m) and the stretches of it where the run's
    material landed (from its applicator events, else the per-observation flags)."""
    s = spots_logic.run_distance_m(run.lon, run.lat)
    if run.events:
        on = spots_logic.on_intervals_from_events(run.events, float(run.t_s[-1]))
    else:
        on = spots_logic.on_intervals_from_flags(run.t_s, run.applicator_on)
    landed = spots_logic.landed_intervals_m(
        run.t_s,
        s,
        on,
        wheel_to_applicator_m=run.landing.wheel_to_applicator_m,
        delay_s=run.landing.landing_delay_s,
    )
    return s, landed


def refresh_run(session: Session, run_id: int, threshold: float) -> None:
    """Recompute the run's spots, hourly figures and piece aggregates, the map's current
    state of the piece-hours it had or has, and its observation grid cells (in the
    caller's transaction)."""
    for table in ("slippery_spots", "run_hour_stats"):
        session.execute(text(f"DELETE FROM {table} WHERE run_id = :r"), {"r": run_id})
    touched: list[tuple[int, datetime]] = [
        (int(p), h)
        for p, h in session.execute(
            text("DELETE FROM road_piece_stats WHERE run_id = :r RETURNING piece_id, hour"),
            {"r": run_id},
        ).all()
    ]
    run = load_run(session, run_id)
    if run is not None and run.t_s.size:
        s, landed = run_landing(run)
        stretches = spots_logic.find_stretches(s, run.mu, threshold, max_sample_gap_m=MAX_STEP_M)
        low_by_hour = _store_spots(session, run_id, run, s, stretches, landed, threshold)
        alert_triggers.spots_judged(
            session, run_id, float(s[-1]), run.landing.wheel_to_applicator_m
        )
        _store_hour_stats(session, run_id, run, s, low_by_hour)
        touched += _store_piece_stats(session, run_id, run, spots_logic.treated_mask(s, landed))
    piece_state.update(session, touched)
    observation_cells.update_run(session, run_id)


def _store_spots(
    session: Session,
    run_id: int,
    run: RunData,
    s: NDArray[np.float64],
    stretches: list[spots_logic.Stretch],
    landed: list[tuple[float, float]],
    threshold: float,
) -> dict[datetime, tuple[float, float]]:
    """Insert the run's spots; return (low m, treated low m) by the hour each spot starts."""
    low: dict[datetime, tuple[float, float]] = {}
    rows = []
    for st in stretches:
        cov = spots_logic.coverage(st.start_m, st.end_m, landed)
        inner = [k for k in range(st.i0, st.i1 + 1) if st.start_m < s[k] < st.end_m]
        ss = np.asarray([st.start_m, *s[inner].tolist(), st.end_m])
        lon = np.interp(ss, s, run.lon)
        lat = np.interp(ss, s, run.lat)
        t_a, t_b = np.interp([st.start_m, st.end_m], s, run.t_s)
        t_start = _at(run, float(t_a))
        t_end = _at(run, float(t_b))
        wkt = (
            "LINESTRING("
            + ", ".join(f"{x:.8f} {y:.8f}" for x, y in zip(lon, lat, strict=True))
            + ")"
        )
        rows.append(
            {
                "run": run_id,
                "truck": run.truck_id,
                "t0": t_start,
                "t1": t_end,
                "a": st.start_m,
                "b": st.end_m,
                "len": st.length_m,
                "mu": st.min_mu,
                "thr": threshold,
                "status": cov.status.value,
                "tm": cov.treated_m,
                "um": cov.untreated_m,
                "wkt": wkt,
            }
        )
        h = floor_utc(t_start)
        lm, tm = low.get(h, (0.0, 0.0))
        low[h] = (lm + st.length_m, tm + cov.treated_m)
    if rows:
        session.execute(
            text(
                "INSERT INTO slippery_spots (run_id, truck_id, t_start, t_end, start_m, end_m, "
                "length_m, min_mu, threshold, status, treated_m, untreated_m, geom) VALUES "
                "(:run, :truck, :t0, :t1, :a, :b, :len, :mu, :thr, :status, :tm, :um, "
                "ST_GeomFromText(:wkt, 4326))"
            ),
            rows,
        )
    return low


def _at(run: RunData, t_s: float) -> datetime:
    return run.t[0] + timedelta(seconds=t_s)


def _store_hour_stats(
    session: Session,
    run_id: int,
    run: RunData,
    s: NDArray[np.float64],
    low_by_hour: dict[datetime, tuple[float, float]],
) -> None:
    step = np.diff(s, prepend=s[0])
    step[step > MAX_STEP_M] = 0.0
    dist: dict[datetime, float] = {}
    for t, d in zip(run.t, step.tolist(), strict=True):
        h = floor_utc(t)
        dist[h] = dist.get(h, 0.0) + d
    for h in low_by_hour:
        dist.setdefault(h, 0.0)
    rows = [
        {
            "run": run_id,
            "hour": h,
            "truck": run.truck_id,
            "d": d,
            "low": low_by_hour.get(h, (0.0, 0.0))[0],
            "lt": low_by_hour.get(h, (0.0, 0.0))[1],
        }
        for h, d in sorted(dist.items())
    ]
    session.execute(
        text(
            "INSERT INTO run_hour_stats (run_id, hour, truck_id, distance_m, low_m, low_treated_m) "
            "VALUES (:run, :hour, :truck, :d, :low, :lt)"
        ),
        rows,
    )


_INSERT_STATS = text(
    "INSERT INTO road_piece_stats (piece_id, hour, run_id, truck_id, n, min_mu, first_t, "
    "last_t, last_mu, treated) VALUES (:piece, :hour, :run, :truck, :n, :min_mu, :first_t, "
    ":last_t, :last_mu, :treated)"
)


def snap_to_pieces(
    x_m: NDArray[np.float64],
    y_m: NDArray[np.float64],
    piece_geoms: NDArray[np.object_],
    piece_routes: NDArray[np.int64],
    tolerance_m: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(observation index, piece index) pairs: for each observation and route, the nearest
    piece of that route within ``tolerance_m`` (metric coordinates)."""
    if not len(piece_geoms) or not x_m.size:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    points: NDArray[np.object_] = np.asarray(shapely.points(x_m, y_m), dtype=object)
    tree = shapely.STRtree(piece_geoms)
    obs_i, piece_i = tree.query(points, predicate="dwithin", distance=tolerance_m)
    if not obs_i.size:
        return obs_i, piece_i
    dist = shapely.distance(points[obs_i], piece_geoms[piece_i])
    route = piece_routes[piece_i]
    order = np.lexsort((dist, route, obs_i))
    obs_i, piece_i, route = obs_i[order], piece_i[order], route[order]
    first = np.ones(obs_i.size, dtype=bool)
    first[1:] = (obs_i[1:] != obs_i[:-1]) | (route[1:] != route[:-1])
    return obs_i[first], piece_i[first]


def run_envelope(run: RunData) -> dict[str, float]:
    """The run's lon/lat box widened by twice ``SNAP_TOLERANCE_M``, as the parameters
    ``w, s, e, n`` of an ``ST_MakeEnvelope`` query for what lies near the run."""
    pad = (
        2
        * SNAP_TOLERANCE_M
        / 111_320.0
        / max(math.cos(math.radians(float(np.abs(run.lat).max()))), 0.05)
    )
    return {
        "w": float(run.lon.min()) - pad,
        "s": float(run.lat.min()) - pad,
        "e": float(run.lon.max()) + pad,
        "n": float(run.lat.max()) + pad,
    }


def _run_pieces(
    session: Session, run: RunData, proj: LocalProjection
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.object_]]:
    """Ids, route ids and metric geometries of the pieces near the run."""
    rows = session.execute(
        text(
            "SELECT id, route_id, ST_AsBinary(geom) FROM road_pieces "
            "WHERE geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326)"
        ),
        run_envelope(run),
    ).all()
    ids = np.asarray([r[0] for r in rows], dtype=np.int64)
    routes = np.asarray([r[1] for r in rows], dtype=np.int64)
    geoms = shapely.from_wkb([bytes(r[2]) for r in rows]) if rows else np.zeros(0, object)

    def to_metric(c: NDArray[np.float64]) -> NDArray[np.float64]:
        x, y = proj.forward(c[:, 0], c[:, 1])
        return np.column_stack([x, y])

    return ids, routes, shapely.transform(geoms, to_metric)


def _store_piece_stats(
    session: Session, run_id: int, run: RunData, treated: NDArray[np.bool_]
) -> list[tuple[int, datetime]]:
    """Snap the run's observations to pieces and store per piece and UTC hour: count,
    min μ, first/last time, the last μ, and whether material landed there. Returns the
    (piece, hour) pairs stored."""
    proj = LocalProjection.centred_on(run.lon, run.lat)
    ids, routes, geoms = _run_pieces(session, run, proj)
    x, y = proj.forward(run.lon, run.lat)
    obs_i, piece_i = snap_to_pieces(x, y, geoms, routes, SNAP_TOLERANCE_M)
    if not obs_i.size:
        return []
    epoch0 = run.t[0].timestamp()
    t_abs = epoch0 + run.t_s[obs_i]
    hour = np.floor(t_abs / 3600.0).astype(np.int64)
    piece = ids[piece_i]
    order = np.lexsort((t_abs, hour, piece))  # group by (piece, hour), time order within
    piece, hour, t_abs = piece[order], hour[order], t_abs[order]
    mu, tr = run.mu[obs_i][order], treated[obs_i][order]
    start = np.flatnonzero(np.r_[True, (piece[1:] != piece[:-1]) | (hour[1:] != hour[:-1])])
    end = np.r_[start[1:], piece.size] - 1
    n = end - start + 1
    rows = [
        {
            "piece": int(piece[a]),
            "hour": datetime.fromtimestamp(int(hour[a]) * 3600, UTC),
            "run": run_id,
            "truck": run.truck_id,
            "n": int(k),
            "min_mu": float(v),
            "first_t": datetime.fromtimestamp(float(t_abs[a]), UTC),
            "last_t": datetime.fromtimestamp(float(t_abs[b]), UTC),
            "last_mu": float(mu[b]),
            "treated": bool(w),
        }
        for a, b, k, v, w in zip(
            start,
            end,
            n,
            np.minimum.reduceat(mu, start),
            np.maximum.reduceat(tr.astype(np.int8), start),
            strict=True,
        )
    ]
    session.execute(_INSERT_STATS, rows)
    return [
        (int(p), datetime.fromtimestamp(int(h) * 3600, UTC))
        for p, h in zip(piece[start], hour[start], strict=True)
    ]
