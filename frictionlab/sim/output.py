"""Writes a simulation: the run log, and beside it the truth and the calibration run.

::

    RUN/
      meta.json, sensors.csv, gps.nmea   the run log (friction-log/1), as a truck records it
      truth.csv                          250 Hz: t,distance_m,mu_true,surface,speed_mps,lat,lon,...
      truth.json                         when the wheel enters and leaves each surface, faults
      calibration/                       a friction-log/1 run over surveyed stretches
        meta.json, sensors.csv, gps.nmea, truth.csv, truth.json
        LABELS.csv                       t_start,t_end,mu of the steady stretches
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from edge_agent.runlog import RunWriter
from edge_agent.runlog.labels import LABELS_FILE, write_labels

if TYPE_CHECKING:
    from frictionlab.sim.engine import SimResult, Truth

TRUTH_COLUMNS = (
    "t",
    "distance_m",
    "mu_true",
    "surface",
    "speed_mps",
    "lat",
    "lon",
    "fz_n",
    "force_lat_n",
    "a_lat_ms2",
    "a_long_ms2",
    "recorded",
)
TRUTH_FILE = "truth.csv"
SUMMARY_FILE = "truth.json"
CALIBRATION_DIR = "calibration"


def write_result(result: SimResult, out: Path) -> None:
    """Write one simulated run (run log, truth, and labels if it has them) into ``out``."""
    with RunWriter(out, result.meta) as run:
        run.sensors.write_block(result.sensors)
        run.gps.write_all(result.sentences)
    write_truth(result.truth, out / TRUTH_FILE)
    (out / SUMMARY_FILE).write_text(json.dumps(_jsonable(result.summary), indent=2) + "\n")
    if result.labels:
        write_labels(out / LABELS_FILE, result.labels)
    result.written_to = out


def write_truth(truth: Truth, path: Path) -> None:
    cols = [
        truth.t,
        truth.distance_m,
        truth.mu_true,
        truth.surface,
        truth.speed_mps,
        truth.lat,
        truth.lon,
        truth.fz_n,
        truth.force_lat_n,
        truth.a_lat_ms2,
        truth.a_long_ms2,
        truth.recorded.astype(int),
    ]
    fmt = "%.3f,%.3f,%.4f,%s,%.3f,%.7f,%.7f,%.1f,%.2f,%.3f,%.3f,%d\n"
    rows = zip(*(c.tolist() if isinstance(c, np.ndarray) else c for c in cols), strict=True)
    with path.open("w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(TRUTH_COLUMNS) + "\n")
        f.write("".join(fmt % r for r in rows))


def read_truth(path: Path) -> Truth:
    """Read a ``truth.csv`` written by :func:`write_truth`."""
    from frictionlab.sim.engine import Truth

    with path.open(encoding="utf-8", newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or any(c not in header for c in TRUTH_COLUMNS):
            raise ValueError(f"{path}: not a simulator truth.csv (header {header})")
        idx = {name: header.index(name) for name in TRUTH_COLUMNS}
        rows = [r for r in reader if r]
    surface = [r[idx["surface"]] for r in rows]
    numeric = [c for c in TRUTH_COLUMNS if c != "surface"]
    data = np.array([[float(r[idx[c]]) for c in numeric] for r in rows], dtype=float)
    col = {c: data[:, k] if rows else np.empty(0) for k, c in enumerate(numeric)}
    return Truth(
        t=col["t"],
        distance_m=col["distance_m"],
        mu_true=col["mu_true"],
        surface=surface,
        speed_mps=col["speed_mps"],
        lat=col["lat"],
        lon=col["lon"],
        fz_n=col["fz_n"],
        force_lat_n=col["force_lat_n"],
        a_lat_ms2=col["a_lat_ms2"],
        a_long_ms2=col["a_long_ms2"],
        recorded=col["recorded"].astype(bool),
    )


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x
