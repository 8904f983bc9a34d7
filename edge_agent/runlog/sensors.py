"""``sensors.csv``: the friction-wheel signals at (nominally) 250 Hz, read and written in blocks.

Reading streams: a run of hours is never held whole. Each block of rows is parsed by
the quickest reader that takes it whole: the recorder's plain decimals (and ``nan``) by
:func:`~edge_agent.runlog.decimals.parse_plain_decimals`, other float syntax by numpy's
``loadtxt``. A block that neither parses cleanly (an empty cell, a bad number, a short
row, time going backwards) is parsed again line by line, which either accepts it (empty
cells are missing readings, NaN) or raises a :class:`RunLogError` naming the file, the
line and the column. All three give the same bits for the same text. A torn last line
(the recorder died mid-write: no line end and not a complete row) is dropped and
reported in :attr:`SensorReader.torn_line`.
"""

from __future__ import annotations

import io
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from edge_agent.runlog.closing import Closing
from edge_agent.runlog.decimals import parse_plain_decimals
from edge_agent.runlog.errors import RunLogError

log = logging.getLogger(__name__)

SENSOR_COLUMNS = ("t", "force_lat_n", "acc_vert_ms2", "acc_lat_ms2", "acc_long_ms2")
"""Required columns, in the order the writer puts them."""

ROW_FORMAT = "%.3f,%.2f,%.4f,%.4f,%.4f\n"
"""How the writer prints a row: ms time resolution, 0.01 N, 0.1 mm/s²."""

_BLOCK_BYTES = 2_000_000  # about 45 000 rows per block


class SensorSample(NamedTuple):
    """One row of ``sensors.csv`` (NaN where the reading is missing)."""

    t: float
    force_lat_n: float
    acc_vert_ms2: float
    acc_lat_ms2: float
    acc_long_ms2: float


@dataclass(frozen=True)
class SensorBlock:
    """Consecutive rows of ``sensors.csv`` as float64 arrays (NaN = missing reading)."""

    t: NDArray[np.float64]
    """UTC time of each sample, seconds since 1970-01-01."""
    force_lat_n: NDArray[np.float64]
    acc_vert_ms2: NDArray[np.float64]
    acc_lat_ms2: NDArray[np.float64]
    acc_long_ms2: NDArray[np.float64]
    first_line: int = 2
    """Line number (1-based, the header is line 1) of the block's first row."""

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def samples(self) -> Iterator[SensorSample]:
        """The rows one by one, as the truck would see them."""
        cols = (self.t, self.force_lat_n, self.acc_vert_ms2, self.acc_lat_ms2, self.acc_long_ms2)
        for row in zip(*(c.tolist() for c in cols), strict=True):
            yield SensorSample(*row)

    def columns(self) -> NDArray[np.float64]:
        """An ``(n, 5)`` array in :data:`SENSOR_COLUMNS` order."""
        return np.column_stack(
            [self.t, self.force_lat_n, self.acc_vert_ms2, self.acc_lat_ms2, self.acc_long_ms2]
        )

    @classmethod
    def from_columns(cls, data: ArrayLike, first_line: int = 2) -> SensorBlock:
        """Build from an ``(n, 5)`` array in :data:`SENSOR_COLUMNS` order."""
        a = np.asarray(data, dtype=np.float64).reshape(-1, len(SENSOR_COLUMNS))
        c = [np.ascontiguousarray(a[:, i]) for i in range(a.shape[1])]
        return cls(
            t=c[0],
            force_lat_n=c[1],
            acc_vert_ms2=c[2],
            acc_lat_ms2=c[3],
            acc_long_ms2=c[4],
            first_line=first_line,
        )

    @classmethod
    def concat(cls, blocks: Sequence[SensorBlock]) -> SensorBlock:
        if not blocks:
            return cls.from_columns(np.empty((0, len(SENSOR_COLUMNS))))
        return cls.from_columns(np.vstack([b.columns() for b in blocks]), blocks[0].first_line)


class SensorReader:
    """Streams ``sensors.csv`` in blocks. The header is checked when the reader is made.

    Parameters
    ----------
    path
        The ``sensors.csv`` file.
    block_bytes
        Roughly how much text each block holds (``2_000_000`` ≈ 45 000 rows).
    """

    def __init__(self, path: Path | str, *, block_bytes: int = _BLOCK_BYTES) -> None:
        self.path = Path(path)
        self.block_bytes = block_bytes
        self.torn_line: int | None = None
        """Line number of a torn last line that was dropped, if any (set while reading)."""
        self.rows = 0
        """Rows read so far."""
        try:
            with self.path.open("rb") as f:
                header = f.readline()
        except FileNotFoundError:
            raise RunLogError(self.path, "file not found") from None
        except OSError as exc:
            raise RunLogError(self.path, f"cannot read: {exc}") from None
        self.header = _parse_header(self.path, header)
        self._usecols = [self.header.index(c) for c in SENSOR_COLUMNS]

    def __iter__(self) -> Iterator[SensorBlock]:
        return self.blocks()

    def blocks(self) -> Iterator[SensorBlock]:
        """Yield the file's rows block by block, validating as it goes."""
        self.rows, self.torn_line = 0, None
        prev_t = -math.inf
        line = 2
        with self.path.open("rb") as f:
            f.readline()
            while True:
                chunk = f.read(self.block_bytes)
                if not chunk:
                    return
                chunk += f.readline()  # whole lines, past block_bytes as readlines() reads
                tail: bytes | None = None
                if not chunk.endswith(b"\n"):  # only the file's last line can lack its end
                    cut = chunk.rfind(b"\n") + 1
                    chunk, tail = chunk[:cut], chunk[cut:]
                if chunk:
                    block = self._parse(chunk, line, prev_t)
                    line += chunk.count(b"\n")
                    if len(block):
                        prev_t = float(block.t[-1])
                        self.rows += len(block)
                        yield block
                if tail is not None:
                    last = self._parse_tail(tail, line, prev_t)
                    if last is not None:
                        self.rows += 1
                        yield last
                    return

    def first_t(self) -> float | None:
        """``t`` of the first row that parses (reads only the file's start), or None."""
        k = self.header.index("t")
        with self.path.open("rb") as f:
            f.readline()
            for _ in range(100):
                raw = f.readline()
                if not raw:
                    return None
                cells = raw.decode("ascii", "replace").split(",")
                try:
                    t = float(cells[k])
                except (IndexError, ValueError):
                    continue
                if math.isfinite(t):
                    return t
        return None

    def samples(self) -> Iterator[SensorSample]:
        """Yield the rows one at a time (streaming)."""
        for block in self.blocks():
            yield from block.samples()

    def read_all(self) -> SensorBlock:
        """The whole file as one block (for tests and short runs)."""
        return SensorBlock.concat(list(self.blocks()))

    # -- parsing ----------------------------------------------------------------------------
    def _parse(self, chunk: bytes, first_line: int, prev_t: float) -> SensorBlock:
        """Whole lines (each ending in ``\\n``) as a block: fast when they are clean."""
        arr = parse_plain_decimals(chunk, len(self.header))
        lines: list[bytes] | None = None
        if arr is None:
            lines = io.BytesIO(chunk).readlines()
            arr = self._parse_loadtxt(lines)
        if arr is not None:
            data = arr[:, self._usecols]
            t = data[:, 0]
            if (
                np.isfinite(t).all()
                and not np.isinf(data).any()
                and (t.size == 0 or t[0] > prev_t)
                and (np.diff(t) > 0).all()
            ):
                return SensorBlock.from_columns(data, first_line)
        if lines is None:
            lines = io.BytesIO(chunk).readlines()
        return self._parse_slow(lines, first_line, prev_t)

    def _parse_loadtxt(self, lines: list[bytes]) -> NDArray[np.float64] | None:
        """numpy's C reader: any float syntax, but no empty cells; None if it fails."""
        try:
            arr = np.loadtxt(lines, delimiter=",", dtype=np.float64, comments=None, ndmin=2)
        except ValueError:
            return None
        if arr.shape != (len(lines), len(self.header)):
            return None
        return arr

    def _parse_slow(self, lines: list[bytes], first_line: int, prev_t: float) -> SensorBlock:
        """Line by line: accepts empty cells, or raises naming the line and the column."""
        rows: list[list[float]] = []
        for k, raw in enumerate(lines):
            values = self._parse_line(raw, first_line + k, prev_t)
            if values is not None:
                rows.append(values)
                prev_t = values[0]
        return SensorBlock.from_columns(np.array(rows, dtype=np.float64), first_line)

    def _parse_line(self, raw: bytes, line: int, prev_t: float) -> list[float] | None:
        try:
            text = raw.decode("utf-8").strip()
        except UnicodeDecodeError:
            raise RunLogError(self.path, "not UTF-8 text", line) from None
        if not text:
            return None
        cells = text.split(",")
        if len(cells) != len(self.header):
            raise RunLogError(
                self.path, f"expected {len(self.header)} fields, found {len(cells)}", line
            )
        values = [_cell(self.path, line, name, cells[i]) for name, i in self._named_cols()]
        t = values[0]
        if math.isnan(t):
            raise RunLogError(self.path, "column 't' is empty: every sample needs its time", line)
        if t <= prev_t:
            raise RunLogError(
                self.path,
                f"time {t!r} is not after the previous sample's {prev_t!r} "
                "(samples must be in increasing time order)",
                line,
            )
        return values

    def _parse_tail(self, raw: bytes, line: int, prev_t: float) -> SensorBlock | None:
        """The unterminated last line: kept if it is a complete row, else dropped as torn."""
        try:
            values = self._parse_line(raw, line, prev_t)
        except RunLogError as exc:
            self.torn_line = line
            log.warning("%s:%d: torn last line dropped (%s)", self.path, line, exc.reason)
            return None
        if values is None:
            return None
        return SensorBlock.from_columns(np.array([values]), line)

    def _named_cols(self) -> list[tuple[str, int]]:
        return list(zip(SENSOR_COLUMNS, self._usecols, strict=True))


def _parse_header(path: Path, raw: bytes) -> list[str]:
    if not raw.strip():
        raise RunLogError(path, "empty file: expected the header line " + ",".join(SENSOR_COLUMNS))
    try:
        names = [c.strip() for c in raw.decode("utf-8-sig").strip().split(",")]
    except UnicodeDecodeError:
        raise RunLogError(path, "header is not UTF-8 text", 1) from None
    for name in SENSOR_COLUMNS:
        if name not in names:
            raise RunLogError(
                path, f"missing required column '{name}' (header is {','.join(names)})", 1
            )
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise RunLogError(path, f"column '{dupes[0]}' appears more than once", 1)
    return names


def _cell(path: Path, line: int, name: str, cell: str) -> float:
    c = cell.strip()
    if c == "" or c.lower() == "nan":
        return math.nan
    try:
        v = float(c)
    except ValueError:
        raise RunLogError(path, f"column '{name}': {c!r} is not a number", line) from None
    if math.isinf(v):
        raise RunLogError(path, f"column '{name}': {c!r} is not a finite number", line)
    return v


class SensorWriter(Closing):
    """Writes ``sensors.csv``: the header, then rows one by one or in blocks.

    Rows are written whole (a crash leaves at most one torn last line, which readers
    drop). ``flush_every`` rows the file is flushed, so a recorder loses little on a
    power cut.
    """

    def __init__(self, path: Path | str, *, flush_every: int | None = 250) -> None:
        self.path = Path(path)
        self._f: IO[str] = self.path.open("w", encoding="utf-8", newline="\n")
        self._f.write(",".join(SENSOR_COLUMNS) + "\n")
        self._flush_every = flush_every
        self._since_flush = 0
        self.rows = 0

    def write(
        self,
        t: float,
        force_lat_n: float,
        acc_vert_ms2: float,
        acc_lat_ms2: float,
        acc_long_ms2: float,
    ) -> None:
        """Append one sample (NaN for a missing reading)."""
        self._f.write(ROW_FORMAT % (t, force_lat_n, acc_vert_ms2, acc_lat_ms2, acc_long_ms2))
        self._count(1)

    def write_block(self, block: SensorBlock) -> None:
        """Append many samples at once."""
        fmt = ROW_FORMAT
        self._f.write("".join(fmt % tuple(r) for r in block.columns().tolist()))
        self._count(len(block))

    def _count(self, n: int) -> None:
        self.rows += n
        self._since_flush += n
        if self._flush_every is not None and self._since_flush >= self._flush_every:
            self._f.flush()
            self._since_flush = 0

    def close(self) -> None:
        self._f.close()


def read_sensors(path: Path | str) -> SensorBlock:
    """The whole of ``sensors.csv`` as one block."""
    return SensorReader(path).read_all()


def write_sensors(path: Path | str, block: SensorBlock) -> None:
    """Write a whole ``sensors.csv`` from one block."""
    with SensorWriter(path, flush_every=None) as w:
        w.write_block(block)
