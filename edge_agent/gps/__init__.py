"""GPS input: NMEA 0183 parsing (pynmea2), fixes, and the wheel's position between fixes."""

from edge_agent.gps.nmea import Fix, NmeaParser, NmeaStats, parse_nmea
from edge_agent.gps.position import DeadReckoner, FixTrack, Position, PositionArrays

__all__ = [
    "DeadReckoner",
    "Fix",
    "FixTrack",
    "NmeaParser",
    "NmeaStats",
    "Position",
    "PositionArrays",
    "parse_nmea",
]
