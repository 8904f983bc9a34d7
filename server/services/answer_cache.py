"""Map answers kept in memory by their ETag, so the same question at the same data version
is answered once per server process, whoever asks it.

The ETag (``http_cache``) is made of the data version, the path, every query parameter and
the μ threshold, so an answer stored under it is the answer for as long as the tag holds:
when anything the map depends on changes, so does the tag, and the old entry is simply
never asked for again (least recently used entries go first, within ``max_bytes``). A
browser's own copy is revalidated with a 304; this cache serves the other supervisors, a
wall screen, a new tab, or tiles the browser let go. Requests without an ETag (no
``since``: a window moving with the clock) are not kept.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from fastapi import Request

MAX_BYTES = 64 * 1024 * 1024
"""answers kept per server process (a whole-area pieces map is ~3 MB, a tile ≤ 0.3 MB)"""


class AnswerCache:
    """A thread-safe LRU of answer bodies (bytes) by ETag, bounded in bytes."""

    def __init__(self, max_bytes: int = MAX_BYTES) -> None:
        self._max_bytes = max_bytes
        self._bytes = 0
        self._items: OrderedDict[str, bytes] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, etag: str | None) -> bytes | None:
        if etag is None:
            return None
        with self._lock:
            body = self._items.get(etag)
            if body is not None:
                self._items.move_to_end(etag)
            return body

    def put(self, etag: str | None, body: bytes) -> None:
        if etag is None or len(body) > self._max_bytes // 2:
            return
        with self._lock:
            old = self._items.pop(etag, None)
            self._bytes -= len(old) if old is not None else 0
            self._items[etag] = body
            self._bytes += len(body)
            while self._bytes > self._max_bytes:
                _, dropped = self._items.popitem(last=False)
                self._bytes -= len(dropped)


def for_app(request: Request) -> AnswerCache:
    """The app's answer cache (made on first use; one per app, so tests stay apart)."""
    cache: AnswerCache | None = getattr(request.app.state, "answer_cache", None)
    if cache is None:
        cache = request.app.state.answer_cache = AnswerCache()
    return cache
