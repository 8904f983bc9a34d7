"""A run directory (``friction-log/1``): meta.json, sensors.csv and gps.nmea together."""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from edge_agent.gps.nmea import Fix, NmeaParser
from edge_agent.runlog.closing import Closing
from edge_agent.runlog.errors import RunLogError
from edge_agent.runlog.gpslog import NmeaWriter, iter_fixes
from edge_agent.runlog.meta import RunMeta, read_meta, write_meta
from edge_agent.runlog.sensors import SensorBlock, SensorReader, SensorSample, SensorWriter

META_FILE = "meta.json"
SENSORS_FILE = "sensors.csv"
GPS_FILE = "gps.nmea"


@dataclass(frozen=True)
class RunLog:
    """An opened run: its validated meta and streaming access to its signals and fixes."""

    path: Path
    meta: RunMeta

    @property
    def sensors_path(self) -> Path:
        return self.path / SENSORS_FILE

    @property
    def gps_path(self) -> Path:
        return self.path / GPS_FILE

    def sensors(self, *, block_bytes: int | None = None) -> SensorReader:
        """A reader of ``sensors.csv`` (its header already checked); iterate it for blocks."""
        if block_bytes is None:
            return SensorReader(self.sensors_path)
        return SensorReader(self.sensors_path, block_bytes=block_bytes)

    def sensor_blocks(self) -> Iterator[SensorBlock]:
        return self.sensors().blocks()

    def samples(self) -> Iterator[SensorSample]:
        return self.sensors().samples()

    def clock_hint(self) -> float | None:
        """The run's own UTC clock, to date GGA-only fixes: the first ``sensors.csv`` ``t``,
        else meta.json's optional ``start_time`` (ISO 8601 UTC), else None."""
        t = self.sensors().first_t()
        if t is not None:
            return t
        start = self.meta.extra.get("start_time")
        if isinstance(start, str):
            try:
                stamp = dt.datetime.fromisoformat(start.replace("Z", "+00:00"))
            except ValueError:
                return None
            if stamp.tzinfo is not None:
                return stamp.timestamp()
        return None

    def fixes(self, parser: NmeaParser | None = None) -> Iterator[Fix]:
        """Stream the GPS fixes; pass a parser to read its counts of bad sentences.

        GGA sentences without an RMC are dated from the run's clock (:meth:`clock_hint`)
        unless ``parser`` is given (then it is the parser's own ``time_hint``)."""
        if parser is None:
            parser = NmeaParser(time_hint=self.clock_hint())
        return iter_fixes(self.gps_path, parser)


def open_run(path: Path | str) -> RunLog:
    """Open a run directory: checks it exists, reads meta.json, checks the other files.

    Raises :class:`RunLogError` naming the missing directory, file, key or column.
    """
    p = Path(path)
    if not p.exists():
        raise RunLogError(p, "run directory does not exist")
    if not p.is_dir():
        raise RunLogError(p, "not a directory (a run is a directory holding meta.json, ...)")
    meta = read_meta(p / META_FILE)
    SensorReader(p / SENSORS_FILE)  # header check: a missing column fails here
    if not (p / GPS_FILE).is_file():
        raise RunLogError(p / GPS_FILE, "file not found")
    return RunLog(p, meta)


class RunWriter(Closing):
    """Creates a run directory and writes it: ``with RunWriter(path, meta) as run: ...``.

    ``run.sensors`` is a :class:`SensorWriter`, ``run.gps`` an :class:`NmeaWriter`.
    """

    def __init__(self, path: Path | str, meta: RunMeta) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        write_meta(self.path / META_FILE, meta)
        self.meta = meta
        self.sensors = SensorWriter(self.path / SENSORS_FILE)
        self.gps = NmeaWriter(self.path / GPS_FILE)

    def close(self) -> None:
        self.sensors.close()
        self.gps.close()
