"""Where the server's time goes per upload, stage by stage, in-process (no database, no HTTP).

For one batch of ``--batch-size`` observations (the bench's), in each format: gunzip, parse
and check (pydantic for ``upload-batch/1``, orjson + numpy for ``/2``), the content digest,
and the binary COPY stream. CPU time per stage (``time.process_time``, median of
``--repeat``), in µs per observation. What the HTTP benchmark (run.py) measures beyond
these is the web stack (uvicorn, FastAPI, auth) and the database round trips.

Usage: ``.venv/bin/python bench/upload/profile.py [--batch-size 500] [--repeat 200]``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import statistics
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from run import http_batches  # noqa: E402

from domain.upload import UploadBatch, columnar_from_v1  # noqa: E402
from server.services.columnar import parse_v2  # noqa: E402
from server.services.copy_format import prepare_v1  # noqa: E402


def cpu_us(fn: Callable[[], object], repeat: int) -> float:
    """Median CPU µs of one call of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.process_time_ns()
        fn()
        times.append((time.process_time_ns() - t0) / 1000)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--batch-size", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args()
    now = datetime.now(UTC)
    [batch] = http_batches(7, 1, args.batch_size, now - timedelta(hours=1))
    n, rx, tol = args.batch_size, now, 60.0
    v1 = json.dumps(batch).encode()
    v2 = json.dumps(columnar_from_v1(batch)).encode()
    gz1, gz2 = gzip.compress(v1, 6), gzip.compress(v2, 6)

    def check_v1() -> object:
        return UploadBatch.model_validate_json(v1, context={"received_at": rx})

    validated = UploadBatch.model_validate_json(v1, context={"received_at": rx})
    prepared_v1 = prepare_v1(validated, rx, tol)
    prepared_v2 = parse_v2(v2, rx, tol)
    assert prepared_v1.digest == prepared_v2.digest
    assert prepared_v1.copy_rows(1, 1, rx) == prepared_v2.copy_rows(1, 1, rx)
    stages = {
        "upload-batch/1": {
            "gunzip": lambda: gzip.decompress(gz1),
            "parse + check (pydantic)": check_v1,
            "rows + digest": lambda: prepare_v1(validated, rx, tol),
            "COPY stream": lambda: prepared_v1.copy_rows(1, 1, rx),
        },
        "upload-batch/2": {
            "gunzip": lambda: gzip.decompress(gz2),
            "parse + check + digest (orjson, numpy)": lambda: parse_v2(v2, rx, tol),
            "COPY stream": lambda: prepared_v2.copy_rows(1, 1, rx),
        },
    }
    print(f"| format | stage | CPU µs per batch of {n} | µs/obs |")
    print("| --- | --- | ---: | ---: |")
    for fmt, fns in stages.items():
        total = 0.0
        for name, fn in fns.items():
            us = cpu_us(fn, args.repeat)
            total += us
            print(f"| {fmt} | {name} | {us:,.0f} | {us / n:.2f} |")
        print(f"| {fmt} | **total** | {total:,.0f} | {total / n:.2f} |")
    print(
        f"\nbody sizes: v1 {len(v1):,} B ({len(gz1):,} gzip), v2 {len(v2):,} B ({len(gz2):,} gzip)"
    )


if __name__ == "__main__":
    main()
