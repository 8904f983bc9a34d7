"""NMEA 0183 input: RMC and GGA sentences into GPS fixes, with everything else counted.

A Garmin-class receiver sends, once per fix, an RMC (time, date, status, position, speed,
course) and a GGA (time of day, position, fix quality, satellites, altitude). The parser
pairs the two by their time of day and emits one :class:`Fix`. It never raises on input:
bad checksums, void fixes, fix quality 0, garbage dates, truncated and spliced sentences
are counted in :class:`NmeaStats` and skipped (see ``run-log-v1.md``, gps.nmea).

A line holding more than one ``$`` is a spliced line (the receiver dropped bytes and a
new sentence began inside an old one). Each piece is tried on its own: a piece whose
checksum matches is an intact sentence and is used; the torn rest is counted.

A GGA has no date. It is dated from the RMC of the same epoch; otherwise it takes the day
that puts its time of day nearest (within 12 h) to a reference time: the last fix emitted,
the last RMC, or, before either, ``time_hint`` (the run's own clock: the first
``sensors.csv`` ``t``) or ``date_hint``. Because the reference moves with every fix, a
GGA-only log rolls over to the next day at 00:00:00 UTC. Without any hint, GGAs before the
first RMC are held (at most ``max_undated`` of them) until it gives the date.
"""

from __future__ import annotations

import datetime as dt
import functools
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, fields

import pynmea2
from pynmea2.nmea_utils import dm_to_sd

KNOT_MPS = 1852.0 / 3600.0
"""One knot in metres per second."""

EPOCH = dt.datetime(1970, 1, 1, tzinfo=dt.UTC)


@dataclass(frozen=True, slots=True)
class Fix:
    """One GPS position fix (the receiver's clock: ``t`` is the fix time, UTC)."""

    t: float
    """Fix time, seconds since 1970-01-01 UTC (the RMC/GGA time of day on the RMC date)."""
    lat: float
    """WGS 84 latitude, degrees."""
    lon: float
    """WGS 84 longitude, degrees."""
    speed_mps: float | None = None
    """Speed over ground (RMC), m/s."""
    course_deg: float | None = None
    """Course over ground (RMC), degrees clockwise from true north."""
    altitude_m: float | None = None
    """Antenna altitude above mean sea level (GGA), metres."""
    quality: int | None = None
    """GGA fix quality (1 GPS, 2 DGPS, ...); ``None`` when no GGA was seen for the epoch."""
    num_sats: int | None = None
    hdop: float | None = None

    @property
    def time(self) -> dt.datetime:
        """Fix time as a timezone-aware UTC datetime."""
        return EPOCH + dt.timedelta(seconds=self.t)


@dataclass
class NmeaStats:
    """What the parser saw. Every input line lands in at least one counter."""

    lines: int = 0
    """Non-empty, non-comment lines read."""
    comments: int = 0
    """Lines starting with ``#`` (annotations in capture files)."""
    pieces: int = 0
    """Sentences tried: one per line, more for spliced lines. Each lands in exactly one of
    ``used``, ``ignored``, ``bad_checksum``, ``malformed``, ``void``, ``no_fix``, ``bad_date``."""
    used: int = 0
    """RMC and GGA sentences that gave a position."""
    ignored: int = 0
    """Valid sentences of types other than RMC and GGA."""
    bad_checksum: int = 0
    """Sentences whose checksum is wrong, truncated or missing."""
    malformed: int = 0
    """Text that is not a sentence, or a sentence whose fields do not parse."""
    spliced: int = 0
    """Lines holding more than one sentence start."""
    void: int = 0
    """RMC sentences with status V (or no status): no position."""
    no_fix: int = 0
    """GGA sentences with fix quality 0: no position."""
    bad_date: int = 0
    """RMC sentences with a missing, unparseable or implausible date."""
    out_of_order: int = 0
    """Fixes not later than the previous fix (time going backwards or repeated)."""
    undated: int = 0
    """GGA fixes dropped because no date ever came for them."""
    fixes: int = 0
    """Fixes emitted."""

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def rejected(self) -> int:
        """Sentences that gave no position for a reason other than their type."""
        return self.bad_checksum + self.malformed + self.void + self.no_fix + self.bad_date


@dataclass
class _Epoch:
    """RMC and GGA of one time of day, gathered before a fix is emitted."""

    tod: dt.time
    date: dt.date | None = None
    lat: float | None = None
    lon: float | None = None
    speed_mps: float | None = None
    course_deg: float | None = None
    altitude_m: float | None = None
    quality: int | None = None
    num_sats: int | None = None
    hdop: float | None = None
    has_rmc: bool = False
    has_gga: bool = False


class NmeaParser:
    """Turns NMEA lines into fixes, causally: a fix is emitted as soon as its epoch is complete.

    An epoch is complete when both its RMC and GGA were seen, or when a sentence of another
    time of day arrives; :meth:`flush` completes the last one at end of input.

    Parameters
    ----------
    time_hint
        A UTC time (seconds since 1970) within 12 h of the first fix: the run's own clock
        (``sensors.csv`` ``t``). GGAs before any RMC are dated to the day nearest to it.
    date_hint
        UTC date of the first GGA before any RMC, when no ``time_hint`` is known.
        Without either, such GGAs wait for the first RMC.
    min_date
        Dates before this are garbage (a receiver after a GPS week rollover reports
        dates around 1999 or 2006). The default is 2000-01-01.
    max_undated
        How many undated GGA fixes to hold while waiting for a date.
    """

    def __init__(
        self,
        *,
        time_hint: float | None = None,
        date_hint: dt.date | None = None,
        min_date: dt.date = dt.date(2000, 1, 1),
        max_undated: int = 30,
    ) -> None:
        self.stats = NmeaStats()
        self._date_hint = date_hint
        self._min_date = min_date
        self._max_undated = max_undated
        self._pending: _Epoch | None = None
        self._undated: list[_Epoch] = []
        self._ref: dt.datetime | None = None  # naive UTC of the last RMC or fix: dates GGAs
        if time_hint is not None:
            self._ref = (EPOCH + dt.timedelta(seconds=time_hint)).replace(tzinfo=None)
        self._last_t: float | None = None

    def hint_time(self, t_s: float) -> None:
        """The device clock (UTC epoch seconds, from the sensor samples) for dating GGA-only
        fixes when no ``time_hint`` was given; only the first hint counts, and a date from
        the receiver (RMC, ZDA) takes over as soon as one arrives."""
        if self._ref is None:
            self._ref = (EPOCH + dt.timedelta(seconds=t_s)).replace(tzinfo=None)

    # -- input ------------------------------------------------------------------------
    def parse_lines(self, lines: Iterable[str]) -> Iterator[Fix]:
        """Feed every line, then flush: all fixes of a finished input, in order."""
        for line in lines:
            yield from self.feed(line)
        yield from self.flush()

    def feed(self, line: str) -> list[Fix]:
        """Take one line of receiver output; return the fixes it completed (often none)."""
        text = line.strip()
        if not text:
            return []
        if text.startswith("#"):
            self.stats.comments += 1
            return []
        self.stats.lines += 1
        pieces = _split_sentences(text)
        if len(pieces) > 1:
            self.stats.spliced += 1
        out: list[Fix] = []
        for piece in pieces:
            out.extend(self._feed_sentence(piece))
        return out

    def flush(self) -> list[Fix]:
        """End of input: complete the pending epoch; GGAs still without a date are counted."""
        out: list[Fix] = []
        if self._pending is not None:
            out.extend(self._finish(self._pending))
            self._pending = None
        self.stats.undated += len(self._undated)
        self._undated = []
        return out

    # -- sentences ----------------------------------------------------------------------
    def _feed_sentence(self, text: str) -> list[Fix]:
        self.stats.pieces += 1
        if not text.startswith("$"):
            self.stats.malformed += 1
            return []
        try:
            msg = pynmea2.parse(text, check=True)
        except pynmea2.ChecksumError:
            self.stats.bad_checksum += 1
            return []
        except pynmea2.SentenceTypeError:
            self.stats.ignored += 1  # a valid sentence of a type pynmea2 does not know
            return []
        except (pynmea2.ParseError, ValueError, TypeError, IndexError):
            # the regex did not match: a truncated checksum ("*7") or a torn sentence
            if _checksum_ok(text):
                self.stats.malformed += 1
            else:
                self.stats.bad_checksum += 1
            return []
        if isinstance(msg, pynmea2.RMC):
            return self._on_rmc(msg)
        if isinstance(msg, pynmea2.GGA):
            return self._on_gga(msg)
        self.stats.ignored += 1
        return []

    def _on_rmc(self, msg: pynmea2.RMC) -> list[Fix]:
        tod = _cached_field(msg, "timestamp")
        if not isinstance(tod, dt.time):
            self.stats.malformed += 1
            return []
        if _text(msg, "status") != "A":
            self.stats.void += 1
            return []
        date = _cached_field(msg, "datestamp")
        if not isinstance(date, dt.date) or date < self._min_date:
            self.stats.bad_date += 1
            return []
        pos = _latlon(msg)
        if pos is None:
            self.stats.malformed += 1
            return []
        lat, lon = pos
        self.stats.used += 1
        out, ep = self._epoch(tod)
        ep.has_rmc, ep.date, ep.lat, ep.lon = True, date, lat, lon
        ep.speed_mps = _float_or_none(_text(msg, "spd_over_grnd"), KNOT_MPS)
        ep.course_deg = _float_or_none(_text(msg, "true_course"))
        self._ref = dt.datetime.combine(date, _naive(tod))
        out.extend(self._date_held())
        if ep.has_gga:
            out.extend(self._complete())
        return out

    def _on_gga(self, msg: pynmea2.GGA) -> list[Fix]:
        tod = _cached_field(msg, "timestamp")
        if not isinstance(tod, dt.time):
            self.stats.malformed += 1
            return []
        gps_qual = _text(msg, "gps_qual")
        try:
            quality = int(gps_qual) if gps_qual != "" else 0
        except ValueError:
            self.stats.malformed += 1
            return []
        if quality == 0:
            self.stats.no_fix += 1
            return []
        pos = _latlon(msg)
        if pos is None:
            self.stats.malformed += 1
            return []
        lat, lon = pos
        self.stats.used += 1
        out, ep = self._epoch(tod)
        ep.has_gga, ep.quality = True, quality
        if not ep.has_rmc:
            ep.lat, ep.lon = lat, lon
        ep.altitude_m = _float_or_none(_text(msg, "altitude"))
        ep.num_sats = _int_or_none(_text(msg, "num_sats"))
        ep.hdop = _float_or_none(_text(msg, "horizontal_dil"))
        if ep.has_rmc:
            out.extend(self._complete())
        return out

    # -- epochs ------------------------------------------------------------------------
    def _epoch(self, tod: dt.time) -> tuple[list[Fix], _Epoch]:
        """The pending epoch for ``tod``; a pending epoch of another time is finished first."""
        out: list[Fix] = []
        if self._pending is not None and self._pending.tod != tod:
            out.extend(self._finish(self._pending))
            self._pending = None
        if self._pending is None:
            self._pending = _Epoch(tod=tod)
        return out, self._pending

    def _complete(self) -> list[Fix]:
        assert self._pending is not None
        ep, self._pending = self._pending, None
        return self._finish(ep)

    def _finish(self, ep: _Epoch) -> list[Fix]:
        if ep.date is None:
            ep.date = self._date_for(ep.tod)
        if ep.date is None:
            if len(self._undated) >= self._max_undated:
                self._undated.pop(0)
                self.stats.undated += 1
            self._undated.append(ep)
            return []
        return self._emit(ep)

    def _date_for(self, tod: dt.time) -> dt.date | None:
        """Date of a GGA time of day: the day nearest to the reference time, else the hint."""
        if self._ref is None:
            return self._date_hint
        cand = dt.datetime.combine(self._ref.date(), _naive(tod))
        if (cand - self._ref).total_seconds() > 43_200:
            cand -= dt.timedelta(days=1)
        elif (cand - self._ref).total_seconds() < -43_200:
            cand += dt.timedelta(days=1)
        return cand.date()

    def _date_held(self) -> list[Fix]:
        """Date and emit the GGA fixes that waited for this first RMC."""
        out: list[Fix] = []
        held, self._undated = self._undated, []
        for ep in held:
            ep.date = self._date_for(ep.tod)
            out.extend(self._emit(ep))
        return out

    def _emit(self, ep: _Epoch) -> list[Fix]:
        assert ep.date is not None and ep.lat is not None and ep.lon is not None
        stamp = dt.datetime.combine(ep.date, ep.tod)
        if stamp.tzinfo is None:
            stamp = stamp.replace(tzinfo=dt.UTC)
        t = (stamp - EPOCH).total_seconds()
        if self._last_t is not None and t <= self._last_t:
            self.stats.out_of_order += 1
            return []
        self._last_t = t
        self._ref = stamp.replace(tzinfo=None)
        self.stats.fixes += 1
        return [
            Fix(
                t=t,
                lat=ep.lat,
                lon=ep.lon,
                speed_mps=ep.speed_mps,
                course_deg=ep.course_deg,
                altitude_m=ep.altitude_m,
                quality=ep.quality,
                num_sats=ep.num_sats,
                hdop=ep.hdop,
            )
        ]


def parse_nmea(
    lines: Iterable[str],
    *,
    time_hint: float | None = None,
    date_hint: dt.date | None = None,
) -> tuple[list[Fix], NmeaStats]:
    """Parse a finished input (a capture file's lines): all its fixes and the counts."""
    parser = NmeaParser(time_hint=time_hint, date_hint=date_hint)
    fixes = list(parser.parse_lines(lines))
    return fixes, parser.stats


# -- helpers ---------------------------------------------------------------------------
def _split_sentences(text: str) -> list[str]:
    """Split a line at every sentence start (``$``); text before the first is kept too."""
    if text.count("$") <= 1:
        return [text]
    parts = text.split("$")
    pieces = ["$" + p for p in parts[1:] if p]
    if parts[0]:
        pieces.insert(0, parts[0])
    return pieces


def _checksum_ok(text: str) -> bool:
    body, star, cs = text.lstrip("$").partition("*")
    if not star or len(cs.strip()) != 2:
        return False
    try:
        return int(cs.strip(), 16) == nmea_checksum(body)
    except ValueError:
        return False


def nmea_checksum(body: str) -> int:
    """XOR of the characters between ``$`` and ``*`` (NMEA 0183 checksum, via pynmea2)."""
    return int(pynmea2.NMEASentence.checksum(body))


def _text(msg: pynmea2.NMEASentence, name: str) -> str:
    """The text of ``msg``'s field ``name`` ("" past the sentence's end): what pynmea2's
    attribute access gives for a field it does not convert, without its ``__getattr__``
    (a replay reads ~20 fields a fix)."""
    i = type(msg).name_to_idx[name]
    data = msg.data
    return data[i] if i < len(data) else ""


def _cached_field(msg: pynmea2.NMEASentence, name: str) -> object:
    """``msg.<name>`` as pynmea2 converts it, the conversion done once per distinct text:
    an RMC's date is the same all day and an epoch's RMC and GGA share their time, and
    pynmea2 converts on every access (the date with ``strptime``)."""
    raw = _text(msg, name)
    return None if raw == "" else _converted(type(msg).fields[type(msg).name_to_idx[name]][2], raw)


@functools.lru_cache(maxsize=256)
def _converted(convert: Callable[[str], object], raw: str) -> object:
    """What pynmea2's attribute access gives: ``convert(raw)``, or ``raw`` if that fails."""
    try:
        return convert(raw)
    except Exception:
        return raw


def _latlon(msg: pynmea2.RMC | pynmea2.GGA) -> tuple[float, float] | None:
    """Decimal degrees of a sentence's position, or None when the fields are empty or torn:
    pynmea2's ``latitude``/``longitude`` (its ``dm_to_sd``, the sign from the hemisphere,
    0 for another letter) from the fields' text."""
    lat, lon = _text(msg, "lat"), _text(msg, "lon")
    if not lat or not lon:
        return None
    try:
        return (
            _signed(dm_to_sd(lat), _text(msg, "lat_dir"), "N", "S"),
            _signed(dm_to_sd(lon), _text(msg, "lon_dir"), "E", "W"),
        )
    except (ValueError, TypeError):
        return None


def _signed(degrees: float, hemisphere: str, plus: str, minus: str) -> float:
    """pynmea2's ``LatLonFix`` sign rule for one coordinate."""
    if hemisphere == plus:
        return degrees
    if hemisphere == minus:
        return -degrees
    return 0.0


def _naive(tod: dt.time) -> dt.time:
    return tod.replace(tzinfo=None)


def _float_or_none(text: str, scale: float = 1.0) -> float | None:
    """A field's number as pynmea2's ``float`` conversion reads it, or None (empty, torn)."""
    if text == "":
        return None
    try:
        return float(text) * scale
    except ValueError:
        return None


def _int_or_none(text: str) -> int | None:
    if text == "":
        return None
    try:
        return int(text)
    except ValueError:
        return None
