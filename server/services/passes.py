"""One run seen against the road: where it drove, on which route, over which treatment
segments, where μ was low and where its material landed (the landing model of
``map_refresh.run_landing``, report §3.3). Material accounting and the shift report both
read runs through here.

Everything is in the run's own distance ``s`` (metres along the wheel's path). An
observation is *on* every route within ``SNAP_TOLERANCE_M`` of it (``on_route``: road that
two routes share is on both) and is attributed to the nearest of them (``route_of_obs``,
ties: the lower route id; what material accounting splits by, so no metre counts twice).
A treatment segment of a route is the stretch of the run on that route whose position
along it lies between the segment's ends (interpolated between observations, so a
segment's edges are exact for a straight drive): a pass over a shared stretch crosses the
segments of every route there. Segments are the route's last *published* version (what the trucks
had); a route never published uses its working copy's enabled segments.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.errors import FieldProblem, InvalidInputError
from server.services import map_refresh
from server.services import slippery_spots as spots_logic
from server.services.map_refresh import MAX_STEP_M, SNAP_TOLERANCE_M, RunData
from server.services.route_geometry import LocalProjection
from server.services.route_publish import latest_of

Intervals = list[tuple[float, float]]


@dataclass(frozen=True)
class SegmentRef:
    id: int
    kind: str
    start_m: float
    """along the route (the route's own metric)"""
    end_m: float
    a_local: float
    """the segment's ends located on the route line in the run's local projection"""
    b_local: float


@dataclass(frozen=True)
class RouteRef:
    id: int
    name: str
    segments: tuple[SegmentRef, ...]


@dataclass(frozen=True)
class Crossing:
    """One pass of a run over a treatment segment: ``s_start``..``s_end`` along the run."""

    segment: SegmentRef
    route_id: int
    s_start: float
    s_end: float


@dataclass
class RunPass:
    """A run with its distance, landing, low-μ stretches, routes and segment crossings."""

    run_id: int
    run: RunData
    s: NDArray[np.float64]
    landed: Intervals
    low: list[spots_logic.Stretch]
    route_of_obs: NDArray[np.int64]
    """route id per observation (the nearest route), -1 when on no route"""
    routes: dict[int, RouteRef]
    crossings: list[Crossing] = field(default_factory=list)
    reported_rate: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    """the controller's spread rate per observation, kg per lane-km (NaN: not reported)"""
    on_route: dict[int, NDArray[np.bool_]] = field(default_factory=dict)
    """per route near the run: whether each observation is within ``SNAP_TOLERANCE_M`` of it"""

    def time_at(self, s_m: float | NDArray[np.float64]) -> Any:
        """Seconds since the run's first observation when the wheel was at ``s_m``."""
        return np.interp(s_m, self.s, self.run.t_s)

    @property
    def low_intervals(self) -> Intervals:
        return [(x.start_m, x.end_m) for x in self.low]

    def driven(self) -> Intervals:
        """Steps between observations that count as distance driven (not a data gap)."""
        step = np.diff(self.s)
        ok = (step > 0) & (step <= MAX_STEP_M)
        return [(float(self.s[k]), float(self.s[k + 1])) for k in np.flatnonzero(ok)]


def merged(intervals: Intervals) -> Intervals:
    out: Intervals = []
    for a, b in sorted(intervals):
        if b <= a:
            continue
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def inside(x: NDArray[np.float64], intervals: Intervals) -> NDArray[np.bool_]:
    """For each ``x``, whether it lies in one of ``intervals`` (half-open)."""
    iv = merged(intervals)
    if not iv or not x.size:
        return np.zeros(x.shape, dtype=bool)
    starts = np.asarray([a for a, _ in iv])
    ends = np.asarray([b for _, b in iv])
    k = np.searchsorted(starts, x, side="right") - 1
    return (k >= 0) & (x < ends[np.clip(k, 0, None)])


def _segments_of(session: Session, route_ids: list[int]) -> dict[int, list[dict[str, Any]]]:
    """Enabled segments per route: the last publication's, else the working copy's."""
    published = latest_of(session, route_ids)
    out: dict[int, list[dict[str, Any]]] = {
        rid: [s for s in pub.content.get("segments", []) if s.get("enabled")]
        for rid, pub in published.items()
    }
    missing = [r for r in route_ids if r not in out]
    if missing:
        rows = session.execute(
            text(
                "SELECT route_id, id, kind, start_m, end_m, "
                "(ST_AsGeoJSON(geom, 8)::jsonb) -> 'coordinates' AS coordinates "
                "FROM treatment_segments WHERE enabled AND route_id = ANY(:ids) "
                "ORDER BY start_m, id"
            ),
            {"ids": missing},
        ).all()
        for rid in missing:
            out[rid] = []
        for r in rows:
            out[r.route_id].append(dict(r._mapping))
    return out


def _routes_near(
    session: Session, run: RunData, proj: LocalProjection
) -> list[tuple[RouteRef, shapely.LineString]]:
    rows = session.execute(
        text(
            "SELECT id, name, ST_AsBinary(ST_Force2D(geom)) AS wkb FROM routes "
            "WHERE geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326) ORDER BY id"
        ),
        map_refresh.run_envelope(run),
    ).all()
    segments = _segments_of(session, [r.id for r in rows])
    out = []
    for r in rows:
        line = _local_line(shapely.from_wkb(bytes(r.wkb)).coords, proj)
        refs = []
        for sg in segments[r.id]:
            coords = sg.get("coordinates") or []
            if len(coords) < 1 or sg.get("start_m") is None or sg.get("end_m") is None:
                continue
            ends = [coords[0], coords[-1]]
            x, y = proj.forward([c[0] for c in ends], [c[1] for c in ends])
            a, b = sorted(np.asarray(shapely.line_locate_point(line, shapely.points(x, y))))
            sg_m = (float(sg["start_m"]), float(sg["end_m"]))
            refs.append(SegmentRef(int(sg["id"]), str(sg["kind"]), *sg_m, float(a), float(b)))
        out.append((RouteRef(int(r.id), str(r.name), tuple(refs)), line))
    return out


def _local_line(coords: Any, proj: LocalProjection) -> shapely.LineString:
    cs = list(coords)
    x, y = proj.forward([c[0] for c in cs], [c[1] for c in cs])
    return shapely.LineString(np.column_stack([x, y]))


def _crossings(
    s: NDArray[np.float64], along: NDArray[np.float64], on: NDArray[np.bool_], a: float, b: float
) -> Intervals:
    """Stretches of the run (in ``s``) whose position ``along`` the route is in [a, b],
    the edges interpolated between the observations either side."""
    within = on & (along >= a) & (along <= b)
    edges = np.diff(np.concatenate([[0], within.astype(np.int8), [0]]))
    out: Intervals = []

    def edge(i: int, j: int) -> float:
        """The crossing of a or b between observation i (inside) and j (outside)."""
        if not (0 <= j < s.size and on[j] and abs(s[j] - s[i]) <= MAX_STEP_M):
            return float(s[i])
        bound = a if along[j] < a else b
        d = along[j] - along[i]
        f = 0.0 if d == 0 else (bound - along[i]) / d
        return float(s[i] + min(max(f, 0.0), 1.0) * (s[j] - s[i]))

    for i, j in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        start, end = edge(int(i), int(i) - 1), edge(int(j) - 1, int(j))
        if end > start:
            out.append((start, end))
    return out


def reported_rates(session: Session, run_id: int) -> NDArray[np.float64]:
    """The controller's spread rate per observation in time order (NaN where none)."""
    rows = session.execute(
        text("SELECT spread_rate_kg_per_lane_km FROM observations WHERE run_id = :r ORDER BY t"),
        {"r": run_id},
    ).scalars()
    return np.asarray([np.nan if v is None else v for v in rows], dtype=float)


CACHE_RUNS = 16
"""runs kept analysed in memory (a finished run of a shift is read again at every refresh
of the supervisor's page; a run still receiving data changes its key with each batch)"""
_cache: OrderedDict[tuple[Any, ...], RunPass | None] = OrderedDict()
_cache_lock = threading.Lock()

RUN_STATE = (
    "concat_ws('|', r.observation_count, r.event_count, r.last_received_at, "
    "t.wheel_to_applicator_m, t.applicator_kind, t.applicator_delay_s, t.drop_height_m, "
    "g.routes, g.segments, g.publications)"
)
"""everything a run's analysis depends on, as one text: its data, its truck's geometry,
the routes, their segments and publications (over ``RUN_STATE_FROM``)"""
RUN_STATE_FROM = (
    "runs r JOIN trucks t ON t.id = r.truck_id CROSS JOIN (SELECT "
    "(SELECT count(*) || ' ' || coalesce(max(updated_at)::text, '') FROM routes) AS routes, "
    "(SELECT count(*) || ' ' || coalesce(max(updated_at)::text, '') FROM treatment_segments)"
    " AS segments, "
    "(SELECT count(*) || ' ' || coalesce(max(published_at)::text, '') FROM route_publications)"
    " AS publications) g"
)
_STATE_SQL = text(
    "SELECT (SELECT oid FROM pg_database WHERE datname = current_database()), "
    f"{RUN_STATE} FROM {RUN_STATE_FROM} WHERE r.id = :r"
)


def run_pass(session: Session, run_id: int, threshold: float) -> RunPass | None:
    """The run against the road, or None when it has fewer than two observations.

    Kept for the next read while nothing it depends on changed (``_STATE_SQL``)."""
    state = session.execute(_STATE_SQL, {"r": run_id}).one_or_none()
    if state is None:
        return None
    key = (run_id, threshold, *state)
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    result = _analyse(session, run_id, threshold)
    with _cache_lock:
        _cache[key] = result
        while len(_cache) > CACHE_RUNS:
            _cache.popitem(last=False)
    return result


def _snap(
    points: NDArray[np.object_], near: list[tuple[RouteRef, shapely.LineString]]
) -> tuple[NDArray[np.int64], dict[int, NDArray[np.bool_]], dict[int, NDArray[np.float64]]]:
    """The route of each point (the nearest within ``SNAP_TOLERANCE_M``, ties: the lower
    route id; -1 for none), per route whether each point is within ``SNAP_TOLERANCE_M`` of
    it, and per route each such point's position along it (NaN elsewhere).

    Only the points near a route are measured against it: a tree of the routes' single
    segments finds them (a point on no route costs nothing but the tree query)."""
    n = len(points)
    route_of = np.full(n, -1, dtype=np.int64)
    best = np.full(n, np.inf)
    pieces: list[NDArray[np.object_]] = []
    owner: list[int] = []
    for k, (_, line) in enumerate(near):
        xy = shapely.get_coordinates(line)
        pieces.append(np.asarray(shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))))
        owner += [k] * (len(xy) - 1)
    if owner and n:
        obs_i, piece_i = shapely.STRtree(np.concatenate(pieces)).query(
            points, predicate="dwithin", distance=SNAP_TOLERANCE_M
        )
        route_k = np.asarray(owner, dtype=np.int64)[piece_i]
    else:
        obs_i, route_k = np.zeros(0, np.intp), np.zeros(0, np.int64)
    on_route: dict[int, NDArray[np.bool_]] = {}
    along_by: dict[int, NDArray[np.float64]] = {}
    for k, (ref, line) in enumerate(near):  # in route id order: ties go to the lower id
        cand = np.unique(obs_i[route_k == k])
        dist = np.asarray(shapely.distance(points[cand], line), dtype=float)
        on = cand[dist <= SNAP_TOLERANCE_M]
        closer = (dist <= SNAP_TOLERANCE_M) & (dist < best[cand])
        route_of[cand[closer]], best[cand[closer]] = ref.id, dist[closer]
        on_route[ref.id] = np.zeros(n, dtype=bool)
        on_route[ref.id][on] = True
        along_by[ref.id] = np.full(n, np.nan)
        along_by[ref.id][on] = np.asarray(shapely.line_locate_point(line, points[on]), dtype=float)
    return route_of, on_route, along_by


def _analyse(session: Session, run_id: int, threshold: float) -> RunPass | None:
    run = map_refresh.load_run(session, run_id)
    if run is None or run.t_s.size < 2:
        return None
    s, landed = map_refresh.run_landing(run)
    low = spots_logic.find_stretches(s, run.mu, threshold, max_sample_gap_m=MAX_STEP_M)
    proj = LocalProjection.centred_on(run.lon, run.lat)
    x, y = proj.forward(run.lon, run.lat)
    points: NDArray[np.object_] = np.asarray(shapely.points(x, y), dtype=object)
    near = _routes_near(session, run, proj)
    route_of, on_route, along_by = _snap(points, near)
    crossings = [
        Crossing(sg, ref.id, a, b)
        for ref, _ in near
        for sg in ref.segments
        for a, b in _crossings(s, along_by[ref.id], on_route[ref.id], sg.a_local, sg.b_local)
    ]
    rates = reported_rates(session, run_id)
    if rates.size != s.size:  # rows arrived between the two reads: no reported rates this time
        rates = np.full(s.size, np.nan)
    return RunPass(
        run_id=run_id,
        run=run,
        s=s,
        landed=[(max(a, 0.0), min(b, float(s[-1]))) for a, b in landed if b > 0],
        low=low,
        route_of_obs=route_of,
        routes={ref.id: ref for ref, _ in near},
        crossings=crossings,
        reported_rate=rates,
        on_route=on_route,
    )


def runs_in(
    session: Session,
    since: Any,
    until: Any,
    truck_id: int | None = None,
    limit: int = 500,
) -> list[int]:
    """Runs with observations in the window (optionally one truck's), oldest first; a
    window with more than ``limit`` is refused (a 422 naming ``since``), never cut short
    without saying so."""
    run_ids = list(
        session.execute(
            text(
                "SELECT o.run_id FROM observations o JOIN runs r ON r.id = o.run_id "
                "WHERE o.t >= :since AND o.t < :until "
                "AND (CAST(:truck AS int) IS NULL OR r.truck_id = :truck) "
                "GROUP BY o.run_id ORDER BY min(o.t), o.run_id LIMIT :lim"
            ),
            {"since": since, "until": until, "truck": truck_id, "lim": limit + 1},
        ).scalars()
    )
    if len(run_ids) > limit:
        raise InvalidInputError(
            f"the window holds more than {limit} runs; at most {limit} are reported at once: "
            "give a shorter window (since, until) or one truck (truck_id)",
            [FieldProblem(field="since", message="window too large", type="too_many_runs")],
        )
    return run_ids
