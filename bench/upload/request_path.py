"""Server CPU per upload request, and where it goes, on the real request path.

Starts a throwaway PostGIS cluster and uvicorn (as ``run.py`` does), then sends
``--requests`` gzip ``upload-batch/2`` batches of ``--batch-size`` from ONE client, one at a
time, so the server's CPU per request is not mixed with queueing. Prints the server's and
the database's CPU per request (process trees, as run.py) and, with ``--py-spy``, the
server's on-CPU Python stacks (``py-spy record --gil``: samples of the thread holding the
GIL) summed by function, inclusive and by leaf.

Usage: ``.venv/bin/python bench/upload/request_path.py [--requests 200] [--py-spy]``.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).parent))

from run import (  # noqa: E402
    ROOT,
    CpuMeter,
    free_port,
    http_batches,
    migrated_database,
    start_py_spy,
    stop,
    tree_cpu_s,
    wait_healthy,
)

from domain.upload import UPLOAD_MEDIA_TYPES, columnar_from_v1  # noqa: E402
from domain.vocabulary import ApplicatorKind  # noqa: E402
from server.db import make_engine, make_session_factory  # noqa: E402
from server.localdb import LocalCluster  # noqa: E402
from server.schemas.trucks import TruckCreate  # noqa: E402
from server.services import partitions  # noqa: E402
from server.services.trucks import create_truck  # noqa: E402


def spy_summary(path: Path, top: int) -> str:
    """py-spy's collapsed stacks: the functions with most samples, inclusive and as leaf."""
    inclusive: collections.Counter[str] = collections.Counter()
    leaf: collections.Counter[str] = collections.Counter()
    total = 0
    for line in path.read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        count = int(n)
        total += count
        frames = [f.split(":")[0] + ")" if ":" in f else f for f in stack.split(";")]
        leaf[frames[-1]] += count
        for f in set(frames):
            inclusive[f] += count
    out = [f"{total} samples holding the GIL", "", "| inclusive | leaf | function |"]
    out.append("| ---: | ---: | --- |")
    for name, hits in inclusive.most_common(top):
        out.append(f"| {hits / total:.0%} | {leaf[name] / total:.0%} | `{name}` |")
    out += ["", "| leaf | function |", "| ---: | --- |"]
    for name, hits in leaf.most_common(top):
        out.append(f"| {hits / total:.0%} | `{name}` |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--batch-size", type=int, default=500)
    ap.add_argument("--format", choices=("1", "2"), default="2")
    ap.add_argument("--py-spy", action="store_true")
    ap.add_argument("--top", type=int, default=40)
    args = ap.parse_args()
    media_type = UPLOAD_MEDIA_TYPES[f"upload-batch/{args.format}"]
    as_wire = columnar_from_v1 if args.format == "2" else (lambda b: b)
    base_dir = Path(tempfile.mkdtemp(prefix="fm-reqpath-"))
    os.chmod(base_dir, 0o755)
    cluster = LocalCluster(base_dir, port=None)
    proc: subprocess.Popen[bytes] | None = None
    try:
        url = migrated_database(cluster)
        engine = make_engine(url, pool_size=1)
        session = make_session_factory(engine)()
        spec = TruckCreate(
            name="path-0", applicator_kind=ApplicatorKind.ZERO_VELOCITY, wheel_to_applicator_m=3.0
        )
        token = create_truck(session, spec).token
        session.close()
        start = datetime.now(UTC) - timedelta(days=1)
        partitions.create_months(engine, partitions.months_between(start, datetime.now(UTC)))
        engine.dispose()
        warmup = 20
        batches = http_batches(0, warmup + args.requests, args.batch_size, start)
        bodies = [gzip.compress(json.dumps(as_wire(b)).encode(), 6) for b in batches]

        port = free_port()
        env = {**os.environ, "DATABASE_URL": url, "FRICTIONMAP_SECRET_KEY": "bench",
               "FRICTIONMAP_MAP_REFRESH_INTERVAL_S": "0"}  # fmt: skip
        cmd = [sys.executable, "-m", "uvicorn", "server.app:create_app", "--factory",
               "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning",
               "--no-access-log"]  # fmt: skip
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
        base = f"http://127.0.0.1:{port}"
        wait_healthy(base, proc)
        headers = {"Authorization": f"Bearer {token}", "Content-Type": media_type,
                   "Content-Encoding": "gzip"}  # fmt: skip
        postmaster = int((cluster.pgdata / "postmaster.pid").read_text().split()[0])
        with httpx.Client(base_url=base, headers=headers, timeout=60) as client:
            for body in bodies[:warmup]:
                client.post("/api/v1/uploads", content=body).raise_for_status()
            spy_out = Path(tempfile.gettempdir()) / f"fm-reqpath-spy-{os.getpid()}.txt"
            spy = start_py_spy(proc.pid, spy_out, rate=500, gil=True) if args.py_spy else None
            load = os.getloadavg()[0]
            server_before = tree_cpu_s(proc.pid)
            t0 = time.perf_counter()
            with CpuMeter(postmaster) as meter:
                for body in bodies[warmup:]:
                    client.post("/api/v1/uploads", content=body).raise_for_status()
            wall = time.perf_counter() - t0
            server_s = tree_cpu_s(proc.pid) - server_before
        n = args.requests
        print(
            f"{n} requests of {args.batch_size} (format {args.format}), one at a time, load "
            f"{load:.1f} → {os.getloadavg()[0]:.1f}: wall {wall / n * 1e3:.2f} ms/request, "
            f"server CPU {server_s / n * 1e3:.2f} ms/request "
            f"({server_s / n / args.batch_size * 1e6:.1f} µs/obs), database CPU "
            f"{meter.used['database'] / n * 1e3:.2f} ms/request"
        )
        if spy is not None:
            spy.send_signal(signal.SIGINT)
            spy.wait(timeout=60)
            print(spy_summary(spy_out, args.top))
            print(f"(py-spy's collapsed stacks: {spy_out})")
    finally:
        stop(proc, cluster, base_dir)


if __name__ == "__main__":
    main()
