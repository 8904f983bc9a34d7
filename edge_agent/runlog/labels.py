"""``LABELS.csv``: the surveyed stretches of a calibration run (run-log-v1.md, calibrate).

One row per stretch, ``t_start,t_end,mu``: the friction measured on the ground between
two sample times (UTC epoch seconds). Read with errors that name the file, line and
column; written by the simulator for its calibration drives.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from edge_agent.runlog.errors import RunLogError

LABELS_FILE = "LABELS.csv"
LABELS_HEADER = ("t_start", "t_end", "mu")


@dataclass(frozen=True)
class Label:
    """A surveyed stretch: friction ``mu`` between sample times ``t_start`` and ``t_end`` (s)."""

    t_start: float
    t_end: float
    mu: float


def read_labels(path: Path) -> list[Label]:
    """Read ``LABELS.csv``; raises :class:`RunLogError` naming the file, line and column."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise RunLogError(path, f"cannot read labels: {exc.strerror}") from exc
    if not lines or tuple(c.strip() for c in lines[0].split(",")) != LABELS_HEADER:
        raise RunLogError(path, "header must be 't_start,t_end,mu'", 1)
    labels: list[Label] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        cells = raw.split(",")
        if len(cells) != 3:
            raise RunLogError(path, f"expected 3 columns, got {len(cells)}", lineno)
        values: list[float] = []
        for name, cell in zip(LABELS_HEADER, cells, strict=True):
            try:
                v = float(cell)
            except ValueError:
                raise RunLogError(
                    path, f"column {name!r}: not a number: {cell.strip()!r}", lineno
                ) from None
            if not math.isfinite(v):
                raise RunLogError(path, f"column {name!r}: must be finite", lineno)
            values.append(v)
        t0, t1, mu = values
        if t1 <= t0:
            raise RunLogError(path, f"t_end ({t1}) must be after t_start ({t0})", lineno)
        if not 0.0 <= mu <= 1.5:
            raise RunLogError(path, f"column 'mu': {mu} is not a friction level", lineno)
        labels.append(Label(t0, t1, mu))
    if not labels:
        raise RunLogError(path, "no labelled stretches")
    return labels


def write_labels(path: Path, labels: Iterable[tuple[float, float, float]]) -> None:
    """Write ``(t_start, t_end, mu)`` rows as ``LABELS.csv`` (ms and 0.001 resolution)."""
    with path.open("w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(LABELS_HEADER) + "\n")
        for ta, tb, mu in labels:
            f.write(f"{ta:.3f},{tb:.3f},{mu:.3f}\n")
