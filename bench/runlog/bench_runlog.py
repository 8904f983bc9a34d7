"""Run-log read speed and scenario-library generation time.

    .venv/bin/python bench/runlog/bench_runlog.py [--rows 1000000] [--library]

Targets (issue 3): reading a 1 M-row sensors.csv takes a few seconds; the whole scenario
library (with calibration runs) generates in under a minute.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from edge_agent.runlog.sensors import SensorReader
from frictionlab.sim import generate_library

HEADER = "t,force_lat_n,acc_vert_ms2,acc_lat_ms2,acc_long_ms2"


def bench_read(rows: int, tmp: Path) -> float:
    t = 1_765_620_000.0 + np.arange(rows) * 0.004
    rng = np.random.default_rng(1)
    data = np.column_stack([t, -800 + rng.standard_normal((rows, 4))])
    path = tmp / "sensors.csv"
    np.savetxt(path, data, fmt="%.3f,%.2f,%.4f,%.4f,%.4f", header=HEADER, comments="")
    start = time.perf_counter()
    n = sum(len(b) for b in SensorReader(path).blocks())
    elapsed = time.perf_counter() - start
    assert n == rows
    return elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--library", action="store_true", help="also time the scenario library")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        s = bench_read(args.rows, tmp)
        print(
            f"| read sensors.csv | {args.rows:,} rows | {s:.2f} s | {args.rows / s:,.0f} rows/s |"
        )
        if args.library:
            start = time.perf_counter()
            dirs = generate_library(tmp / "library")
            s = time.perf_counter() - start
            print(f"| generate scenario library | {len(dirs)} runs + calibration | {s:.1f} s | |")


if __name__ == "__main__":
    main()
