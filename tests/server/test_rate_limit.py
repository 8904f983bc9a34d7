"""The sliding-window limiter, driven by a test clock."""

from __future__ import annotations

import pytest

from server.services.rate_limit import RateLimiter


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_allows_limit_hits_then_says_how_long_to_wait() -> None:
    clock = Clock()
    limiter = RateLimiter(3, 60.0, clock=clock)
    assert [limiter.hit("a") for _ in range(3)] == [None, None, None]
    clock.now += 10
    assert limiter.hit("a") == 50
    assert limiter.hit("b") is None  # keys are independent


def test_window_slides_and_refusals_do_not_extend_it() -> None:
    clock = Clock()
    limiter = RateLimiter(2, 10.0, clock=clock)
    limiter.hit("a")
    clock.now += 5
    limiter.hit("a")
    for _ in range(20):
        assert limiter.hit("a") is not None
    clock.now += 5.5  # the first hit has left the window
    assert limiter.hit("a") is None
    assert limiter.hit("a") is not None


def test_reset_forgets_a_key() -> None:
    limiter = RateLimiter(1, 60.0, clock=Clock())
    limiter.hit("a")
    assert limiter.hit("a") is not None
    limiter.reset("a")
    assert limiter.hit("a") is None


def test_key_table_is_bounded() -> None:
    limiter = RateLimiter(1, 60.0, clock=Clock(), max_keys=100)
    for i in range(1000):
        limiter.hit(f"k{i}")
    assert len(limiter._hits) == 100
    assert limiter.hit("k0") is None  # evicted, so allowed again


def test_rejects_nonsense_configuration() -> None:
    with pytest.raises(ValueError, match="limit >= 1"):
        RateLimiter(0, 1.0)
