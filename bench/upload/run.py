"""Upload benchmark: 4 trucks POSTing 500-observation batches over HTTP vs raw COPY.

Starts a throwaway PostGIS cluster (durable settings unless ``--unsafe-fast``), migrates
it, makes the trucks, serves the app with uvicorn in a subprocess, and then measures in
the same run, into the same ``observations`` table:

1. raw COPY: ``--uploaders`` connections each COPYing 500-row batches, pre-formatted in
   the server's own binary COPY format, one transaction per batch (the database's own
   ceiling for this table and its indexes);
2. HTTP: ``--uploaders`` threads each POSTing pre-serialised batches (gzip by default)
   to ``/api/v1/uploads`` with their truck's token, one request at a time, in
   ``upload-batch/2`` (columnar, the default) or ``upload-batch/1`` (``--format 1``).

Usage: ``.venv/bin/python bench/upload/run.py [--batches 60] [--workers 1] [--format 2]``.
The 1-minute load average is recorded before and after (the machine may be shared).
Prints a Markdown results table and writes ``bench/upload/results/<stamp>.json``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import numpy as np
import psycopg

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from domain.upload import UPLOAD_MEDIA_TYPES, UploadBatch, columnar_from_v1  # noqa: E402
from domain.vocabulary import ApplicatorKind  # noqa: E402
from server.db import libpq_conninfo, make_engine, make_session_factory  # noqa: E402
from server.localdb import LocalCluster  # noqa: E402
from server.migrate import upgrade  # noqa: E402
from server.schemas.trucks import TruckCreate  # noqa: E402
from server.services import partitions  # noqa: E402
from server.services.copy_format import OBSERVATION_COLUMNS, observation_rows  # noqa: E402
from server.services.trucks import create_truck  # noqa: E402

_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def _proc_cpu_s(pid: int, children: bool) -> float:
    """CPU seconds of ``pid`` (user+system), plus its reaped children's when asked."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return 0.0
    used = int(fields[11]) + int(fields[12])  # utime, stime
    if children:
        used += int(fields[13]) + int(fields[14])  # cutime, cstime
    return used * _TICK_S


def tree_cpu_s(root: int) -> float:
    """CPU seconds used by ``root`` and every descendant, live or exited (and reaped)."""
    kids: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
        kids.setdefault(ppid, []).append(int(stat.parent.name))
    total, todo = 0.0, [root]
    while todo:
        pid = todo.pop()
        total += _proc_cpu_s(pid, children=True)
        todo.extend(kids.get(pid, []))
    return total


@dataclass
class CpuMeter:
    """CPU seconds spent by the database, the server and this client during a phase."""

    postmaster: int
    server: int | None = None
    used: dict[str, float] = field(default_factory=dict)

    def sample(self) -> dict[str, float]:
        out = {"database": tree_cpu_s(self.postmaster), "client": time.process_time()}
        if self.server is not None:
            out["server"] = tree_cpu_s(self.server)
        return out

    def __enter__(self) -> CpuMeter:
        self._start = self.sample()
        return self

    def __exit__(self, *exc: object) -> None:
        end = self.sample()
        self.used = {k: end[k] - self._start[k] for k in end}


@dataclass
class Phase:
    name: str
    observations: int = 0
    seconds: float = 0.0
    latencies_s: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    cpu_s: dict[str, float] = field(default_factory=dict)

    def cpu_us_per_obs(self) -> float:
        return sum(self.cpu_s.values()) / self.observations * 1e6 if self.observations else 0.0

    @property
    def obs_per_s(self) -> float:
        return self.observations / self.seconds if self.seconds else 0.0

    def pct_ms(self, q: float) -> float:
        return float(np.percentile(self.latencies_s, q) * 1000) if self.latencies_s else 0.0


def observations(rng: np.random.Generator, start: datetime, n: int) -> list[dict]:
    """``n`` observations at 10 Hz from ``start``: a truck heading north at 11 m/s."""
    mu = np.clip(0.5 + 0.15 * rng.standard_normal(n), 0.05, 1.2)
    lat0, lon0 = 44.9 + rng.uniform(0, 0.1), -93.3 + rng.uniform(0, 0.1)
    out = []
    for i in range(n):
        t = start + timedelta(milliseconds=100 * i)
        out.append(
            {
                "t": t.isoformat(),
                "fix_time": (t - timedelta(milliseconds=40)).isoformat(),
                "lat": lat0 + 1e-5 * i,
                "lon": lon0,
                "mu": round(float(mu[i]), 4),
                "speed_mps": 11.0,
                "heading_deg": 0.0,
                "applicator_on": bool(mu[i] < 0.4),
                "applicator_reason": "friction" if mu[i] < 0.4 else "none",
                "quality": ["calibrated"],
            }
        )
    return out


def http_batches(seed: int, n_batches: int, size: int, start: datetime) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [
        {
            "batch_id": str(uuid.uuid4()),
            "run_id": f"bench-{seed}",
            "calibration_id": "bench",
            "observations": observations(rng, start + timedelta(milliseconds=100 * size * b), size),
            "events": [],
        }
        for b in range(n_batches)
    ]


def copy_data(run_id: int, truck_id: int, batch: dict) -> bytes:
    """The binary COPY stream the server writes for ``batch``, formatted before timing."""
    rows = observation_rows(UploadBatch.model_validate(batch))
    return rows.copy_data(run_id, truck_id, datetime.now(UTC))


COPY_SQL = f"COPY observations ({OBSERVATION_COLUMNS}) FROM STDIN (FORMAT BINARY)"


def run_copy(conninfo: str, payloads: list[list[bytes]], rows_per_payload: int) -> Phase:
    phase = Phase("raw COPY")

    def worker(rows: list[bytes]) -> None:
        with psycopg.connect(conninfo) as conn:
            for data in rows:
                t0 = time.perf_counter()
                with conn.cursor() as cur, cur.copy(COPY_SQL) as copy:
                    copy.write(data)
                conn.commit()
                phase.latencies_s.append(time.perf_counter() - t0)

    threads = [threading.Thread(target=worker, args=(p,)) for p in payloads]
    t0 = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    phase.seconds = time.perf_counter() - t0
    phase.observations = sum(len(p) for p in payloads) * rows_per_payload
    return phase


def run_http(
    base: str, tokens: list[str], payloads: list[list[bytes]], use_gzip: bool, media_type: str
) -> Phase:
    phase = Phase("HTTP upload")
    lock = threading.Lock()

    def worker(token: str, bodies: list[bytes]) -> None:
        headers = {"Authorization": f"Bearer {token}", "Content-Type": media_type}
        if use_gzip:
            headers["Content-Encoding"] = "gzip"
        with httpx.Client(base_url=base, headers=headers, timeout=60) as client:
            for data in bodies:
                t0 = time.perf_counter()
                r = client.post("/api/v1/uploads", content=data)
                dt = time.perf_counter() - t0
                with lock:
                    if r.status_code == 201:
                        phase.latencies_s.append(dt)
                        phase.observations += r.json()["observations_stored"]
                    else:
                        phase.errors.append(f"{r.status_code} {r.text[:200]}")

    threads = [threading.Thread(target=worker, args=a) for a in zip(tokens, payloads, strict=True)]
    t0 = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    phase.seconds = time.perf_counter() - t0
    return phase


SPY_STAGES = (
    ("upload-batch/2 checks and COPY rows (numpy)", ("columnar.py",)),
    ("upload-batch/1 checks (pydantic) and COPY rows", ("_parse (", "copy_format.py")),
    ("gunzip and body reading", ("server/services/body.py", "gzip.py", "zlib")),
    ("database driver (psycopg, statements, COPY)", ("psycopg",)),
    ("SQLAlchemy session, auth query", ("sqlalchemy", "auth.py")),
    ("web stack (uvicorn, starlette, FastAPI, pydantic response)", ("uvicorn", "h11",
     "httptools", "starlette", "fastapi", "anyio", "asyncio", "pydantic")),
)  # fmt: skip
"""Where the server's samples fall: the first stage (in this order) a stack's frames name."""


def start_py_spy(
    pid: int, out: Path, rate: int = 250, gil: bool = False
) -> subprocess.Popen[bytes]:
    """py-spy sampling ``pid`` into ``out`` (collapsed stacks); ``gil``: only the thread
    holding the GIL (its Python CPU time, roughly)."""
    spy = str(Path(sys.executable).parent / "py-spy")
    cmd = [spy, "record", "--pid", str(pid), "--format", "raw", "--rate", str(rate),
           "--output", str(out), "--nonblocking", *(["--gil"] if gil else [])]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)  # let it attach
    return proc


def spy_table(path: Path) -> str:
    """py-spy's collapsed stacks summed by ``SPY_STAGES`` (share of the busy samples)."""
    counts: dict[str, int] = {}
    for line in path.read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        stage = next((name for name, keys in SPY_STAGES if any(k in stack for k in keys)), "other")
        counts[stage] = counts.get(stage, 0) + int(n)
    total = sum(counts.values()) or 1
    rows = [f"| {k} | {v / total:.0%} |" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])]
    return "\n".join(["| server stage (py-spy samples) | share |", "| --- | ---: |", *rows])


def migrated_database(cluster: LocalCluster) -> str:
    """Start ``cluster``, make the ``bench`` database at the latest migration: its URL."""
    cluster.start()
    cluster.create_database("bench")
    url = cluster.url("bench")
    upgrade(url)
    return url


def stop(proc: subprocess.Popen[bytes] | None, cluster: LocalCluster, base_dir: Path) -> None:
    """End the server (if started) and the cluster, and remove the cluster's files."""
    if proc is not None:
        proc.terminate()
        proc.wait(timeout=20)
    cluster.stop(mode="immediate")
    shutil.rmtree(base_dir, ignore_errors=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_healthy(base: str, proc: subprocess.Popen[bytes], timeout_s: float = 240) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"uvicorn exited with {proc.returncode}")
        try:
            if httpx.get(base + "/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise RuntimeError("server did not become healthy")


def table(rows: list[Phase], ratio: float, load_before: float) -> str:
    out = [
        "| path | observations | seconds | obs/s | p50 ms | p99 ms "
        "| CPU µs/obs (db + server + client) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for p in rows:
        parts = " + ".join(
            f"{p.cpu_s.get(k, 0.0) / p.observations * 1e6:.0f}"
            for k in ("database", "server", "client")
        )
        out.append(
            f"| {p.name} | {p.observations} | {p.seconds:.2f} | {p.obs_per_s:,.0f} | "
            f"{p.pct_ms(50):.1f} | {p.pct_ms(99):.1f} | {p.cpu_us_per_obs():.0f} ({parts}) |"
        )
    load = f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after"
    out.append(f"\nHTTP / raw COPY = {ratio:.2f}; 1-min load average {load}")
    return "\n".join(out)


def main() -> None:  # noqa: C901 - a linear script
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--uploaders", type=int, default=4)
    ap.add_argument("--batch-size", type=int, default=500)
    ap.add_argument("--batches", type=int, default=60, help="timed batches per uploader")
    ap.add_argument("--warmup", type=int, default=5, help="untimed HTTP batches per uploader")
    ap.add_argument("--workers", type=int, default=1, help="uvicorn worker processes")
    ap.add_argument("--no-gzip", action="store_true", help="send plain JSON bodies")
    ap.add_argument("--unsafe-fast", action="store_true", help="fsync=off (not durable)")
    ap.add_argument("--format", choices=("1", "2"), default="2", help="upload-batch/N")
    ap.add_argument("--py-spy", action="store_true", help="sample the server (py-spy)")
    ap.add_argument(
        "--map-worker",
        action="store_true",
        help="keep the server's in-process map-refresh thread on (it then refreshes the "
        "raw-COPY phase's runs during the HTTP phase, on the server's CPU)",
    )
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    media_type = UPLOAD_MEDIA_TYPES[f"upload-batch/{args.format}"]
    as_wire = columnar_from_v1 if args.format == "2" else (lambda b: b)

    base_dir = Path(tempfile.mkdtemp(prefix="fm-bench-"))
    os.chmod(base_dir, 0o755)
    cluster = LocalCluster(base_dir, port=None, fast_unsafe=args.unsafe_fast)
    proc: subprocess.Popen[bytes] | None = None
    try:
        url = migrated_database(cluster)
        engine = make_engine(url, pool_size=2)
        session = make_session_factory(engine)()
        tokens, truck_ids = [], []
        for i in range(args.uploaders):
            spec = TruckCreate(
                name=f"bench-{i}",
                applicator_kind=ApplicatorKind.ZERO_VELOCITY,
                wheel_to_applicator_m=3.0,
            )
            created = create_truck(session, spec)
            tokens.append(created.token)
            truck_ids.append(created.id)
        start = datetime.now(UTC) - timedelta(days=1)
        partitions.create_months(engine, partitions.months_between(start, datetime.now(UTC)))

        # raw COPY into runs of their own (same table, same indexes, same row shape)
        copy_payloads = []
        with psycopg.connect(libpq_conninfo(url), autocommit=True) as conn:
            for i, truck_id in enumerate(truck_ids):
                run = conn.execute(
                    "INSERT INTO runs (truck_id, client_run_id) VALUES (%s, %s) RETURNING id",
                    (truck_id, f"copy-{i}"),
                ).fetchone()
                assert run is not None
                batches = http_batches(1000 + i, args.batches, args.batch_size, start)
                copy_payloads.append([copy_data(run[0], truck_id, b) for b in batches])

        encode = (lambda b: b) if args.no_gzip else (lambda b: gzip.compress(b, 6))
        warm, timed = [], []
        for i in range(args.uploaders):
            batches = http_batches(i, args.warmup + args.batches, args.batch_size, start)
            bodies = [encode(json.dumps(as_wire(b)).encode()) for b in batches]
            warm.append(bodies[: args.warmup])
            timed.append(bodies[args.warmup :])
        session.close()
        engine.dispose()

        postmaster = int((cluster.pgdata / "postmaster.pid").read_text().split()[0])
        with CpuMeter(postmaster) as meter:
            copy_phase = run_copy(libpq_conninfo(url), copy_payloads, args.batch_size)
        copy_phase.cpu_s = meter.used

        port = free_port()
        env = {**os.environ, "DATABASE_URL": url, "FRICTIONMAP_SECRET_KEY": "bench"}
        if not args.map_worker:  # the map is refreshed on read (or by a worker elsewhere)
            env["FRICTIONMAP_MAP_REFRESH_INTERVAL_S"] = "0"
        cmd = [
            sys.executable, "-m", "uvicorn", "server.app:create_app", "--factory",
            "--host", "127.0.0.1", "--port", str(port), "--workers", str(args.workers),
            "--log-level", "warning", "--no-access-log",
        ]  # fmt: skip
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
        base = f"http://127.0.0.1:{port}"
        wait_healthy(base, proc)
        run_http(base, tokens, warm, not args.no_gzip, media_type)
        spy_out = Path(tempfile.gettempdir()) / f"fm-bench-spy-{os.getpid()}.txt"
        spy = start_py_spy(proc.pid, spy_out) if args.py_spy else None
        with CpuMeter(postmaster, proc.pid) as meter:
            http_phase = run_http(base, tokens, timed, not args.no_gzip, media_type)
        http_phase.cpu_s = meter.used
        if spy is not None:
            spy.send_signal(signal.SIGINT)
            spy.wait(timeout=60)
            print(spy_table(spy_out))
            print(f"(py-spy's collapsed stacks: {spy_out})")

        ratio = http_phase.obs_per_s / copy_phase.obs_per_s if copy_phase.obs_per_s else 0.0
        print(table([copy_phase, http_phase], ratio, load_before))
        if http_phase.errors:
            print(f"{len(http_phase.errors)} failed uploads, first: {http_phase.errors[0]}")
        result = {
            "when": datetime.now(UTC).isoformat(timespec="seconds"),
            "args": vars(args),
            "cpus": os.cpu_count(),
            "phases": {
                p.name: {
                    "observations": p.observations,
                    "seconds": round(p.seconds, 3),
                    "obs_per_s": round(p.obs_per_s),
                    "p50_ms": round(p.pct_ms(50), 1),
                    "p99_ms": round(p.pct_ms(99), 1),
                    "mean_ms": round(statistics.fmean(p.latencies_s) * 1000, 1)
                    if p.latencies_s
                    else None,
                    "errors": len(p.errors),
                    "cpu_s": {k: round(v, 3) for k, v in p.cpu_s.items()},
                    "cpu_us_per_obs": round(p.cpu_us_per_obs(), 1),
                }
                for p in (copy_phase, http_phase)
            },
            "http_over_copy": round(ratio, 3),
            "load_average_1min_at_start": round(load_before, 2),
            "load_average_1min_at_end": round(os.getloadavg()[0], 2),
        }
        out_dir = Path(__file__).parent / "results"
        out_dir.mkdir(exist_ok=True)
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        (out_dir / f"{stamp}.json").write_text(json.dumps(result, indent=2) + "\n")
    finally:
        stop(proc, cluster, base_dir)


if __name__ == "__main__":
    main()
