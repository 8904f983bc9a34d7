"""Per-sample cost of the agent's 250 Hz path (estimator, controller, recorder, observation).

    .venv/bin/python bench/agent/bench_agent_loop.py --seconds 120

Drives an :class:`edge_agent.runtime.agent.Agent` sample by sample over a synthetic 25 mph
drive with ice patches and a treatment segment (the same synthetic truck as the runtime
tests), and prints p50 / p99 / max microseconds per sample, and the cost of the 1 s outbox
put. Target: the whole path well under the 4 ms a 250 Hz loop allows.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.edge_agent.test_runtime import rig  # noqa: E402
from tests.edge_agent.test_runtime_data import Drive, package  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=120.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        speed = 25 * 0.44704
        length = speed * args.seconds
        ice = [(a, a + 30.0) for a in np.arange(100.0, length - 50, 250.0)]
        r = rig(Path(tmp), package(segments=[(60.0, 80.0)], length_m=length))
        d = Drive(speed_mps=speed, duration_s=args.seconds, ice_m=ice)
        samples, fixes = d.samples(), d.nmea()
        per_sample = np.empty(len(samples))
        cpu = np.empty(len(samples))
        flushes = []
        for i, x in enumerate(samples):
            while fixes and fixes[0][0] <= x.t:
                r.agent.on_nmea(fixes.pop(0)[1])
            t0, c0 = time.perf_counter(), time.thread_time()
            r.agent.on_samples([x])
            per_sample[i] = time.perf_counter() - t0
            cpu[i] = time.thread_time() - c0
            if i % 250 == 249:
                t1 = time.perf_counter()
                r.agent.flush()
                flushes.append(time.perf_counter() - t1)
        us, cpu_us = per_sample * 1e6, cpu * 1e6
        fl = np.array(flushes) * 1e3
        load = os.getloadavg()[0]
        print("| samples | clock | p50 us | p99 us | max us |")
        print("| ---: | --- | ---: | ---: | ---: |")
        for name, v in (("wall", us), ("thread CPU", cpu_us)):
            print(
                f"| {len(v)} | {name} | {np.percentile(v, 50):.0f} | {np.percentile(v, 99):.0f} "
                f"| {v.max():.0f} |"
            )
        print(
            f"outbox put + log flush once a second: p50 {np.percentile(fl, 50):.1f} ms, "
            f"p99 {np.percentile(fl, 99):.1f} ms; load average {load:.1f} on "
            f"{os.cpu_count()} cores"
        )
        ctl = r.agent.controller
        print(f"patches {ctl.patches}, untreated {ctl.untreated_m:.1f} m")


if __name__ == "__main__":
    main()
