"""Proof of treatment: a shift's report per route and truck (JSON, CSV and printable HTML).

For the window (the shift) and each route: every pass over each enabled treatment segment
(when the truck entered it, how much of it the truck's material covered, by the landing
model of report §3.3), and every low-μ stretch (slippery spot) found: by which truck and
when, how much of it that pass treated, when material first landed on it and how long
after the detection, and for a stretch left untreated whether a later pass in the window
treated it (a fully treated pass over the same place, or material landing on ≥ 90 % of it:
``spot_places``). What this proves and what not: docs/maps.md.

Road that two routes share (an arterial both use, a route that is part of another) is in
the report of each: a pass over it counts under every route it is on (``passes.on_route``),
so each route's report covers all of its own road. The ``trucks`` block is fleet-wide and
counts each thing once: a low-μ stretch by its spot, a pass over segment road by the
stretch of the run (the segments of two routes over the same road are one pass).

Material lands at road position p when the wheel is at p + L (L = wheel to applicator):
whatever the applicator's delay, the material commanded at t lands at time t + delay where
the wheel then is L ahead. So "treated at" is the time the wheel passed p + L, with p the
first landed metre of the stretch.
"""

from __future__ import annotations

from collections import defaultdict
from datetime import UTC, datetime, timedelta
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from jinja2 import Environment, FileSystemLoader, select_autoescape
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.units import UnitSystem, display_units
from domain.vocabulary import TreatmentStatus
from server.services import exports, passes, spot_places
from server.services import slippery_spots as spots_logic
from server.services.friction_map import Window

MAX_RUNS = 500
OFF_ROUTE = -1


def _first_landed(a: float, b: float, landed: passes.Intervals) -> float | None:
    """The first road position in ``a``..``b`` where material landed."""
    hits = [max(x, a) for x, y in landed if y > a and x < b]
    return min(hits) if hits else None


def _at(rp: passes.RunPass, s_m: float) -> datetime:
    return rp.run.t[0] + timedelta(seconds=float(rp.time_at(s_m)))


def _treated_at(rp: passes.RunPass, a: float, b: float) -> datetime | None:
    p = _first_landed(a, b, rp.landed)
    if p is None:
        return None
    return _at(rp, p + rp.run.landing.wheel_to_applicator_m)


def _segment_passes(
    rp: passes.RunPass, window: Window, names: dict[int, str]
) -> list[tuple[int, dict[str, Any], dict[str, Any]]]:
    out = []
    for c in rp.crossings:
        entered = _at(rp, c.s_start)
        if not window.since <= entered < window.until:
            continue
        cov = spots_logic.coverage(c.s_start, c.s_end, rp.landed)
        seg = {
            "segment_id": c.segment.id,
            "kind": c.segment.kind,
            "start_m": round(c.segment.start_m, 1),
            "end_m": round(c.segment.end_m, 1),
        }
        treated_at = _treated_at(rp, c.s_start, c.s_end)
        out.append(
            (
                c.route_id,
                seg,
                {
                    "run_id": rp.run_id,
                    "truck_id": rp.run.truck_id,
                    "truck": names.get(rp.run.truck_id),
                    "entered_at": entered,
                    "left_at": _at(rp, c.s_end),
                    "length_m": round(c.s_end - c.s_start, 2),
                    "treated_m": cov.treated_m,
                    "untreated_m": cov.untreated_m,
                    "treatment": cov.status.value,
                    "treated_at": treated_at,
                },
            )
        )
    return out


def _spots_of(session: Session, run_ids: list[int], window: Window) -> list[Any]:
    return list(
        session.execute(
            text(
                "SELECT id, run_id, truck_id, t_start, t_end, start_m, end_m, length_m, min_mu, "
                "status, treated_m, untreated_m FROM slippery_spots "
                "WHERE run_id = ANY(:runs) AND t_start >= :since AND t_start < :until "
                "ORDER BY t_start, id"
            ),
            {"runs": run_ids, "since": window.since, "until": window.until},
        ).all()
    )


def _later(spot_id: int, seen_at: str, places: dict[int, dict[str, Any]]) -> dict[str, Any] | None:
    """A later pass of the window that treated the untreated spot's place, if any."""
    place = places.get(spot_id)
    if place is None:
        return None
    props = place["properties"]
    later = sorted(
        (p for p in props["passes"] if p["seen_at"] > seen_at), key=lambda p: p["seen_at"]
    )
    for p in later:
        if p["treatment"] == TreatmentStatus.FULLY.value:
            return {
                "how": "treated pass",
                "truck_id": p["truck_id"],
                "truck": p["truck"],
                "at": p["seen_at"],
                "spot_id": p["spot_id"],
            }
    cleared = props.get("cleared_by")
    if cleared and place["id"] == spot_id:
        return {**cleared, "spot_id": None}
    return None


def _places_by_spot(session: Session, window: Window) -> dict[int, dict[str, Any]]:
    fc = spot_places.places_geojson(session, window, None)
    return {p["spot_id"]: f for f in fc["features"] for p in f["properties"]["passes"]}


def _low_mu_entry(
    rp: passes.RunPass, sp: Any, names: dict[int, str], places: dict[int, dict[str, Any]]
) -> dict[str, Any]:
    treated_at = _treated_at(rp, sp.start_m, sp.end_m)
    entry: dict[str, Any] = {
        "spot_id": sp.id,
        "run_id": sp.run_id,
        "truck_id": sp.truck_id,
        "truck": names.get(sp.truck_id),
        "detected_at": sp.t_start,
        "length_m": round(sp.length_m, 2),
        "min_mu": round(float(sp.min_mu), 3),
        "treatment": sp.status,
        "treated_m": round(sp.treated_m, 2),
        "untreated_m": round(sp.untreated_m, 2),
        "treated_at": treated_at,
        "detection_to_treatment_s": None
        if treated_at is None
        else round((treated_at - sp.t_start).total_seconds(), 2),
        "later": None,
        "status": "treated",
    }
    if sp.status != TreatmentStatus.FULLY.value:
        later = _later(sp.id, sp.t_start.isoformat(), places)
        entry["later"] = later
        entry["status"] = "treated later" if later else "untreated"
        if later and treated_at is None:
            at = datetime.fromisoformat(later["at"])
            entry["detection_to_treatment_s"] = round((at - sp.t_start).total_seconds(), 2)
    return entry


def _routes_of(rp: passes.RunPass, a: float, b: float) -> list[int]:
    """Every route whose road the run's stretch ``a``..``b`` touches (``[OFF_ROUTE]``: none):
    the routes its observations are on, else (a stretch between two observations) the
    routes of the observation nearest its start."""
    lo, hi = int(np.searchsorted(rp.s, a, "left")), int(np.searchsorted(rp.s, b, "right"))
    if hi <= lo:
        lo = int(np.clip(np.searchsorted(rp.s, a), 0, rp.s.size - 1))
        hi = lo + 1
    found = [rid for rid, on in rp.on_route.items() if on[lo:hi].any()]
    return sorted(found) or [OFF_ROUTE]


def shift_report(
    session: Session,
    window: Window,
    threshold: float,
    *,
    route_id: int | None = None,
    truck_id: int | None = None,
) -> dict[str, Any]:
    """The shift's proof of treatment, grouped by route (``route_id`` null: on no route)."""
    names: dict[int, str] = {
        r.id: r.name for r in session.execute(text("SELECT id, name FROM trucks"))
    }
    run_ids = passes.runs_in(session, window.since, window.until, truck_id, MAX_RUNS)
    route_names: dict[int, str] = {}
    segments: dict[int, dict[int, dict[str, Any]]] = defaultdict(dict)
    low: dict[int, list[dict[str, Any]]] = defaultdict(list)
    spots_by_run: dict[int, list[Any]] = defaultdict(list)
    for sp in _spots_of(session, run_ids, window):
        spots_by_run[sp.run_id].append(sp)
    places = _places_by_spot(session, window) if spots_by_run else {}
    for run_id in run_ids:
        rp = passes.run_pass(session, run_id, threshold)
        if rp is None:
            continue
        route_names.update({r.id: r.name for r in rp.routes.values()})
        for rid, seg, p in _segment_passes(rp, window, names):
            segments[rid].setdefault(seg["segment_id"], {**seg, "passes": []})["passes"].append(p)
        for sp in spots_by_run.get(run_id, []):
            entry = _low_mu_entry(rp, sp, names, places)
            for rid in _routes_of(rp, sp.start_m, sp.end_m):
                low[rid].append(entry)
    route_ids = sorted(set(segments) | set(low), key=lambda r: (r == OFF_ROUTE, r))
    if route_id is not None:
        route_ids = [r for r in route_ids if r == route_id]
    routes = [
        {
            "route_id": None if rid == OFF_ROUTE else rid,
            "route": None if rid == OFF_ROUTE else route_names.get(rid),
            "segments": sorted(
                segments[rid].values(), key=lambda s: (s["start_m"], s["segment_id"])
            ),
            "low_mu": sorted(low[rid], key=lambda x: x["detected_at"]),
        }
        for rid in route_ids
    ]
    return {
        **window.members(),
        "mu_threshold": threshold,
        "route_id": route_id,
        "truck_id": truck_id,
        "routes": routes,
        "trucks": _truck_summary(routes, names),
    }


def _road_passes(routes: list[dict[str, Any]]) -> list[tuple[int, bool]]:
    """Passes over segment road, each once: (truck id, fully treated). The segment passes
    of one run that overlap in time are one stretch of road (segments of several routes
    over it), fully treated when each of them was."""
    by_run: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in routes:
        for seg in r["segments"]:
            for p in seg["passes"]:
                by_run[p["run_id"]].append(p)
    out: list[tuple[int, bool]] = []
    for ps in by_run.values():
        ps.sort(key=lambda p: (p["entered_at"], p["left_at"]))
        left_at, fully = ps[0]["left_at"], ps[0]["treatment"] == "fully"
        for p in ps[1:]:
            if p["entered_at"] < left_at:
                left_at, fully = max(left_at, p["left_at"]), fully and p["treatment"] == "fully"
                continue
            out.append((ps[0]["truck_id"], fully))
            left_at, fully = p["left_at"], p["treatment"] == "fully"
        out.append((ps[0]["truck_id"], fully))
    return out


def _truck_summary(routes: list[dict[str, Any]], names: dict[int, str]) -> list[dict[str, Any]]:
    """Fleet-wide per truck: a pass or a stretch on the road of several routes counts once."""
    by: dict[int, dict[str, int]] = defaultdict(
        lambda: dict.fromkeys(
            (
                "segment_passes",
                "segment_passes_fully_treated",
                "low_mu_stretches",
                "low_mu_treated",
                "low_mu_treated_later",
                "low_mu_untreated",
            ),
            0,
        )
    )
    for truck, fully in _road_passes(routes):
        by[truck]["segment_passes"] += 1
        by[truck]["segment_passes_fully_treated"] += fully
    stretches = {x["spot_id"]: x for r in routes for x in r["low_mu"]}
    for x in stretches.values():
        f = by[x["truck_id"]]
        f["low_mu_stretches"] += 1
        key = {"treated": "low_mu_treated", "treated later": "low_mu_treated_later"}
        f[key.get(x["status"], "low_mu_untreated")] += 1
    return [
        {"truck_id": t, "truck": names.get(t), **f}
        for t, f in sorted(by.items(), key=lambda kv: names.get(kv[0], ""))
    ]


# ---- CSV ----------------------------------------------------------------------------------


def report_csv(report: dict[str, Any], units: UnitSystem) -> str:
    """One row per segment pass and per low-μ stretch, lengths in the page's short unit."""
    du = display_units(units)
    unit, m_per = du["short"]["unit"], du["short"]["m_per"]
    length_cols = [f"length_{unit}", f"treated_{unit}", f"untreated_{unit}"]
    columns = [
        "route_id",
        "route",
        "what",
        "segment_id",
        "kind",
        "spot_id",
        "run_id",
        "truck_id",
        "truck",
        "at",
        "min_mu",
        *length_cols,
        "treatment",
        "treated_at",
        "detection_to_treatment_s",
        "status",
        "later_truck",
        "later_at",
    ]

    def lengths(x: dict[str, Any]) -> dict[str, float]:
        vals = (x["length_m"], x["treated_m"], x["untreated_m"])
        return {c: round(v / m_per, 1) for c, v in zip(length_cols, vals, strict=True)}

    rows: list[dict[str, Any]] = []
    for r in report["routes"]:
        where = {"route_id": r["route_id"], "route": r["route"]}
        for seg in r["segments"]:
            for p in seg["passes"]:
                rows.append(
                    {
                        **where,
                        "what": "segment",
                        "segment_id": seg["segment_id"],
                        "kind": seg["kind"],
                        **p,
                        "at": p["entered_at"],
                        **lengths(p),
                        "status": p["treatment"],
                    }
                )
        for x in r["low_mu"]:
            later = x["later"] or {}
            rows.append(
                {
                    **where,
                    "what": "low_mu",
                    **x,
                    "at": x["detected_at"],
                    **lengths(x),
                    "later_truck": later.get("truck"),
                    "later_at": later.get("at"),
                }
            )
    return exports.csv_text(rows, columns)


def filename(window: Window, ext: str) -> str:
    return f"shift-report-{window.since:%Y%m%dT%H%M}Z-{window.until:%Y%m%dT%H%M}Z.{ext}"


# ---- HTML ---------------------------------------------------------------------------------

TEMPLATES = Path(__file__).resolve().parents[1] / "templates"


def _utc(value: Any) -> str:
    if value is None:
        return "–"
    t = value if isinstance(value, datetime) else datetime.fromisoformat(str(value))
    return f"{t.astimezone(UTC):%Y-%m-%d %H:%M}"


def _hms(value: Any) -> str:
    if value is None:
        return "–"
    t = value if isinstance(value, datetime) else datetime.fromisoformat(str(value))
    return f"{t.astimezone(UTC):%Y-%m-%d %H:%M:%S}"


def _secs(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.1f} s" if value < 600 else f"{value / 60:.0f} min"


@lru_cache(maxsize=1)
def _env() -> Environment:
    return Environment(
        loader=FileSystemLoader(TEMPLATES),
        autoescape=select_autoescape(["html"]),
        trim_blocks=True,
        lstrip_blocks=True,
    )


def report_html(report: dict[str, Any], units: UnitSystem, csv_href: str) -> str:
    """The report as a printable page (no script; desk and phone widths)."""
    du = display_units(units)
    unit, m_per = du["short"]["unit"], du["short"]["m_per"]
    env = _env().overlay()
    env.filters.update(
        utc=_utc, hms=_hms, secs=_secs, len=lambda m: "–" if m is None else f"{m / m_per:,.0f}"
    )
    route_filter = next((r["route"] for r in report["routes"] if r["route_id"]), None)
    truck_filter = next((t["truck"] for t in report["trucks"]), None)
    return env.get_template("shift_report.html").render(
        **report,
        unit=unit,
        csv_href=csv_href,
        route_filter=route_filter if report["route_id"] else None,
        truck_filter=truck_filter if report["truck_id"] else None,
    )
