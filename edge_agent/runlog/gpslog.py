"""``gps.nmea``: the receiver's NMEA 0183 sentences, one per line, read as fixes."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from edge_agent.gps.nmea import Fix, NmeaParser
from edge_agent.runlog.closing import Closing
from edge_agent.runlog.errors import RunLogError


def iter_fixes(
    path: Path | str, parser: NmeaParser | None = None, *, time_hint: float | None = None
) -> Iterator[Fix]:
    """Stream the fixes of a ``gps.nmea`` file; bad sentences are counted in ``parser.stats``.

    Pass your own ``parser`` to read its :class:`~edge_agent.gps.nmea.NmeaStats` afterwards.
    ``time_hint`` (the run's clock, seconds since 1970 UTC) dates a GGA-only log; it is
    used only when no ``parser`` is given.
    """
    p = Path(path)
    parser = parser if parser is not None else NmeaParser(time_hint=time_hint)
    try:
        f = p.open("r", encoding="ascii", errors="replace", newline=None)
    except FileNotFoundError:
        raise RunLogError(p, "file not found") from None
    except OSError as exc:
        raise RunLogError(p, f"cannot read: {exc}") from None
    with f:
        yield from parser.parse_lines(f)


class NmeaWriter(Closing):
    """Appends NMEA sentences to ``gps.nmea`` (CRLF-free, one sentence per line)."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._f: IO[str] = self.path.open("w", encoding="ascii", newline="\n")
        self.sentences = 0

    def write(self, sentence: str) -> None:
        """Write one sentence (``$...*hh``); the line end is added."""
        self._f.write(sentence.rstrip("\r\n") + "\n")
        self.sentences += 1

    def write_all(self, sentences: Iterable[str]) -> None:
        for s in sentences:
            self.write(s)

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()
