"""The parser's field access (cached conversions, the fields' text, positions) gives what
pynmea2's own attribute access gives."""

from __future__ import annotations

from collections.abc import Callable

import pynmea2
import pytest

from edge_agent.gps.nmea import _cached_field, _float_or_none, _int_or_none, _latlon, _text
from tests.edge_agent.conftest import NMEA_DATA

_EXTRA = [  # fields that do not convert: pynmea2 then hands back the text itself
    "$GPRMC,250000.00,A,4458.2000,N,09312.0000,W,13.5,0.0,321399,,,A",
    "$GPRMC,1000,A,4458.2000,N,09312.0000,W,13.5,0.0,,,,A",
    "$GPGGA,,4458.2000,N,09312.0000,W,1,08,0.9,280.0,M,-30.0,M,,",
    "$GPRMC,100000.00,A,4458.2000,N",
    # positions pynmea2 reads as 0 (a hemisphere it does not know, a "0") or cannot read
    "$GPRMC,100000.00,A,4458.2000,X,09312.0000,W,13.5,0.0,131225,,,A",
    "$GPGGA,100000.00,0,S,0,E,1,08,0.9,280.0,M,-30.0,M,,",
    "$GPRMC,100000.00,A,4458.2000,S,09312.0000,,x,,131225,,,A",
    "$GPGGA,100000.00,44x8.2000,N,09312.0000,W,q,,0.9,2e1,M,-30.0,M,,",
    "$GPRMC,100000.00,A,4458.2000,N,931,E,nan,inf,131225,,,A",
    "$GPGGA,100000.00,4458.2000,N,,W,1.0,8.5,,,M,-30.0,M,,",
]


def _sentences() -> list[pynmea2.NMEASentence]:
    lines = [*_EXTRA]
    for log in sorted(NMEA_DATA.glob("*.log")):
        lines += log.read_text(encoding="utf-8").splitlines()
    out = []
    for line in lines:
        try:
            out.append(pynmea2.parse(line.strip()))
        except (pynmea2.ParseError, ValueError, TypeError, IndexError):
            continue
    return [m for m in out if isinstance(m, pynmea2.RMC | pynmea2.GGA)]


@pytest.mark.parametrize("name", ["timestamp", "datestamp"])
def test_cached_conversions_equal_pynmea2s_attributes(name: str) -> None:
    msgs = [m for m in _sentences() if name in type(m).name_to_idx]
    assert len(msgs) > 30
    got = [_cached_field(m, name) for m in msgs]
    assert got == [getattr(m, name) for m in msgs]
    assert any(isinstance(v, str) for v in got), "the unconvertible fields are compared too"
    assert any(v is None for v in got)


def _pynmea2_latlon(msg: pynmea2.RMC | pynmea2.GGA) -> tuple[float, float] | None:
    """The position as pynmea2's properties give it (the parser's reading before its own)."""
    if not msg.lat or not msg.lon:
        return None
    try:
        return float(msg.latitude), float(msg.longitude)
    except (ValueError, TypeError):
        return None


def test_positions_equal_pynmea2s_latitude_and_longitude() -> None:
    msgs = _sentences()
    got = [_latlon(m) for m in msgs]
    want = [_pynmea2_latlon(m) for m in msgs]
    assert [None if p is None else tuple(map(repr, p)) for p in got] == [
        None if p is None else tuple(map(repr, p)) for p in want
    ]  # repr: the same floats, the sign of a zero included
    assert None in got and (0.0, 0.0) in got and any(p and p[0] < 0 for p in got)


@pytest.mark.parametrize(
    ("name", "read"),
    [
        ("status", str),
        ("spd_over_grnd", _float_or_none),
        ("true_course", _float_or_none),
        ("gps_qual", _int_or_none),
        ("num_sats", _int_or_none),
        ("horizontal_dil", _float_or_none),
        ("altitude", _float_or_none),
    ],
)
def test_fields_read_from_their_text_equal_pynmea2s_attributes(
    name: str, read: Callable[[str], object]
) -> None:
    """Each field read from its text gives what reading pynmea2's attribute gave: the
    same number, or None where that conversion failed (empty, torn)."""
    msgs = [m for m in _sentences() if name in type(m).name_to_idx]
    assert len(msgs) > 30

    def old(m: pynmea2.NMEASentence) -> object:
        v = getattr(m, name)
        if read is str:
            return v
        if v is None or v == "":
            return None
        try:
            return (float if read is _float_or_none else int)(v)
        except (TypeError, ValueError):
            return None

    got = [read(_text(m, name)) for m in msgs]
    assert [repr(v) for v in got] == [repr(old(m)) for m in msgs]
    if read is not str:
        assert None in got and any(v is not None for v in got)
