"""Conditional GETs of the map: a weak ETag from the data version and the request, and
304 Not Modified when the caller's ``If-None-Match`` still matches.

The data version is one cheap query over small tables, read in the same (read) session
as the answer and *before* it, so an answer is never newer-labelled than its data:

* runs: count, Σ(observations + events), Σ last receipt time: every stored upload batch
  changes it (the counts only grow, receipt times only move forward);
* the map-refresh queue: count and Σ queue time: a refresh that finishes (or fails and
  re-queues) changes it; aggregates change only in a refresh;
* routes and treatment segments: count and Σ ``updated_at``: any edit, add or delete;
* the observation partitions: a dropped month changes the raw-observation layers.

Sums rather than maxima, so a transaction that commits after a younger one still
changes the version. The ETag also covers the path, every query parameter and the μ
threshold. A request without ``since`` gets no ETag: its window moves with the clock.
A missing ``until`` means "up to now", which holds the same data while nothing newer
is stored (hence a weak ETag: the answer's echoed window end may differ).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

from fastapi import Response
from sqlalchemy import text
from sqlalchemy.orm import Session

_DATA_VERSION = text(
    "SELECT concat_ws(':', "
    "(SELECT concat_ws('/', count(*), sum(observation_count + event_count), "
    "  sum(extract(epoch FROM last_received_at))) FROM runs), "
    "(SELECT concat_ws('/', count(*), sum(extract(epoch FROM queued_at))) "
    "  FROM map_refresh_queue), "
    "(SELECT concat_ws('/', count(*), sum(extract(epoch FROM updated_at))) FROM routes), "
    "(SELECT concat_ws('/', count(*), sum(extract(epoch FROM updated_at))) "
    "  FROM treatment_segments), "
    "(SELECT count(*) FROM pg_inherits WHERE inhparent = 'observations'::regclass))"
)
NOT_MODIFIED: dict[int | str, dict[str, str]] = {
    304: {"description": "unchanged since the ETag in If-None-Match (requests with `since`)"}
}
"""the 304 answer, for a route's ``responses``"""
NO_CACHE = "private, no-cache"
"""keep the answer, but ask (If-None-Match) before every use: a 304 costs ~nothing"""


def data_version(session: Session) -> str:
    """A string that changes whenever anything the map answers depend on changes."""
    return str(session.execute(_DATA_VERSION).scalar_one())


def etag_for(version: str, path: str, params: Sequence[tuple[str, str]], extra: str) -> str:
    key = "\n".join([version, path, *(f"{k}={v}" for k, v in sorted(params)), extra])
    return f'W/"{hashlib.sha256(key.encode()).hexdigest()[:32]}"'


def matches(if_none_match: str | None, etag: str) -> bool:
    """Weak comparison of ``etag`` against an If-None-Match list (RFC 9110 §13.1.2)."""
    if not if_none_match:
        return False
    opaque = etag.removeprefix("W/")
    for candidate in if_none_match.split(","):
        candidate = candidate.strip()
        if candidate == "*" or candidate.removeprefix("W/") == opaque:
            return True
    return False


@dataclass(frozen=True)
class Conditional:
    """The ETag of this request's answer (None: not cacheable) and whether the caller's
    copy is current."""

    etag: str | None
    current: bool

    def not_modified(self, cache_control: str = NO_CACHE) -> Response:
        return Response(status_code=304, headers=self._headers(cache_control))

    def tag(self, response: Response, cache_control: str = NO_CACHE) -> Response:
        """``response`` with the ETag (when cacheable) and Cache-Control set."""
        response.headers.update(self._headers(cache_control))
        return response

    def _headers(self, cache_control: str) -> dict[str, str]:
        headers = {"Cache-Control": cache_control}
        if self.etag:
            headers["ETag"] = self.etag
        return headers


def conditional(
    session: Session,
    path: str,
    params: Sequence[tuple[str, str]],
    if_none_match: str | None,
    extra: str,
) -> Conditional:
    """The conditional state of a map GET (``extra``: server settings the answer uses)."""
    if "since" not in {k for k, _ in params}:
        return Conditional(None, False)
    etag = etag_for(data_version(session), path, params, extra)
    return Conditional(etag, matches(if_none_match, etag))
