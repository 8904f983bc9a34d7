"""In-process rate limiting: a sliding-window counter per key (account, client address).

One limiter object per concern (log-ins per account, log-ins per address, the public
feed per address). State lives in memory, so each server process limits on its own:
with N worker processes a client gets at most N times the limit (said in docs/server.md).
The clock is injected, so tests drive it instead of sleeping.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable


class RateLimiter:
    """At most ``limit`` hits per ``window_s`` seconds for each key.

    ``hit(key)`` records an attempt and returns ``None`` when it is allowed, or the
    number of whole seconds after which the next attempt would be (for ``Retry-After``).
    Refused attempts are not recorded, so a client that keeps trying is not locked out
    for longer than the window. At most ``max_keys`` keys are kept (least recently
    used dropped first), so a flood of distinct keys cannot grow memory without bound.
    """

    def __init__(
        self,
        limit: int,
        window_s: float,
        *,
        clock: Callable[[], float] = time.monotonic,
        max_keys: int = 100_000,
    ) -> None:
        if limit < 1 or window_s <= 0:
            raise ValueError(f"need limit >= 1 and window_s > 0, got {limit}, {window_s}")
        self.limit = limit
        self.window_s = window_s
        self._clock = clock
        self._max_keys = max_keys
        self._hits: OrderedDict[str, deque[float]] = OrderedDict()
        self._lock = threading.Lock()

    def hit(self, key: str) -> int | None:
        """Record one attempt for ``key``; ``None`` if allowed, else seconds to wait."""
        now = self._clock()
        with self._lock:
            hits = self._hits.get(key)
            if hits is None:
                hits = deque()
                self._hits[key] = hits
                while len(self._hits) > self._max_keys:
                    self._hits.popitem(last=False)
            else:
                self._hits.move_to_end(key)
            while hits and hits[0] <= now - self.window_s:
                hits.popleft()
            if len(hits) >= self.limit:
                return max(1, math.ceil(hits[0] + self.window_s - now))
            hits.append(now)
            return None

    def reset(self, key: str) -> None:
        """Forget ``key``'s attempts (after a successful log-in, say)."""
        with self._lock:
            self._hits.pop(key, None)
