"""Material accounting: how much material each truck laid, where, and what the closed loop
saved against spreading all the time.

For every run in the window (``passes.run_pass``) the run's distance is cut at every
observation and at every edge of the stretches below: where material landed (the landing
model, report §3.3), where the wheel read μ below the threshold, and where the run was on
an enabled treatment segment. Each small piece then has one truck, one route (or none),
one time (when the wheel was there: the piece counts for the window when that time is in
``[since, until)``), one rate, and one class:

* ``low_mu``: μ < threshold (as the same pass's wheel read it), segment or not;
* ``segment``: μ ≥ threshold on a default-treatment segment (report §3.6);
* ``waste``: μ ≥ threshold outside every segment.

The classes do not overlap, so ``on_low_mu_kg + on_segments_kg + waste_kg =
material_kg``. The rate of a piece is the one the spreader controller reported with the
nearest observation, else the truck's rate set by an admin in force at that time
(``truck_spread_rates``), else unknown (its length is counted in ``unrated_lane_km``
and no mass is made up for it). Material on a piece is ``rate × lanes × length``; the
always-on counterfactual is the same passes with the applicator on wherever they drove
(``rate × lanes × distance driven``), and ``saved_kg`` is the difference. Distance between
observations more than ``MAX_STEP_M`` apart is a data gap: neither driven nor treated.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import select, text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from domain.units import UnitSystem, display_units
from server.errors import ConflictError, FieldProblem, InvalidInputError, NotFoundError
from server.models import Truck
from server.models.material import TruckSpreadRate
from server.schemas.material import SpreadRateIn, SpreadRateOut
from server.services import exports, material_tally, passes
from server.services.friction_map import Window
from server.services.utc_buckets import HOUR, ceil_utc, floor_utc

UNSPECIFIED = "unspecified"
"""material name of passes with neither a set rate nor a truck material"""
MAX_RUNS = 500

log = logging.getLogger(__name__)


# ---- spread rates ------------------------------------------------------------------------


def _rate_out(r: TruckSpreadRate) -> SpreadRateOut:
    return SpreadRateOut(
        id=r.id,
        truck_id=r.truck_id,
        material=r.material,
        kg_per_lane_km=r.kg_per_lane_km,
        lanes=r.lanes,
        valid_from=r.valid_from,
        set_by=r.set_by,
        set_at=r.set_at,
    )


def _truck(session: Session, truck_id: int) -> Truck:
    truck = session.get(Truck, truck_id)
    if truck is None:
        raise NotFoundError(f"no truck {truck_id}")
    return truck


def set_rate(
    session: Session, truck_id: int, data: SpreadRateIn, by: str, now: datetime
) -> SpreadRateOut:
    """A new rate for the truck from ``valid_from`` (default now) until its next one."""
    _truck(session, truck_id)
    row = TruckSpreadRate(
        truck_id=truck_id,
        material=data.material,
        kg_per_lane_km=data.kg_per_lane_km,
        lanes=data.lanes,
        valid_from=data.valid_from or now,
        set_by=by[:64],
    )
    session.add(row)
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise ConflictError(
            f"truck {truck_id} already has a rate from {row.valid_from.isoformat()}"
        ) from None
    return _rate_out(row)


def list_rates(session: Session, truck_id: int) -> list[SpreadRateOut]:
    _truck(session, truck_id)
    rows = session.scalars(
        select(TruckSpreadRate)
        .where(TruckSpreadRate.truck_id == truck_id)
        .order_by(TruckSpreadRate.valid_from)
    )
    return [_rate_out(r) for r in rows]


@dataclass(frozen=True)
class _RateTable:
    """A truck's rates in time order, looked up by time."""

    starts: np.ndarray
    rows: list[Any]

    def at(self, epoch_s: np.ndarray) -> np.ndarray:
        """Index of the rate in force at each time, -1 before the first."""
        return np.searchsorted(self.starts, epoch_s, side="right") - 1


def _rate_tables(session: Session, truck_ids: list[int]) -> dict[int, _RateTable]:
    rows = session.execute(
        text(
            "SELECT truck_id, material, kg_per_lane_km, lanes, valid_from FROM truck_spread_rates "
            "WHERE truck_id = ANY(:ids) ORDER BY truck_id, valid_from"
        ),
        {"ids": truck_ids},
    ).all()
    by: dict[int, list[Any]] = defaultdict(list)
    for r in rows:
        by[r.truck_id].append(r)
    return {
        t: _RateTable(np.asarray([r.valid_from.timestamp() for r in rs]), rs)
        for t, rs in by.items()
    }


# ---- accounting ----------------------------------------------------------------------------

_LENGTHS = material_tally.SUMS[:6]
_MASSES = material_tally.SUMS[6:]
_SUMS = material_tally.SUMS


@dataclass
class _Tally:
    runs: set[int]
    sums: dict[str, float]

    @classmethod
    def new(cls) -> _Tally:
        return cls(set(), dict.fromkeys(_SUMS, 0.0))

    def add(self, other: _Tally) -> None:
        self.runs |= other.runs
        for k in _SUMS:
            self.sums[k] += other.sums[k]

    def add_part(self, part: material_tally.Part) -> None:
        self.runs.add(part.run_id)
        for k in _SUMS:
            self.sums[k] += part.sums[k]

    def figures(self) -> dict[str, Any]:
        f = self.sums
        saved = f["always_on_kg"] - f["material_kg"]
        out: dict[str, Any] = {"passes": len(self.runs)}
        for k in _SUMS:
            out[k] = round(f[k], 3 if k.endswith("_kg") else 5)
        out["saved_kg"] = round(saved, 3)
        out["saved_share"] = round(saved / f["always_on_kg"], 4) if f["always_on_kg"] > 0 else None
        low = f["low_mu_lane_km"]
        out["low_mu_treated_share"] = round(f["low_mu_treated_lane_km"] / low, 4) if low else None
        return out


Key = tuple[int, int, str]
"""(truck id, route id or -1, material)"""


def _tally_run(
    rp: passes.RunPass, window: Window, rates: _RateTable | None
) -> list[material_tally.Part]:
    """Cut the run into pieces at every edge (and every whole UTC hour) and add each piece
    to the sums of its hour, route and material; see the module docstring."""
    s, run = rp.s, rp.run
    t0 = run.t[0]
    first = floor_utc(t0)
    hour_s = [(first - t0).total_seconds()]
    while hour_s[-1] <= run.t_s[-1]:
        hour_s.append(hour_s[-1] + 3600.0)
    seg = [(c.s_start, c.s_end) for c in rp.crossings]
    w0, w1 = ((w - t0).total_seconds() for w in (window.since, window.until))
    cut_t = [x for x in (w0, w1, *hour_s) if run.t_s[0] < x < run.t_s[-1]]
    edges = [
        s,
        np.interp(cut_t, run.t_s, s),
        *(np.asarray(iv, dtype=float).ravel() for iv in (rp.landed, rp.low_intervals, seg) if iv),
    ]
    b = np.unique(np.clip(np.concatenate(edges), s[0], s[-1]))
    if b.size < 2:
        return []
    mid, length = (b[1:] + b[:-1]) / 2, np.diff(b)
    t_mid = rp.time_at(mid)
    keep = (t_mid >= w0) & (t_mid < w1) & passes.inside(mid, rp.driven())
    if not keep.any():
        return []
    mid, length, t_mid = mid[keep], length[keep], t_mid[keep]
    landed = passes.inside(mid, rp.landed)
    low = passes.inside(mid, rp.low_intervals)
    on_seg = passes.inside(mid, seg)
    near = np.clip(np.searchsorted(s, mid), 1, s.size - 1)
    near -= (mid - s[near - 1]) < (s[near] - mid)  # index of the nearest observation
    route = rp.route_of_obs[near]
    hour = np.searchsorted(np.asarray(hour_s), t_mid, side="right") - 1
    rate = rp.reported_rate[near] if rp.reported_rate.size else np.full(mid.size, np.nan)
    lanes = np.ones(mid.size)
    material = np.full(mid.size, -1, dtype=np.int64)
    if rates is not None:
        k = rates.at(t0.timestamp() + t_mid)
        has = k >= 0
        set_rate = np.asarray([r.kg_per_lane_km for r in rates.rows])[np.clip(k, 0, None)]
        rate = np.where(np.isnan(rate) & has, set_rate, rate)
        lanes = np.where(has, np.asarray([r.lanes for r in rates.rows])[np.clip(k, 0, None)], 1.0)
        material = np.where(has, k, -1)
    out: dict[tuple[int, int, str], dict[str, float]] = {}
    for key in sorted(set(zip(hour.tolist(), route.tolist(), material.tolist(), strict=True))):
        sel = (hour == key[0]) & (route == key[1]) & (material == key[2])
        name = UNSPECIFIED if key[2] < 0 or rates is None else rates.rows[key[2]].material
        sums = out.setdefault((key[0], key[1], name), dict.fromkeys(_SUMS, 0.0))
        _accumulate(sums, length[sel], lanes[sel], rate[sel], landed[sel], low[sel], on_seg[sel])
    return [
        material_tally.Part(rp.run_id, run.truck_id, first + h * HOUR, r, name, sums)
        for (h, r, name), sums in out.items()
    ]


def _accumulate(
    f: dict[str, float],
    length_m: np.ndarray,
    lanes: np.ndarray,
    rate: np.ndarray,
    landed: np.ndarray,
    low: np.ndarray,
    on_seg: np.ndarray,
) -> None:
    lane_km = length_m * lanes / 1000.0
    rated = ~np.isnan(rate)
    kg = np.where(rated, lane_km * np.nan_to_num(rate), 0.0)
    f["km_driven"] += float(length_m.sum()) / 1000.0
    f["lane_km_driven"] += float(lane_km.sum())
    f["lane_km_treated"] += float(lane_km[landed].sum())
    f["low_mu_lane_km"] += float(lane_km[low].sum())
    f["low_mu_treated_lane_km"] += float(lane_km[low & landed].sum())
    f["unrated_lane_km"] += float(lane_km[landed & ~rated].sum())
    f["material_kg"] += float(kg[landed].sum())
    f["on_low_mu_kg"] += float(kg[landed & low].sum())
    f["on_segments_kg"] += float(kg[landed & ~low & on_seg].sum())
    f["waste_kg"] += float(kg[landed & ~low & ~on_seg].sum())
    f["always_on_kg"] += float(kg.sum())


def _analysed(
    session: Session, run_id: int, window: Window, threshold: float
) -> list[material_tally.Part]:
    """The run's parts in the window, from analysing the run (``passes.run_pass``)."""
    rp = passes.run_pass(session, run_id, threshold)
    if rp is None:
        return []
    return _tally_run(rp, window, _rate_tables(session, [rp.run.truck_id]).get(rp.run.truck_id))


def tally_run(session: Session, run_id: int, threshold: float) -> bool:
    """Store the run's tally over all its hours, with the state it was computed from (in
    the caller's transaction). False when another process is tallying the run."""
    if not material_tally.claim(session, run_id):
        return False
    state = material_tally.state_of(session, run_id, threshold)
    if state is None:
        return True
    rp = passes.run_pass(session, run_id, threshold)
    parts: list[material_tally.Part] = []
    if rp is not None:
        whole = Window(floor_utc(rp.run.t[0]), floor_utc(rp.run.t[-1]) + HOUR)
        rates = _rate_tables(session, [rp.run.truck_id]).get(rp.run.truck_id)
        parts = _tally_run(rp, whole, rates)
    material_tally.store(session, run_id, state, parts)
    return True


def refresh_tally(session: Session, threshold: float, *, deadline: float | None = None) -> int:
    """Tally the stale runs (newest first), each in its own transaction, until none is
    left or ``time.monotonic()`` passes ``deadline``. Returns the runs tallied."""
    done = 0
    for run_id in material_tally.stale(session, threshold):
        if deadline is not None and time.monotonic() >= deadline:
            break
        try:
            tallied = tally_run(session, run_id, threshold)
            session.commit()
        except Exception:
            # it stays stale: the report analyses it per read, as before the tally
            session.rollback()
            log.exception("material tally of run %s failed; it stays stale", run_id)
            break
        done += tallied
    session.commit()
    return done


def _parts(
    session: Session, window: Window, threshold: float, truck_id: int | None
) -> list[material_tally.Part]:
    """The window's parts, in a fixed order: the stored tally for the whole hours of the
    window, and for runs whose tally is stale and for the window's partial first and last
    hours, the runs analysed (the same sums either way)."""
    since, until = window.since, window.until
    stale = set(
        material_tally.stale(session, threshold, since=since, until=until, truck_id=truck_id)
    )
    a, b = ceil_utc(since), floor_utc(until)
    stored = material_tally.read(
        session, floor_utc(since), ceil_utc(until), truck_id=truck_id, exclude=stale
    )
    if a > b:  # since and until in the same hour, neither on it
        edges = [(Window(since, until), floor_utc(since))]
    else:
        edges = [(Window(since, a), floor_utc(since))] if since < a else []
        edges += [(Window(b, until), b)] if b < until else []
    parts = [p for p in stored if a <= p.hour < b]
    counted = stale | {p.run_id for p in stored}
    if len(counted) > MAX_RUNS:
        raise InvalidInputError(
            f"the window holds more than {MAX_RUNS} runs; at most {MAX_RUNS} are reported at "
            "once: give a shorter window (since, until) or one truck (truck_id)",
            [FieldProblem(field="since", message="window too large", type="too_many_runs")],
        )
    for run_id in sorted(stale):
        parts += _analysed(session, run_id, window, threshold)
    for edge, hour in edges:
        for run_id in sorted({p.run_id for p in stored if p.hour == hour}):
            parts += _analysed(session, run_id, edge, threshold)
    parts.sort(key=lambda p: p.order)
    return parts


def material_report(
    session: Session,
    window: Window,
    threshold: float,
    *,
    truck_id: int | None = None,
    route_id: int | None = None,
) -> dict[str, Any]:
    """The window's material figures per truck, route and material, and their total."""
    tallies: dict[Key, _Tally] = defaultdict(_Tally.new)
    for part in _parts(session, window, threshold, truck_id):
        if route_id is None or part.route_id == route_id:
            tallies[(part.truck_id, part.route_id, part.material)].add_part(part)
    names: dict[int, str] = {
        r.id: r.name for r in session.execute(text("SELECT id, name FROM trucks"))
    }
    route_ids = sorted({k[1] for k in tallies if k[1] != material_tally.NO_ROUTE})
    route_names: dict[int, str] = {
        r.id: r.name
        for r in session.execute(
            text("SELECT id, name FROM routes WHERE id = ANY(:ids)"), {"ids": route_ids}
        )
    }
    rows = [
        {
            "truck_id": k[0],
            "truck": names.get(k[0]),
            "route_id": None if k[1] < 0 else k[1],
            "route": None if k[1] < 0 else route_names.get(k[1]),
            "material": k[2],
            **t.figures(),
        }
        for k, t in sorted(tallies.items(), key=lambda kv: (names.get(kv[0][0], ""), kv[0][1:]))
    ]
    total = _Tally.new()
    trucks: dict[int, _Tally] = defaultdict(_Tally.new)
    for k, t in tallies.items():
        total.add(t)
        trucks[k[0]].add(t)
    return {
        **window.members(),
        "mu_threshold": threshold,
        "truck_id": truck_id,
        "route_id": route_id,
        "rows": rows,
        "trucks": [
            {"truck_id": k, "truck": names.get(k), **t.figures()}
            for k, t in sorted(trucks.items(), key=lambda kv: names.get(kv[0], ""))
        ],
        "total": total.figures(),
    }


def by_truck(report: dict[str, Any]) -> dict[int, dict[str, Any]]:
    """The report's per-truck figures by truck id (without the id and name)."""
    return {
        t["truck_id"]: {k: v for k, v in t.items() if k not in ("truck_id", "truck")}
        for t in report["trucks"]
    }


def nothing_laid() -> dict[str, Any]:
    return _Tally.new().figures()


# ---- CSV ----------------------------------------------------------------------------------

_CSV_LENGTHS = _LENGTHS
_CSV_MASSES = (*_MASSES, "saved_kg")


def material_csv(report: dict[str, Any], units: UnitSystem) -> str:
    """The report's rows as CSV in the page's units (lb and lane-miles by default): the
    unit is in each column's name."""
    du = display_units(units)
    long_u, mass_u = du["long"]["unit"], du["mass"]["unit"]
    km_per_long, kg_per_mass = du["long"]["m_per"] / 1000.0, du["mass"]["kg_per"]

    def name(k: str) -> str:
        if k in _CSV_LENGTHS:
            return k.replace("km", long_u)
        return k.replace("_kg", f"_{mass_u}")

    columns = ["since", "until", "truck_id", "truck", "route_id", "route", "material", "passes"]
    columns += [name(k) for k in (*_CSV_LENGTHS, *_CSV_MASSES)]
    columns += ["saved_share", "low_mu_treated_share"]
    out = []
    for r in report["rows"]:
        row = {k: r.get(k) for k in columns}
        row.update(since=report["since"], until=report["until"])
        for k in _CSV_LENGTHS:
            row[name(k)] = round(r[k] / km_per_long, 3)
        for k in _CSV_MASSES:
            row[name(k)] = round(r[k] / kg_per_mass, 2)
        row.update(saved_share=r["saved_share"], low_mu_treated_share=r["low_mu_treated_share"])
        out.append(row)
    return exports.csv_text(out, columns)


def csv_filename(window: Window) -> str:
    return f"material-{window.since:%Y%m%dT%H%M}Z-{window.until:%Y%m%dT%H%M}Z.csv"


MAX_WINDOW = timedelta(days=31)
"""the longest window one material or shift report reads (runs are read whole)"""


def check_window(window: Window) -> None:
    if window.until - window.since > MAX_WINDOW:
        raise InvalidInputError(
            f"the window {window.since.isoformat()} to {window.until.isoformat()} is longer "
            f"than {MAX_WINDOW.days} days",
            [FieldProblem(field="since", message="window too long", type="value_error")],
        )
