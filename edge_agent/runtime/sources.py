"""Where samples and GPS sentences come from, behind one interface each.

A :class:`SensorSource` returns the samples that have arrived since the last call; a
:class:`GpsSource` the NMEA lines. Real-time pacing is the source's business, so the
agent's loops are the same for hardware, a replayed run log and the simulator.

Sensor board line protocol (serial, 8N1, default 230400 baud), one line per sample at
the board's sample rate (250 Hz)::

    $FWS,<seq>,<force_lat_n>,<acc_vert_ms2>,<acc_lat_ms2>,<acc_long_ms2>*hh\\r\\n

* ``seq``: the board's sample counter, 0..65535, wrapping; a jump means dropped samples.
* the four readings in SI units, ``.`` decimal mark; an empty field is a missing reading.
* ``*hh``: XOR of the characters between ``$`` and ``*``, two hex digits (as NMEA).

The board's counter is the time base: sample ``k`` after the first is at
``t_first + k / rate``, with ``t_first`` the agent's UTC clock when the first line came;
if that drifts more than 100 ms from the agent's clock it is re-anchored. Lines with a bad
checksum or that do not parse are counted and skipped (a gap, which the estimator
handles).
"""

from __future__ import annotations

import datetime as dt
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import serial

from edge_agent.gps.nmea import nmea_checksum
from edge_agent.runlog import SensorSample, open_run

Clock = Callable[[], float]


class SensorSource(Protocol):
    def read(self) -> list[SensorSample]: ...

    @property
    def finished(self) -> bool: ...

    def close(self) -> None: ...


class GpsSource(Protocol):
    def read(self) -> list[str]: ...

    def close(self) -> None: ...


def encode_sensor_line(
    seq: int, force_lat_n: float, acc_vert: float, acc_lat: float, acc_long: float
) -> str:
    """One line of the sensor board protocol (used by tests and board simulators)."""

    def fmt(v: float) -> str:
        return "" if math.isnan(v) else f"{v:.4f}"

    body = f"FWS,{seq % 65536},{fmt(force_lat_n)},{fmt(acc_vert)},{fmt(acc_lat)},{fmt(acc_long)}"
    return f"${body}*{nmea_checksum(body):02X}\r\n"


@dataclass
class BoardStats:
    lines: int = 0
    samples: int = 0
    bad_checksum: int = 0
    parse_errors: int = 0
    dropped: int = 0
    """Samples missing according to the board's counter."""


def parse_sensor_line(line: str) -> tuple[int, tuple[float, float, float, float]] | str:
    """``(seq, readings)`` or a string saying what is wrong with the line."""
    line = line.strip()
    if not line.startswith("$") or "*" not in line:
        return "not a $FWS line"
    body, _, check = line[1:].rpartition("*")
    try:
        if int(check.strip(), 16) != nmea_checksum(body):
            return "bad checksum"
    except ValueError:
        return "bad checksum"
    parts = body.split(",")
    if len(parts) != 6 or parts[0] != "FWS":
        return f"expected 6 fields FWS,seq,force,vert,lat,long, got {len(parts)}"
    try:
        seq = int(parts[1])
        values = tuple(float(p) if p else math.nan for p in parts[2:])
    except ValueError as exc:
        return f"bad number: {exc}"
    if not 0 <= seq < 65536:
        return f"seq {seq} out of 0..65535"
    return seq, (values[0], values[1], values[2], values[3])


class SerialSensorSource:
    """The friction-wheel sensor board on a serial port (see the module docstring)."""

    def __init__(
        self,
        port: str,
        rate_hz: float = 250.0,
        baudrate: int = 230400,
        clock: Clock = time.time,
    ) -> None:
        try:
            self._port = serial.serial_for_url(port, baudrate=baudrate, timeout=0)
        except serial.SerialException as exc:
            raise OSError(f"sensor board serial port {port}: {exc}") from exc
        self.rate_hz = rate_hz
        self._clock = clock
        self._buf = b""
        self._anchor: tuple[float, int] | None = None  # (t, unwrapped seq)
        self._last_seq: int | None = None
        self._unwrapped = 0
        self._last_t = -math.inf
        self.stats = BoardStats()

    @property
    def finished(self) -> bool:
        return False

    def read(self) -> list[SensorSample]:
        try:
            waiting = self._port.in_waiting
            chunk = self._port.read(waiting or 1)
        except (serial.SerialException, OSError):
            return []
        self._buf += chunk
        *lines, self._buf = self._buf.split(b"\n")
        out: list[SensorSample] = []
        for raw in lines:
            self.stats.lines += 1
            parsed = parse_sensor_line(raw.decode("ascii", "replace"))
            if isinstance(parsed, str):
                if parsed == "bad checksum":
                    self.stats.bad_checksum += 1
                else:
                    self.stats.parse_errors += 1
                continue
            seq, values = parsed
            out.append(SensorSample(self._time_of(seq), *values))
            self.stats.samples += 1
        return out

    def _time_of(self, seq: int) -> float:
        if self._last_seq is not None:
            step = (seq - self._last_seq) % 65536
            if step == 0:
                step = 65536
            self.stats.dropped += step - 1
            self._unwrapped += step
        self._last_seq = seq
        now = self._clock()
        if self._anchor is None:
            self._anchor = (now, self._unwrapped)
        t = self._anchor[0] + (self._unwrapped - self._anchor[1]) / self.rate_hz
        if abs(t - now) > 0.1:  # the board's clock drifted from ours: re-anchor
            self._anchor = (now, self._unwrapped)
            t = now
        # device time never runs backwards nor faster than the counter: after a re-anchor
        # behind the last sample (a late burst read at once), one sample period per sample
        t = max(t, self._last_t + 1.0 / self.rate_hz)
        self._last_t = t
        return t

    def close(self) -> None:
        self._port.close()


class SerialGpsSource:
    """A GPS receiver (or a pty) on a serial port: NMEA lines as they arrive."""

    def __init__(self, port: str, baudrate: int = 4800) -> None:
        try:
            self._port = serial.serial_for_url(port, baudrate=baudrate, timeout=0)
        except serial.SerialException as exc:
            raise OSError(f"GPS serial port {port}: {exc}") from exc
        self._buf = b""

    def read(self) -> list[str]:
        try:
            waiting = self._port.in_waiting
            chunk = self._port.read(waiting) if waiting else b""
        except (serial.SerialException, OSError):
            return []
        self._buf += chunk
        *lines, self._buf = self._buf.split(b"\n")
        return [ln.decode("ascii", "replace").strip() for ln in lines if ln.strip()]

    def close(self) -> None:
        self._port.close()


class FileGpsSource:
    """NMEA lines appended to a file or written into a FIFO (``tail -f``)."""

    def __init__(self, path: Path) -> None:
        try:
            self._fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as exc:
            raise OSError(f"GPS file {path}: {exc.strerror}") from exc
        self._buf = b""

    def read(self) -> list[str]:
        try:
            chunk = os.read(self._fd, 65536)
        except BlockingIOError:
            chunk = b""
        self._buf += chunk
        *lines, self._buf = self._buf.split(b"\n")
        return [ln.decode("ascii", "replace").strip() for ln in lines if ln.strip()]

    def close(self) -> None:
        os.close(self._fd)


def _nmea_time(line: str, day: dt.date) -> float | None:
    """UTC time of an RMC/GGA line on ``day`` (date field of RMC used when present)."""
    parts = line.split("*")[0].split(",")
    if len(parts) < 2 or not parts[0].endswith(("RMC", "GGA")) or len(parts[1]) < 6:
        return None
    try:
        hh, mm, ss = int(parts[1][0:2]), int(parts[1][2:4]), float(parts[1][4:])
        if parts[0].endswith("RMC") and len(parts) > 9 and len(parts[9]) == 6:
            d = parts[9]
            day = dt.date(2000 + int(d[4:6]), int(d[2:4]), int(d[0:2]))
    except ValueError:
        return None
    midnight = dt.datetime(day.year, day.month, day.day, tzinfo=dt.UTC).timestamp()
    return midnight + hh * 3600 + mm * 60 + ss


class ReplaySource:
    """A run log played at real speed (times ``speed``): samples and GPS lines by their time.

    Serves as both the :class:`SensorSource` (``read``) and, through :attr:`gps`, the
    :class:`GpsSource`, paced by the same clock. Once the GPS side is read, the two come out
    in data-time order: ``read_gps`` stops before the next sample still to come, ``read`` at
    the next sentence still to come, so at any speed and load each sample meets exactly the
    fixes a truck would have had by then (the agent reads both in one loop:
    :attr:`_ReplayGps.paced_by_sensor_loop`).
    """

    def __init__(self, run_dir: Path, speed: float = 1.0, clock: Clock = time.monotonic) -> None:
        self.run = open_run(run_dir)
        self.meta = self.run.meta
        self._samples: Iterator[SensorSample] = iter(self.run.samples())
        self._next: SensorSample | None = next(self._samples, None)
        self._clock = clock
        self.speed = speed
        self._t0 = self._next.t if self._next is not None else 0.0
        self._m0: float | None = None
        self._gps_lines = self._load_gps(self.run.gps_path, self._t0)
        self._gps_i = 0
        self._gps_read = False  # the GPS side is in use: keep the two in time order
        self.gps = _ReplayGps(self)

    @staticmethod
    def _load_gps(path: Path, t0: float) -> list[tuple[float, str]]:
        if not path.exists():
            return []
        day = dt.datetime.fromtimestamp(t0, dt.UTC).date()
        out: list[tuple[float, str]] = []
        last = t0
        for line in path.read_text(encoding="ascii", errors="replace").splitlines():
            if not line.strip():
                continue
            t = _nmea_time(line, day)
            if t is not None:
                last = t
            out.append((last, line.strip()))
        return out

    def now_data_t(self) -> float:
        if self._m0 is None:
            self._m0 = self._clock()
        return self._t0 + (self._clock() - self._m0) * self.speed

    @property
    def finished(self) -> bool:
        return self._next is None and self._gps_i >= len(self._gps_lines)

    def read(self) -> list[SensorSample]:
        now = self.now_data_t()
        upto = math.inf  # samples come out up to the next GPS sentence still to come
        if self._gps_read and self._gps_i < len(self._gps_lines):
            upto = self._gps_lines[self._gps_i][0]
        out: list[SensorSample] = []
        while self._next is not None and self._next.t <= min(now, upto):
            out.append(self._next)
            self._next = next(self._samples, None)
        return out

    def read_gps(self) -> list[str]:
        now = self.now_data_t()
        self._gps_read = True
        if self._next is not None:  # not past the next sample still to come
            now = min(now, self._next.t)
        out: list[str] = []
        while self._gps_i < len(self._gps_lines) and self._gps_lines[self._gps_i][0] <= now:
            out.append(self._gps_lines[self._gps_i][1])
            self._gps_i += 1
        return out

    def close(self) -> None:
        pass


class _ReplayGps:
    paced_by_sensor_loop = True
    """Read in the sensor loop just before the samples, not by a GPS thread of its own: a
    thread late on a loaded machine let samples outrun their fixes (observations without
    a position were dropped)."""

    def __init__(self, source: ReplaySource) -> None:
        self._source = source

    def read(self) -> list[str]:
        return self._source.read_gps()

    def close(self) -> None:
        pass


class NoGps:
    def read(self) -> list[str]:
        return []

    def close(self) -> None:
        pass
