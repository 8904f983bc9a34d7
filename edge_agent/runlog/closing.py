"""``with`` support shared by the run-log writers."""

from __future__ import annotations

from typing import Self


class Closing:
    """A writer usable as ``with Writer(...) as w:``; leaving the block calls ``close()``."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
