"""Benchmark of the friction estimator: replay speed and per-sample step() time.

    .venv/bin/python bench/estimator/bench_estimator.py --out docs/validation/bench.md

Writes a synthetic run of ``--minutes`` at 250 Hz (friction wheel over asphalt with
ice patches, 1.6 Hz and 10 Hz road resonances), then measures on one core:

* ``edge-agent replay`` end to end (read sensors.csv, estimate, write mu.csv and
  events.csv): seconds of run per second of wall clock, per method;
* the estimator alone on in-memory arrays (the batch path);
* ``FrictionEstimator.step()`` one sample at a time: p50 / p99 / max per call, the
  number that matters for the 4 ms a 250 Hz loop allows.

Targets (issue 4): replay >= 1000x real time; step() well under 4 ms.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import signal

from domain.vocabulary import ApplicatorKind
from edge_agent.estimator import METHODS, make_estimator
from edge_agent.replay import replay_run
from edge_agent.runlog import ApplicatorMeta, RunMeta, RunWriter, SensorBlock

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


def meta() -> RunMeta:
    return RunMeta(
        truck_id="bench",
        sample_rate_hz=RATE_HZ,
        wheel_to_applicator_m=6.0,
        vertical_load_n=900.0,
        slip_angle_deg=6.0,
        applicator=ApplicatorMeta(ApplicatorKind.ZERO_VELOCITY, 0.25),
    )


def step_times_us(method: str, block: SensorBlock, n: int) -> np.ndarray:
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
    clock = time.perf_counter_ns
    step = est.step
    for k, (t, f, av, al, alo) in enumerate(zip(*cols, strict=True)):
        c0 = clock()
        step(t, f, av, al, alo)
        out[k] = clock() - c0
    return out / 1000.0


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
        for method in METHODS:
            t0 = time.perf_counter()
            summary = replay_run(run_dir, Path(tmp) / f"out-{method}", method=method)
            replay_s = time.perf_counter() - t0
            est = make_estimator(method, meta(), None)
            t0 = time.perf_counter()
            est.run(block.t, block.force_lat_n, block.acc_vert_ms2, block.acc_lat_ms2)
            batch_s = time.perf_counter() - t0
            st = step_times_us(method, block, min(args.step_samples, len(block)))
            rows.append(
                (
                    method,
                    duration_s / replay_s,
                    duration_s / batch_s,
                    np.percentile(st, 50),
                    np.percentile(st, 99),
                    st.max(),
                    summary.samples,
                )
            )
            print(rows[-1], flush=True)
    lines = [
        f"Synthetic run of {args.minutes:g} min at 250 Hz ({len(block)} samples); "
        f"{platform.machine()}, Python {platform.python_version()}, one core.",
        "",
        "| method | replay (x real time) | estimator only (x real time) | step() p50 [us] "
        "| step() p99 [us] | step() max [us] |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for m, rep, bat, p50, p99, mx, _n in rows:
        lines.append(f"| {m} | {rep:.0f} | {bat:.0f} | {p50:.1f} | {p99:.1f} | {mx:.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
