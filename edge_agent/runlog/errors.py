"""The one error a run log raises: it names the file, the line (when there is one) and why."""

from __future__ import annotations

from pathlib import Path


class RunLogError(ValueError):
    """A run directory, or a file in it, does not follow ``friction-log/1``.

    ``str(err)`` reads ``PATH:LINE: reason`` (``PATH: reason`` when no line applies),
    the form editors and terminals turn into links.
    """

    def __init__(self, path: Path | str, reason: str, line: int | None = None) -> None:
        self.path = Path(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {reason}")
