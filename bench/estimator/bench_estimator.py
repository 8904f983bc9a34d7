"""Benchmark of the friction estimator: replay speed and per-sample step() time.

    .venv/bin/python bench/estimator/bench_estimator.py --out docs/validation/bench.md

Writes a synthetic run of ``--minutes`` at 250 Hz (friction wheel over asphalt with
ice patches, 1.6 Hz and 10 Hz road resonances) with 1 Hz GPS, then measures on one core:

* ``edge-agent replay`` end to end (read sensors.csv, estimate, write mu.csv and
  events.csv): seconds of run per second of wall clock, per method;
* the estimator alone on in-memory arrays (the batch path);
* ``FrictionEstimator.step()`` one sample at a time: p50 / p99 per call in thread CPU
  time (what the code costs) and p99 / max in wall time (what a loaded machine adds),
  the number that matters for the 4 ms a 250 Hz loop allows.

Wall-clock figures depend on what else runs on the machine; CPU-time figures much less.

Targets (issue 4): replay >= 1000x real time; step() well under 4 ms.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import signal

from domain.vocabulary import ApplicatorKind
from edge_agent.estimator import METHODS, make_estimator
from edge_agent.gps.nmea import nmea_checksum
from edge_agent.runlog import ApplicatorMeta, RunMeta, RunWriter, SensorBlock
from frictionlab.replay import replay_run

RATE_HZ = 250.0
T0 = 1_765_620_000.0


def synthetic(minutes: float, seed: int = 0) -> SensorBlock:
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * RATE_HZ)
    s = np.arange(n) / RATE_HZ
    b1, a1 = signal.butter(2, [1.0, 2.0], btype="band", fs=RATE_HZ)
    b2, a2 = signal.butter(2, [8.0, 12.0], btype="band", fs=RATE_HZ)
    z = 3 * signal.lfilter(b1, a1, rng.normal(size=n)) + 2 * signal.lfilter(
        b2, a2, rng.normal(size=n)
    )
    mu = np.where((s % 60.0) > 50.0, 0.2, 0.85)  # a 10 s ice patch every minute
    acc_lat = 1.5 * np.sin(2 * np.pi * 0.3 * s)
    force = -(mu * 900.0 * (1 + 0.08 * z) + 20 * acc_lat) + 5 * rng.normal(size=n)
    return SensorBlock(
        t=np.round(T0 + s, 3),
        force_lat_n=np.round(force, 2),
        acc_vert_ms2=np.round(1.5 * np.roll(z, -2) + 0.05 * rng.normal(size=n), 4),
        acc_lat_ms2=np.round(acc_lat + 0.02 * rng.normal(size=n), 4),
        acc_long_ms2=np.round(0.3 * np.sin(2 * np.pi * 0.05 * s), 4),
    )


def nmea(t0: float, seconds: int) -> list[str]:
    """RMC + GGA at 1 Hz, 25 km/h north (the replay interpolates positions from them)."""
    out = []
    for k in range(seconds):
        d = dt.datetime.fromtimestamp(t0 + k, tz=dt.UTC)
        hms = d.strftime("%H%M%S") + ".00"
        lat = 44.97 + k * 6.2e-5
        la = f"{int(lat):02d}{(lat % 1) * 60:07.4f}"
        rmc = f"GPRMC,{hms},A,{la},N,09312.0000,W,13.5,0.0,{d.strftime('%d%m%y')},,,A"
        gga = f"GPGGA,{hms},{la},N,09312.0000,W,1,08,0.9,280.0,M,-30.0,M,,"
        out += [f"${b}*{nmea_checksum(b):02X}" for b in (rmc, gga)]
    return out


def meta() -> RunMeta:
    return RunMeta(
        truck_id="bench",
        sample_rate_hz=RATE_HZ,
        wheel_to_applicator_m=6.0,
        vertical_load_n=900.0,
        slip_angle_deg=6.0,
        applicator=ApplicatorMeta(ApplicatorKind.ZERO_VELOCITY, 0.25),
    )


def step_times_us(method: str, block: SensorBlock, n: int, cpu: bool) -> np.ndarray:
    est = make_estimator(method, meta(), None)
    cols = [
        c[:n].tolist()
        for c in (
            block.t,
            block.force_lat_n,
            block.acc_vert_ms2,
            block.acc_lat_ms2,
            block.acc_long_ms2,
        )
    ]
    out = np.empty(n)
    clock = time.thread_time_ns if cpu else time.perf_counter_ns
    step = est.step
    for k, (t, f, av, al, alo) in enumerate(zip(*cols, strict=True)):
        c0 = clock()
        step(t, f, av, al, alo)
        out[k] = clock() - c0
    return out / 1000.0


def _import_cpu_s() -> float:
    """CPU seconds a fresh interpreter spends importing the estimator (numba included)."""
    code = (
        "import time; t = time.process_time(); import edge_agent.estimator; "
        "print(time.process_time() - t)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--step-samples", type=int, default=25_000)
    ap.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    args = ap.parse_args()
    block = synthetic(args.minutes)
    duration_s = len(block) / RATE_HZ
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        with RunWriter(run_dir, meta()) as w:
            w.sensors.write_block(block)
            w.gps.write_all(nmea(T0, int(duration_s)))
        first_use_s = _import_cpu_s()
        for method in METHODS:
            summary = replay_run(run_dir, Path(tmp) / f"out-{method}", method=method)
            est = make_estimator(method, meta(), None)
            t0 = time.process_time()
            est.run(block.t, block.force_lat_n, block.acc_vert_ms2, block.acc_lat_ms2)
            batch_s = time.process_time() - t0
            n_step = min(args.step_samples, len(block))
            st_cpu = step_times_us(method, block, n_step, cpu=True)
            st_wall = step_times_us(method, block, n_step, cpu=False)
            rows.append(
                (
                    method,
                    summary.cpu_real_time_factor,
                    summary.real_time_factor,
                    duration_s / batch_s,
                    np.percentile(st_cpu, 50),
                    np.percentile(st_cpu, 99),
                    np.percentile(st_wall, 99),
                    st_wall.max(),
                )
            )
            print(rows[-1], flush=True)
    lines = [
        f"Synthetic run of {args.minutes:g} min at 250 Hz ({len(block)} samples); "
        f"{platform.machine()}, Python {platform.python_version()}, one core.",
        "",
        f"Load average while measuring: {os.getloadavg()[0]:.1f} (2 cores, shared).",
        "",
        f"Importing the estimator in a fresh process (numba loads the compiled loops from "
        f"its cache; the first import after installing compiles them): {first_use_s:.2f} s "
        "CPU, paid once when the agent starts and not in the figures below.",
        "",
        "| method | replay, x real time (CPU) | replay, x real time (wall) "
        "| estimator only, x real time (CPU) | step() p50 CPU [us] | step() p99 CPU [us] "
        "| step() p99 wall [us] | step() max wall [us] |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for m, rep_cpu, rep_wall, bat, p50, p99, p99w, mx in rows:
        lines.append(
            f"| {m} | {rep_cpu:.0f} | {rep_wall:.0f} | {bat:.0f} | {p50:.1f} | {p99:.1f} "
            f"| {p99w:.0f} | {mx:.0f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
