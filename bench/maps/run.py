"""Friction-map benchmark: pieces, vector tiles, spots (and more) at 1 M and 10 M observations.

Builds a 20 km × 20 km test area (a grid of 10 north-south and 10 east-west routes of
20 km: 400 km of road, 8000 road pieces), 20 trucks, and runs along the routes at 5
observations/s and 11 m/s with ice patches, spread over the last 30 days. Observations
are loaded with COPY (one COPY per run, so the statement trigger queues each run once),
the map aggregates are refreshed, and then the app, served by uvicorn in a subprocess, is
timed over HTTP (sequential requests, after warm-up), for each size in ``--sizes``; the
cluster grows from one size to the next.

Usage: ``.venv/bin/python bench/maps/run.py --sizes 1000000,10000000``
Prints Markdown tables and writes ``bench/maps/results/<stamp>.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import psycopg

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from server.db import create_database, libpq_conninfo, make_engine, make_session_factory  # noqa: E402
from server.localdb import LocalCluster  # noqa: E402
from server.migrate import upgrade  # noqa: E402
from server.models import Role  # noqa: E402
from server.schemas.routes import LineString, RouteCreate  # noqa: E402
from server.schemas.users import UserCreate  # noqa: E402
from server.security import UserTokens  # noqa: E402
from server.services import map_refresh, material_tally, partitions  # noqa: E402
from server.services import routes as route_service  # noqa: E402
from server.services import users as user_service  # noqa: E402
from server.services.copy_format import ewkb_point_hex  # noqa: E402
from server.services.route_geometry import LocalProjection  # noqa: E402
from server.settings import Settings  # noqa: E402

CENTRE = (-93.27, 44.98)
BOX_M = 20_000.0
N_ROUTES_EACH_WAY = 10
N_TRUCKS = 20
RATE_HZ = 5.0
_REASON = {True: "friction", False: "none"}
SPEED_MPS = 11.0
DAYS = 30
SECRET = "bench-secret"
PROJ = LocalProjection(*CENTRE)
COLD_TIMEOUT_S = 1800.0
"""the figures' first read analysed every run of its window before the material tally
(``material_tally``) and took minutes on a loaded machine; kept for measuring old code"""
MU_THRESHOLD = float(Settings.model_fields["mu_threshold"].default)
"""the server's threshold, which the refresh here must use too (the material tally is
kept for it)"""


def route_lines() -> list[list[list[float]]]:
    """10 north-south and 10 east-west roads across the box, with gentle bends."""
    lines = []
    along = np.linspace(-BOX_M / 2, BOX_M / 2, 201)
    for k in range(N_ROUTES_EACH_WAY):
        off = -BOX_M / 2 + (k + 0.5) * BOX_M / N_ROUTES_EACH_WAY
        bend = 60.0 * np.sin(along / 900.0 + k)
        for x, y in ((off + bend, along), (along, off + bend)):
            lon, lat = PROJ.inverse(x, y)
            lines.append([[float(a), float(b), 250.0] for a, b in zip(lon, lat, strict=True)])
    return lines


def box_bbox() -> str:
    lon, lat = PROJ.inverse([-BOX_M / 2, BOX_M / 2], [-BOX_M / 2, BOX_M / 2])
    return f"{lon[0]:.6f},{lat[0]:.6f},{lon[1]:.6f},{lat[1]:.6f}"


def setup(url: str) -> tuple[list[list[list[float]]], list[int], str]:
    """Routes, trucks and a supervisor token."""
    engine = make_engine(url, pool_size=2)
    session = make_session_factory(engine)()
    lines = route_lines()
    for i, coords in enumerate(lines):
        route_service.create_route(
            session,
            RouteCreate(name=f"route-{i:02d}", geometry=LineString(coordinates=coords)),
        )
    trucks = []
    for i in range(N_TRUCKS):  # truck i drives route i (its main route)
        kind = "zero_velocity" if i % 2 else "conventional"
        trucks.append(
            session.execute(
                _sql(
                    "INSERT INTO trucks (name, applicator_kind, wheel_to_applicator_m, "
                    "token_sha256, route_id) VALUES (:n, :k, 6.0, :tok, "
                    "(SELECT id FROM routes WHERE name = :r)) RETURNING id"
                ),
                {"n": f"plow-{i:02d}", "k": kind, "tok": f"{i:064d}", "r": f"route-{i:02d}"},
            ).scalar_one()
        )
    session.commit()
    user = user_service.create_user(
        session, UserCreate(username="boss", password="x" * 12, role=Role.SUPERVISOR)
    )
    token = UserTokens(SECRET).issue(user.id, "api", version=0)
    session.close()
    engine.dispose()
    return lines, trucks, token


def _sql(s: str) -> Any:
    from sqlalchemy import text

    return text(s)


def _track(coords: list[list[float]], reverse: bool) -> tuple[np.ndarray, np.ndarray, float]:
    arr = np.asarray(coords)[:, :2]
    if reverse:
        arr = arr[::-1]
    x, y = PROJ.forward(arr[:, 0], arr[:, 1])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return np.column_stack([x, y]), s, float(s[-1])


def seed(url: str, lines: list, trucks: list[int], n_obs: int, rng: np.random.Generator) -> dict:
    """COPY ``n_obs`` observations as runs along random routes; returns timings."""
    now = datetime.now(UTC)
    months = partitions.months_between(now - timedelta(days=DAYS + 1), now)
    engine = make_engine(url, pool_size=1)
    partitions.create_months(engine, months)
    engine.dispose()
    per_run = int(20_000 / SPEED_MPS * RATE_HZ)
    n_runs = max(1, round(n_obs / per_run))
    t_copy = 0.0
    t_gen = 0.0
    stored = 0
    with psycopg.connect(libpq_conninfo(url), autocommit=False) as conn:
        for _ in range(n_runs):
            g0 = time.perf_counter()
            k = int(rng.integers(len(trucks)))
            truck = trucks[k]
            start = now - timedelta(seconds=float(rng.uniform(3600, DAYS * 86400)))
            (run_id,) = conn.execute(
                "INSERT INTO runs (truck_id, client_run_id, started_at, ended_at) "
                "VALUES (%s, %s, %s, %s) RETURNING id",
                (truck, f"bench-{rng.integers(1 << 62)}", start, start + timedelta(hours=1)),
            ).fetchone()
            xy, s_vertex, length = _track(lines[k], bool(rng.integers(2)))
            t = np.arange(0.0, length / SPEED_MPS, 1 / RATE_HZ)
            s = t * SPEED_MPS
            x = np.interp(s, s_vertex, xy[:, 0]) + rng.normal(0, 2.0, s.size)
            y = np.interp(s, s_vertex, xy[:, 1]) + rng.normal(0, 2.0, s.size)
            lon, lat = PROJ.inverse(x, y)
            mu = 0.7 + rng.normal(0, 0.04, s.size)
            on = np.zeros(s.size, dtype=bool)
            for _p in range(int(rng.integers(2, 8))):
                a = rng.uniform(0, length - 200)
                b = a + rng.uniform(15, 150)
                mu[(s >= a) & (s < b)] = rng.uniform(0.1, 0.35)
                lag = rng.uniform(0, 30)  # detection and reaction, metres
                on |= (s >= a + lag) & (s < b + lag * rng.uniform(0, 1.5))
            mu = np.clip(mu, 0.02, 1.2)
            times = [start + timedelta(seconds=float(v)) for v in t]
            lines_txt = "".join(
                f"{run_id}\t{ts.isoformat()}\t\\N\t{now.isoformat()}\t{ewkb_point_hex(a, b)}\t"
                f"{m:.3f}\t11.0\t\\N\t{'t' if o else 'f'}\t{_REASON[o]}\t{{}}\t\\N\n"
                for ts, a, b, m, o in zip(
                    times, lon.tolist(), lat.tolist(), mu.tolist(), on.tolist(), strict=True
                )
            )
            g1 = time.perf_counter()
            with (
                conn.cursor() as cur,
                cur.copy(
                    "COPY observations (run_id, t, fix_time, received_at, geom, mu, speed_mps, "
                    "heading_deg, applicator_on, applicator_reason, quality, calibration_id) "
                    "FROM STDIN"
                ) as copy,
            ):
                copy.write(lines_txt)
            conn.commit()
            t_gen += g1 - g0
            t_copy += time.perf_counter() - g1
            stored += s.size
    return {"runs": n_runs, "observations": stored, "generate_s": t_gen, "copy_s": t_copy}


def refresh(url: str) -> dict:
    engine = make_engine(url, pool_size=1)
    session = make_session_factory(engine)()
    queued = map_refresh.pending_runs(session)
    untallied = len(material_tally.stale(session, MU_THRESHOLD))
    session.rollback()
    t0 = time.perf_counter()
    done, left = map_refresh.refresh_pending(session, MU_THRESHOLD)
    elapsed = time.perf_counter() - t0
    session.close()
    with engine.begin() as conn:
        conn.execute(_sql("ANALYZE"))
    engine.dispose()
    return {
        "queued_runs": queued,
        "refreshed_runs": done,
        "left": left,
        "untallied_runs": untallied,
        "refresh_s": elapsed,
    }


def counts(url: str) -> dict:
    with psycopg.connect(libpq_conninfo(url)) as conn:
        return {
            t: conn.execute(f"SELECT count(*) FROM {t}").fetchone()[0]
            for t in (
                "observations",
                "road_pieces",
                "road_piece_stats",
                "road_piece_hours",
                "road_piece_days",
                "slippery_spots",
                "runs",
            )
        }


_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) * _TICK_S


def server_cpu_s(app_pid: int, postmaster_pid: int) -> float:
    """CPU seconds used so far by the app process and the database's backends."""
    total = _cpu_s(app_pid)
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                ppid = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (FileNotFoundError, ProcessLookupError, IndexError):
                continue
            if ppid == postmaster_pid:
                total += _cpu_s(int(proc.name))
    return total


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve(url: str) -> tuple[subprocess.Popen[bytes], str]:
    port = _free_port()
    env = {**os.environ, "DATABASE_URL": url, "FRICTIONMAP_SECRET_KEY": SECRET}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "server.app:create_app",
            "--factory",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        env=env,
    )
    base = f"http://127.0.0.1:{port}"
    for _ in range(100):
        try:
            if httpx.get(base + "/health", timeout=1).status_code == 200:
                return proc, base
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("server did not start")


def tiles_in_box(z: int, rng: np.random.Generator, n: int) -> list[tuple[int, int, int]]:
    lon, lat = PROJ.inverse(
        rng.uniform(-BOX_M / 2, BOX_M / 2, n), rng.uniform(-BOX_M / 2, BOX_M / 2, n)
    )
    out = []
    for a, b in zip(lon, lat, strict=True):
        k = 1 << z
        x = int((a + 180) / 360 * k)
        y = int((1 - np.arcsinh(np.tan(np.radians(b))) / np.pi) / 2 * k)
        out.append((z, x, y))
    return out


def timed(
    client: httpx.Client,
    requests: list[tuple[str, dict]],
    cpu: Any,
    warmup: int = 3,
    headers: dict[str, str] | None = None,
    status: int = 200,
) -> dict:
    """Sequential requests: wall-clock p50/p95/max, and the server's CPU per request (app
    plus database backends), which on an idle machine is close to the latency. Distinct
    requests miss the server's answer cache; the same one again hits it. The first
    ``warmup`` requests are sent but not timed; every timed answer must be ``status``."""
    for path, params in requests[:warmup]:
        client.get(path, params=params).raise_for_status()
    ms, sizes = [], []
    cpu0 = cpu()
    for path, params in requests[warmup:]:
        t0 = time.perf_counter()
        r = client.get(path, params=params, headers=headers)
        ms.append((time.perf_counter() - t0) * 1000)
        if r.status_code != status:
            raise RuntimeError(f"{path}: expected {status}, got {r.status_code}")
        sizes.append(len(r.content))
    cpu_ms = (cpu() - cpu0) * 1000 / len(ms)
    q = statistics.quantiles(ms, n=20, method="inclusive")
    return {
        "n": len(ms),
        "cpu_ms": round(cpu_ms, 1),
        "p50_ms": round(statistics.median(ms), 1),
        "p95_ms": round(q[18], 1),
        "max_ms": round(max(ms), 1),
        "mean_kb": round(statistics.mean(sizes) / 1024, 1),
    }


def timed_304(client: httpx.Client, requests: list[tuple[str, dict]], cpu: Any) -> dict:
    """As ``timed``, each request with the ETag of the first answer (a browser's refresh
    when nothing changed): every one must be a 304."""
    path, params = requests[0]
    etag = client.get(path, params=params).raise_for_status().headers["ETag"]
    return timed(client, requests[3:], cpu, warmup=0, headers={"If-None-Match": etag}, status=304)


def measure(
    base: str,
    token: str,
    trucks: list[int],
    rng: np.random.Generator,
    n: int,
    cpu: Any,
    skip_figures: bool = False,
) -> dict:
    now = datetime.now(UTC)
    bbox = box_bbox()

    def win(hours: float, k: int = 0) -> dict:
        """The window of ``hours`` up to now, its start ``k`` seconds earlier: a new
        question for the server's answer cache (the same hours, so the same work)."""
        since = now - timedelta(hours=hours, seconds=k)
        return {"since": since.isoformat(), "until": now.isoformat()}

    out: dict[str, dict] = {}
    with httpx.Client(
        base_url=base, headers={"Authorization": f"Bearer {token}"}, timeout=120
    ) as c:
        for label, hours in (("24 h", 24), ("7 d", 168), ("30 d", 720)):
            out[f"pieces, 20×20 km, {label}"] = timed(
                c,
                [("/api/v1/maps/pieces", {"bbox": bbox, **win(hours, k)}) for k in range(n + 3)],
                cpu,
            )
        same = [("/api/v1/maps/pieces", {"bbox": bbox, **win(24)})] * (n + 3)
        out["pieces, 20×20 km, 24 h, the same window again (answer cache)"] = timed(c, same, cpu)
        out["pieces, 20×20 km, 24 h, revalidated (If-None-Match: 304)"] = timed_304(c, same, cpu)
        for z, layers, what in (
            (10, None, "pieces"),
            (12, None, "pieces"),
            (12, "observations", "observation grid"),
            (14, None, "pieces+observations"),
        ):
            for label, hours in (("24 h", 24), ("7 d", 168)):
                extra = {"layers": layers} if layers else {}
                reqs = [
                    (f"/api/v1/maps/tiles/{zz}/{x}/{y}.mvt", {**win(hours, k), **extra})
                    for k, (zz, x, y) in enumerate(tiles_in_box(z, rng, n + 3))
                ]
                out[f"tile z{z} ({what}), {label}"] = timed(c, reqs, cpu)
        reqs = [
            (f"/api/v1/maps/tiles/{z}/{x}/{y}.mvt", win(24, k))
            for k, (z, x, y) in enumerate(tiles_in_box(16, rng, n + 3))
        ]
        out["tile z16 (raw observations), 24 h"] = timed(c, reqs, cpu)
        for label, hours in (("24 h", 24), ("7 d", 168), ("30 d", 720)):
            out[f"spots with treatment, 20×20 km, {label}"] = timed(
                c, [("/api/v1/maps/spots", {"bbox": bbox, **win(hours)})] * n, cpu
            )
        lon, lat = PROJ.inverse([-2000.0, 2000.0], [-2000.0, 2000.0])
        small = f"{lon[0]},{lat[0]},{lon[1]},{lat[1]}"
        out["observations, 4×4 km, 7 d, first page of 5000"] = timed(
            c, [("/api/v1/maps/observations", {"bbox": small, "limit": 5000, **win(168)})] * n, cpu
        )
        out["route package (20 km route, 24 h spots)"] = timed(
            c, [(f"/api/v1/routes/packages/{trucks[i % len(trucks)]}", {}) for i in range(n)], cpu
        )
        if skip_figures:
            return out
        # the figures' material (issue 18) reads the tally the refresh keeps; before it,
        # the first read analysed every run of the window: the first read is timed alone
        t0 = time.perf_counter()
        c.get("/api/v1/maps/figures", params=win(24), timeout=COLD_TIMEOUT_S).raise_for_status()
        out["fleet figures, 24 h, first read"] = {
            "n": 1,
            "cpu_ms": None,
            "p50_ms": round((time.perf_counter() - t0) * 1000, 1),
            "p95_ms": None,
            "max_ms": None,
            "mean_kb": None,
        }
        out["fleet figures, 24 h"] = timed(c, [("/api/v1/maps/figures", win(24))] * n, cpu)
    return out


def _write(results: dict[str, Any]) -> None:
    out = ROOT / "bench" / "maps" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stamp = results["started"][:19].replace("-", "").replace(":", "")
    (out / f"{stamp}.json").write_text(json.dumps(results, indent=2, default=str))


def _postmaster_pid(base_dir: Path) -> int:
    return int((base_dir / "pgdata" / "postmaster.pid").read_text().split()[0])


def measure_step(url: str, base_dir: Path, trucks: list[int], token: str, args: Any) -> dict:
    rng = np.random.default_rng(7)
    proc, base = serve(url)
    pm = _postmaster_pid(base_dir)
    load0 = os.getloadavg()
    try:
        timings = measure(
            base,
            token,
            trucks,
            rng,
            args.requests,
            lambda: server_cpu_s(proc.pid, pm),
            args.skip_figures,
        )
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    load1 = os.getloadavg()
    c = counts(url)
    print(
        f"\n### {c['observations']:,} observations (load average {load0[0]:.1f} → {load1[0]:.1f})\n"
    )
    print("| query | p50 ms | p95 ms | max ms | server CPU ms/request | mean kB |")
    print("|---|---:|---:|---:|---:|---:|")
    for k, v in timings.items():
        print(
            f"| {k} | {v['p50_ms']} | {v['p95_ms']} | {v['max_ms']} | {v['cpu_ms']} "
            f"| {v['mean_kb']} |"
        )
    print(json.dumps(c), flush=True)
    return {"load_average": [load0, load1], "counts": c, "timings": timings}


def _existing(url: str) -> tuple[list[int], str]:
    with psycopg.connect(libpq_conninfo(url)) as conn:
        trucks = [r[0] for r in conn.execute("SELECT id FROM trucks ORDER BY name")]
        (uid,) = conn.execute("SELECT id FROM users WHERE username = 'boss'").fetchone()
    return trucks, UserTokens(SECRET).issue(uid, "api", version=0)


def grow(
    url: str,
    lines: list,
    trucks: list[int],
    token: str,
    sizes: list[int],
    rng: np.random.Generator,
    base_dir: Path,
    args: Any,
    results: dict[str, Any],
) -> None:
    """Seed up to each size (from what the cluster holds), refresh, measure."""
    have = counts(url)["observations"]
    if have:  # a kept cluster grows with other runs than the ones it holds
        rng = np.random.default_rng([2010, have])
    for size in sizes:
        print(f"seeding to {size:,} observations ...", flush=True)
        seeded = seed(url, lines, trucks, size - have, rng) if size > have else {}
        have += seeded.get("observations", 0)
        print(f"  {seeded}", flush=True)
        refreshed = refresh(url)
        print(f"  {refreshed}", flush=True)
        step = measure_step(url, base_dir, trucks, token, args)
        results["steps"].append({"target": size, "seed": seeded, "refresh": refreshed, **step})
        _write(results)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--sizes", default="1000000,10000000", help="total observations per step")
    ap.add_argument("--requests", type=int, default=40, help="timed requests per query")
    ap.add_argument("--keep", action="store_true", help="keep the cluster (path printed)")
    ap.add_argument("--reuse", type=Path, help="measure again on a kept cluster (no seeding)")
    ap.add_argument(
        "--skip-figures",
        action="store_true",
        help="leave out the fleet figures (their first read analyses every run's material)",
    )
    ap.add_argument(
        "--grow",
        action="store_true",
        help="with --reuse: seed the kept cluster up to each of --sizes, measuring at each",
    )
    args = ap.parse_args()
    sizes = [int(v) for v in args.sizes.split(",")]
    rng = np.random.default_rng(2010)
    if args.reuse:
        base_dir = args.reuse
    else:
        base_dir = Path(tempfile.mkdtemp(prefix="fm-bench-maps-"))
        os.chmod(base_dir, 0o755)
    cluster = LocalCluster(base_dir, port=None, fast_unsafe=True)
    cluster.start()
    results: dict[str, Any] = {"started": datetime.now(UTC).isoformat(), "steps": []}
    url = cluster.url("bench")
    try:
        if args.reuse and args.grow:
            upgrade(url)
            trucks, token = _existing(url)
            lines = route_lines()
            grow(url, lines, trucks, token, sizes, rng, base_dir, args, results)
            return
        if args.reuse:
            upgrade(url)  # a cluster kept by older code gets the newer tables, filled
            refreshed = refresh(url)  # and what the refresh keeps (e.g. the material tally)
            print(f"  {refreshed}", flush=True)
            trucks, token = _existing(url)
            results["steps"].append(
                {
                    "reused": str(base_dir),
                    "refresh": refreshed,
                    **measure_step(url, base_dir, trucks, token, args),
                }
            )
            return
        create_database(cluster.url("postgres"), "bench")
        upgrade(url)
        lines, trucks, token = setup(url)
        grow(url, lines, trucks, token, sizes, rng, base_dir, args, results)
    finally:
        _write(results)
        if args.keep or args.reuse:
            cluster.stop(mode="fast")
            print(f"cluster kept at {base_dir} (--reuse {base_dir})")
        else:
            cluster.stop(mode="immediate")
            shutil.rmtree(base_dir, ignore_errors=True)


if __name__ == "__main__":
    main()
