"""The parser's cached field conversions give what pynmea2's own attribute access gives."""

from __future__ import annotations

import pynmea2
import pytest

from edge_agent.gps.nmea import _cached_field
from tests.edge_agent.conftest import NMEA_DATA

_EXTRA = [  # fields that do not convert: pynmea2 then hands back the text itself
    "$GPRMC,250000.00,A,4458.2000,N,09312.0000,W,13.5,0.0,321399,,,A",
    "$GPRMC,1000,A,4458.2000,N,09312.0000,W,13.5,0.0,,,,A",
    "$GPGGA,,4458.2000,N,09312.0000,W,1,08,0.9,280.0,M,-30.0,M,,",
    "$GPRMC,100000.00,A,4458.2000,N",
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
