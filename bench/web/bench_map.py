"""Supervisor-map benchmark: a fleet of 1,000 trucks and 1 M observations, in headless Chromium.

Starts a throwaway PostGIS cluster, migrates it, and seeds it the fast way (not through the
upload API): routes on a grid of roads (``RouteCreate`` through the route service, so the
road pieces are real), 1,000 trucks (truck service), one run per truck driving the grid at
12 m/s with μ from a smooth random field with icy patches, its observations by COPY, the
trucks' last state from their last observation, then the map aggregates brought up to
date (``map_refresh.refresh_pending``). Then it serves the app with uvicorn, logs a
supervisor into Debian's Chromium and opens ``/map`` ``--repeat`` times, measuring

* time from navigation start until the page has drawn its layers (trucks, spots,
  segments, figures, and the view's pieces; the ``fm-layers-drawn`` mark), and until the
  far-zoom vector tiles have loaded (``fm-tiles-loaded``);
* the page's JS heap and DOM node count (Chrome DevTools ``Performance.getMetrics``);
* the same at a close view (zoom 14: pieces as GeoJSON instead of tiles).

Usage: ``.venv/bin/python bench/web/bench_map.py [--trucks 1000] [--observations 1000000]``.
Prints a Markdown table and writes ``bench/web/results/<stamp>.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import shutil
import socket
import statistics
import sys
import tempfile
import threading
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import psycopg

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from server.db import libpq_conninfo, make_engine, make_session_factory  # noqa: E402
from server.localdb import LocalCluster  # noqa: E402
from server.migrate import upgrade  # noqa: E402
from server.models import Role  # noqa: E402
from server.schemas.routes import RouteCreate  # noqa: E402
from server.schemas.trucks import TruckCreate  # noqa: E402
from server.schemas.users import UserCreate  # noqa: E402
from server.services import map_refresh, partitions  # noqa: E402
from server.services import routes as route_service  # noqa: E402
from server.services import trucks as truck_service  # noqa: E402
from server.services import users as user_service  # noqa: E402
from server.services.copy_format import ewkb_point_hex  # noqa: E402
from server.settings import Settings  # noqa: E402
from tests.chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: E402

LAT0, LON0 = 44.90, -93.30  # south-west corner of the grid (Twin Cities)
M_PER_DEG_LAT = 111_195.0
PASSWORD = "bench-password-1"
COPY_SQL = (
    "COPY observations (run_id, t, fix_time, received_at, geom, mu, speed_mps, heading_deg, "
    "applicator_on, applicator_reason, quality, calibration_id) FROM STDIN"
)


def _deg(north_m: float, east_m: float) -> tuple[float, float]:
    lat = LAT0 + north_m / M_PER_DEG_LAT
    return lat, LON0 + east_m / (M_PER_DEG_LAT * math.cos(math.radians(LAT0)))


def grid_routes(size_m: float, spacing_m: float, every: int) -> list[RouteCreate]:
    """Every ``every``-th east-west and north-south grid road as a route."""
    out = []
    n = int(size_m // spacing_m) + 1
    for i in range(0, n, every):
        y = i * spacing_m
        ew = [_deg(y, x) for x in np.arange(0, size_m + 1, 500.0)]
        ns = [_deg(x, y) for x in np.arange(0, size_m + 1, 500.0)]
        for name, line in ((f"EW {i}", ew), (f"NS {i}", ns)):
            out.append(
                RouteCreate(name=name, geometry={"coordinates": [[lon, lat] for lat, lon in line]})
            )
    return out


def mu_field(rng: np.random.Generator, size_m: float):  # type: ignore[no-untyped-def]
    """A smooth μ(north, east) in [0.1, 0.85] with icy valleys (sum of random waves)."""
    k = rng.uniform(2 * math.pi / 8000, 2 * math.pi / 1500, size=(6, 2))
    phase = rng.uniform(0, 2 * math.pi, size=6)

    def mu(n: np.ndarray, e: np.ndarray) -> np.ndarray:
        z = sum(np.sin(k[i, 0] * n + k[i, 1] * e + phase[i]) for i in range(6)) / 6
        return np.clip(0.55 + 0.9 * z, 0.1, 0.85)

    return mu


def drive(rng: np.random.Generator, n_obs: int, size_m: float, spacing_m: float):  # type: ignore[no-untyped-def]
    """A truck on the road grid at 12 m/s, 1 Hz, turning at random at intersections."""
    speed = 12.0
    cells = int(size_m // spacing_m)
    pos = np.array([rng.integers(0, cells + 1), rng.integers(0, cells + 1)], float) * spacing_m
    dirs = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    d = dirs[rng.integers(0, 4)]
    north, east, heading = np.empty(n_obs), np.empty(n_obs), np.empty(n_obs)
    for i in range(n_obs):
        nxt = pos + np.array(d) * speed
        crossed = np.floor(pos / spacing_m) != np.floor(nxt / spacing_m)
        if crossed.any() or not (0 <= nxt[0] <= size_m and 0 <= nxt[1] <= size_m):
            pos = np.round(pos / spacing_m) * spacing_m
            options = [
                c
                for c in dirs
                if 0 <= pos[0] + c[0] * spacing_m <= size_m
                and 0 <= pos[1] + c[1] * spacing_m <= size_m
                and c != (-d[0], -d[1])
            ]
            d = options[rng.integers(0, len(options))]
            nxt = pos + np.array(d) * speed
        pos = nxt
        north[i], east[i] = pos
        heading[i] = {(1, 0): 0.0, (0, 1): 90.0, (-1, 0): 180.0, (0, -1): 270.0}[d]
    return north, east, heading


def seed(url: str, args: argparse.Namespace) -> dict[str, float]:
    rng = np.random.default_rng(args.seed)
    timings: dict[str, float] = {}
    engine = make_engine(url, pool_size=2)
    factory = make_session_factory(engine)
    t0 = time.perf_counter()
    with factory() as s:
        user_service.create_user(
            s, UserCreate(username="super", password=PASSWORD, role=Role.SUPERVISOR)
        )
        for r in grid_routes(args.size_m, args.spacing_m, args.route_every):
            route_service.create_route(s, r)
        truck_ids = [
            truck_service.create_truck(
                s,
                TruckCreate(
                    name=f"Plow {i:04d}", applicator_kind="zero_velocity", wheel_to_applicator_m=4.0
                ),
            ).id
            for i in range(args.trucks)
        ]
    timings["seed_routes_trucks_s"] = time.perf_counter() - t0

    per_truck = args.observations // args.trucks
    now = datetime.now(UTC)
    start = now - timedelta(seconds=per_truck + 120)
    partitions.create_months(engine, partitions.months_between(start, now))
    mu_at = mu_field(rng, args.size_m)
    t0 = time.perf_counter()
    with psycopg.connect(libpq_conninfo(url)) as conn:
        run_ids = []
        for tid in truck_ids:
            run_ids.append(
                conn.execute(
                    "INSERT INTO runs (truck_id, client_run_id, started_at, ended_at, "
                    "observation_count) "
                    "VALUES (%s, 'bench', %s, %s, %s) RETURNING id",
                    (tid, start, start + timedelta(seconds=per_truck - 1), per_truck),
                ).fetchone()[0]
            )
        last = []
        with conn.cursor() as cur, cur.copy(COPY_SQL) as copy:
            for tid, rid in zip(truck_ids, run_ids, strict=True):
                north, east, heading = drive(rng, per_truck, args.size_m, args.spacing_m)
                mu = mu_at(north, east) + rng.normal(0, 0.02, per_truck)
                # the applicator mostly follows μ, but some trucks miss stretches
                on = (mu < 0.4) & (rng.random() > 0.3)
                for i in range(per_truck):
                    lat, lon = _deg(north[i], east[i])
                    t = start + timedelta(seconds=i)
                    copy.write_row(
                        (
                            rid,
                            t,
                            t,
                            t,
                            ewkb_point_hex(lon, lat),
                            float(np.clip(mu[i], 0, 1.5)),
                            12.0,
                            float(heading[i]),
                            bool(on[i]),
                            "friction" if on[i] else "none",
                            [],
                            "bench",
                        )
                    )
                lat, lon = _deg(north[-1], east[-1])
                last.append(
                    (t, now, lon, lat, float(mu[-1]), float(heading[-1]), bool(on[-1]), tid)
                )
        conn.cursor().executemany(
            "UPDATE trucks SET last_position_time = %s, last_report_at = %s, "
            "last_position = ST_SetSRID(ST_MakePoint(%s, %s), 4326), last_mu = %s, "
            "last_speed_mps = 12, last_heading_deg = %s, last_applicator_on = %s, "
            "last_applicator_reason = 'none' WHERE id = %s",
            last,
        )
        conn.commit()
    timings["copy_observations_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with factory() as s:
        done, left = map_refresh.refresh_pending(s, 0.4)
    timings["map_refresh_s"] = time.perf_counter() - t0
    timings["runs_refreshed"] = done
    engine.dispose()
    return timings


def serve(settings: Settings) -> tuple[str, object]:
    import uvicorn

    from server.app import create_app

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(
        uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning")
    )
    threading.Thread(target=server.run, daemon=True).start()
    while not server.started:
        time.sleep(0.05)
    return f"http://127.0.0.1:{port}", server


def measure(base: str, repeat: int) -> list[dict[str, float]]:
    from playwright.sync_api import sync_playwright

    out = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for i in range(repeat):
            ctx = browser.new_context(viewport={"width": 1366, "height": 850})
            ctx.route(
                "**/*", lambda r: r.continue_() if r.request.url.startswith(base) else r.abort()
            )
            page = ctx.new_page()
            errors: list[str] = []
            page.on(
                "console", lambda m, errs=errors: errs.append(m.text) if m.type == "error" else None
            )
            page.on("pageerror", lambda e, errs=errors: errs.append(str(e)))
            assert page.request.post(
                base + "/api/v1/auth/login", data={"username": "super", "password": PASSWORD}
            ).ok
            cdp = ctx.new_cdp_session(page)
            cdp.send("Performance.enable")
            page.goto(base + "/map?window=day&refresh_s=3600")
            page.wait_for_function(
                "performance.getEntriesByName('fm-layers-drawn').length > 0", timeout=120_000
            )
            with contextlib.suppress(Exception):  # tiles not loaded: reported as missing
                page.wait_for_function(
                    "performance.getEntriesByName('fm-tiles-loaded').length > 0", timeout=60_000
                )
            marks = page.evaluate(
                "Object.fromEntries(['fm-layers-drawn','fm-tiles-loaded'].map(n => "
                "[n, (performance.getEntriesByName(n)[0] || {}).startTime ?? null]))"
            )
            summary = page.evaluate("fm.summary()")
            api_ms = page.evaluate(
                "Object.fromEntries(performance.getEntriesByType('resource')"
                ".filter(e => e.name.includes('/api/') && !e.name.includes('/tiles/'))"
                ".map(e => [new URL(e.name).pathname, Math.round(e.duration)]))"
            )
            metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
            # the close view: zoom 14 in the middle of the fleet, pieces as GeoJSON
            t0 = page.evaluate("performance.now()")
            page.evaluate("document.body.dataset.loads = '0'; fm.state.loads = 0")
            page.evaluate(
                f"void fm.map.setView([{LAT0 + 0.09}, {LON0 + 0.12}], 14, {{animate: false}})"
            )
            page.wait_for_function(
                "Number(document.body.dataset.loads) > 0 && fm.summary().pieces > 0", timeout=60_000
            )
            close_ms = page.evaluate("performance.now()") - t0
            close = page.evaluate("fm.summary()")
            metrics2 = {
                m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]
            }
            out.append(
                {
                    "layers_drawn_ms": marks["fm-layers-drawn"],
                    "tiles_loaded_ms": marks["fm-tiles-loaded"],
                    "js_heap_mb": metrics["JSHeapUsedSize"] / 2**20,
                    "dom_nodes": metrics["Nodes"],
                    "close_view_ms": close_ms,
                    "close_js_heap_mb": metrics2["JSHeapUsedSize"] / 2**20,
                    "trucks_drawn": summary["trucks"],
                    "spots_listed": summary["spots"],
                    "segments_drawn": summary["segments"],
                    "zoom": summary["zoom"],
                    "close_pieces_drawn": close["pieces"],
                    "errors": len(errors),
                    "api_ms": api_ms,
                }
            )
            print(f"  load {i + 1}: {out[-1]}", file=sys.stderr)
            ctx.close()
        browser.close()
    return out


def table(rows: list[dict[str, float]], seeded: dict[str, float], args: argparse.Namespace) -> str:
    def med(k: str) -> str:
        vals = [r[k] for r in rows if r[k] is not None]
        return f"{statistics.median(vals):.0f}" if vals else "–"

    def worst(k: str) -> str:
        vals = [r[k] for r in rows if r[k] is not None]
        return f"{max(vals):.0f}" if vals else "–"

    lines = [
        f"{args.trucks} trucks, {args.observations:,} observations, "
        f"{len(rows)} page loads, 1366×850 headless Chromium",
        "",
        "| measure | median | worst |",
        "| --- | ---: | ---: |",
        f"| layers drawn (fleet view), ms | {med('layers_drawn_ms')} "
        f"| {worst('layers_drawn_ms')} |",
        f"| vector tiles loaded, ms | {med('tiles_loaded_ms')} | {worst('tiles_loaded_ms')} |",
        f"| JS heap, MB | {med('js_heap_mb')} | {worst('js_heap_mb')} |",
        f"| DOM nodes | {med('dom_nodes')} | {worst('dom_nodes')} |",
        f"| close view (zoom 14) drawn, ms | {med('close_view_ms')} | {worst('close_view_ms')} |",
        f"| JS heap after close view, MB | {med('close_js_heap_mb')} "
        f"| {worst('close_js_heap_mb')} |",
        "",
        f"drawn: {rows[0]['trucks_drawn']} trucks, {rows[0]['spots_listed']} spot layers, "
        f"{rows[0]['segments_drawn']} segments at zoom {rows[0]['zoom']}; "
        f"{rows[0]['close_pieces_drawn']} pieces at zoom 14; "
        f"console errors {sum(r['errors'] for r in rows)}",
        f"seeding: {json.dumps({k: round(v, 1) for k, v in seeded.items()})}",
    ]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trucks", type=int, default=1000)
    ap.add_argument("--observations", type=int, default=1_000_000)
    ap.add_argument("--size-m", type=float, default=40_000.0, help="side of the road grid")
    ap.add_argument("--spacing-m", type=float, default=1000.0, help="grid road spacing")
    ap.add_argument("--route-every", type=int, default=4, help="every n-th grid road is a route")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()

    base_dir = Path(tempfile.mkdtemp(prefix="fm-benchweb-"))
    base_dir.chmod(0o755)
    cluster = LocalCluster(base_dir, port=None, fast_unsafe=True)
    try:
        cluster.start()
        cluster.create_database("bench")
        url = cluster.url("bench")
        upgrade(url)
        print("seeding…", file=sys.stderr)
        seeded = seed(url, args)
        print(f"seeded: {seeded}", file=sys.stderr)
        settings = Settings(
            database_url=url, data_dir=base_dir / "data", tile_url="", secret_key="bench"
        )
        base, server = serve(settings)
        rows = measure(base, args.repeat)
        server.should_exit = True  # type: ignore[attr-defined]
        report = table(rows, seeded, args)
        print(report)
        out = ROOT / "bench/web/results"
        out.mkdir(parents=True, exist_ok=True)
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        (out / f"{stamp}.json").write_text(
            json.dumps({"args": vars(args), "seeded": seeded, "loads": rows}, indent=2)
        )
    finally:
        cluster.stop(mode="immediate")
        shutil.rmtree(base_dir, ignore_errors=True)


if __name__ == "__main__":
    main()
