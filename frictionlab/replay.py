"""``edge-agent replay``: drive an estimator over a recorded run, as the truck would.

Reads ``RUN/sensors.csv`` block by block (never the whole run at once), feeds the
samples in order through the estimator's chain (its batch path, which gives the
streaming numbers), and writes ``OUT/mu.csv`` (``t,mu,lat,lon``, 50 rows per second
of samples) and ``OUT/events.csv`` (``t,event,reason,lat,lon``) as run-log-v1.md
says. The events are the estimator's decisions (:class:`edge_agent.estimator.Decision`):
the commands the friction estimate sends to the applicator controller, reason
``friction``; the truck's controller schedules the applicator from them by distance.
Positions come from the GPS fixes interpolated at each row's time
(:class:`edge_agent.gps.FixTrack`), empty before the first fix.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from domain.vocabulary import ApplicatorReason
from edge_agent.calibration import Calibration
from edge_agent.estimator import Decision, EstimatorConfig, make_estimator
from edge_agent.gps import FixTrack
from edge_agent.runlog import open_run

MU_ROWS_PER_S = 50.0
"""Rows of mu.csv per second of samples (the spec asks for at least 25)."""

MU_HEADER = "t,mu,lat,lon\n"
EVENTS_HEADER = "t,event,reason,lat,lon\n"


@dataclass
class ReplaySummary:
    """What a replay did, for the command's closing line and the validation report."""

    samples: int = 0
    duration_s: float = 0.0
    mu_rows: int = 0
    decisions: list[Decision] = field(default_factory=list)
    accel_fallback_samples: int = 0
    gaps: int = 0
    fixes: int = 0
    elapsed_s: float = 0.0
    cpu_s: float = 0.0
    torn_line: int | None = None

    @property
    def real_time_factor(self) -> float:
        """Seconds of run replayed per second of wall clock."""
        return self.duration_s / self.elapsed_s if self.elapsed_s > 0 else float("inf")

    @property
    def cpu_real_time_factor(self) -> float:
        """Seconds of run replayed per CPU second of this process (one core, unaffected
        by other processes competing for it)."""
        return self.duration_s / self.cpu_s if self.cpu_s > 0 else float("inf")


MU_ROW = "%.3f,%.4f,%.7f,%.7f\n"
"""A mu.csv row where there is a position: ms time, 4 decimals of mu, ~1 cm of lat/lon."""
MU_ROW_NO_FIX = "%.3f,%.4f,,\n"
"""A mu.csv row before the first fix (or deep in an outage): empty lat and lon."""


def _mu_text(t: np.ndarray, mu: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> str:
    """mu.csv rows ``t,mu,lat,lon`` (empty lat/lon where there is no fix).

    Each run of rows with (or without) a fix is one ``%`` of a repeated row format over
    all its numbers: the formatting stays Python's own, without a Python loop per row.
    """
    if len(t) == 0:
        return ""
    no_fix = np.isnan(lat) | np.isnan(lon)
    cuts = [0, *(np.flatnonzero(np.diff(no_fix)) + 1).tolist(), len(t)]
    parts = []
    for a, b in itertools.pairwise(cuts):
        fmt, cols = (MU_ROW_NO_FIX, [t, mu]) if no_fix[a] else (MU_ROW, [t, mu, lat, lon])
        rows = np.column_stack([c[a:b] for c in cols])
        parts.append(fmt * (b - a) % tuple(rows.ravel().tolist()))
    return "".join(parts)


def _fmt_pos(lat: np.ndarray, lon: np.ndarray) -> list[str]:
    return [
        "," if np.isnan(a) or np.isnan(o) else f"{a:.7f},{o:.7f}"
        for a, o in zip(lat.tolist(), lon.tolist(), strict=True)
    ]


def replay_run(
    run_dir: Path,
    out_dir: Path,
    *,
    method: str = "lms",
    calibration: Calibration | None = None,
    config: EstimatorConfig | None = None,
    progress: Callable[[int], object] | None = None,
) -> ReplaySummary:
    """Replay ``run_dir`` into ``out_dir``; raises RunLogError naming file and line.

    ``progress`` is called after each block with the number of samples in it.
    """
    started = time.perf_counter()
    cpu_started = time.process_time()
    run = open_run(run_dir)
    fixes = list(run.fixes())
    track = FixTrack(fixes)
    est = make_estimator(method, run.meta, calibration, config)
    decimate = max(1, int(round(run.meta.sample_rate_hz / MU_ROWS_PER_S)))
    summary = ReplaySummary(fixes=len(fixes))
    out_dir.mkdir(parents=True, exist_ok=True)
    mu_tmp = out_dir / "mu.csv.part"
    ev_tmp = out_dir / "events.csv.part"
    first_t: float | None = None
    last_t = 0.0
    reader = run.sensors()
    with mu_tmp.open("w", encoding="utf-8") as mu_f, ev_tmp.open("w", encoding="utf-8") as ev_f:
        mu_f.write(MU_HEADER)
        ev_f.write(EVENTS_HEADER)
        for block in reader.blocks():
            n = len(block)
            if n == 0:
                continue
            out = est.run(
                block.t,
                block.force_lat_n,
                block.acc_vert_ms2,
                block.acc_lat_ms2,
                block.acc_long_ms2,
            )
            # every `decimate`-th sample of the whole run, where there is a mu
            k0 = (-summary.samples) % decimate
            pick = np.arange(k0, n, decimate)
            pick = pick[~np.isnan(out.mu[pick])]
            pos = track.at_many(block.t[pick])
            mu_f.write(_mu_text(block.t[pick], out.mu[pick], pos.lat, pos.lon))
            summary.mu_rows += len(pick)
            if out.decisions:
                ts = np.array([s.t for s in out.decisions])
                spos = track.at_many(ts)
                for sw, p in zip(out.decisions, _fmt_pos(spos.lat, spos.lon), strict=True):
                    event = "applicator_on" if sw.on else "applicator_off"
                    ev_f.write(f"{sw.t:.3f},{event},{ApplicatorReason.FRICTION.value},{p}\n")
                summary.decisions.extend(out.decisions)
            summary.samples += n
            summary.accel_fallback_samples += int(np.count_nonzero(~out.accel_ok))
            if first_t is None:
                first_t = float(block.t[0])
            last_t = float(block.t[-1])
            if progress is not None:
                progress(n)
    mu_tmp.replace(out_dir / "mu.csv")
    ev_tmp.replace(out_dir / "events.csv")
    summary.torn_line = reader.torn_line
    summary.gaps = est.gaps
    if first_t is not None:
        summary.duration_s = last_t - first_t + 1.0 / run.meta.sample_rate_hz
    summary.elapsed_s = time.perf_counter() - started
    summary.cpu_s = time.process_time() - cpu_started
    return summary
