"""Log-in throttling and a bound on concurrent password hashes.

Each log-in attempt counts against its user name and its client address (sliding
windows, server/services/rate_limit.py); over either limit the answer is 429 with
``Retry-After``. A successful log-in forgets the account's count (not the address's).
Verifying a password is an argon2 hash (~64 MiB, tens of ms of CPU), so at most
``slots`` run at once, each in a worker thread (the event loop never hashes); when all
slots are busy the answer is 429 at once instead of a queue of hashes that starves
uploads and map reads of memory, CPU and threads.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

import anyio.to_thread
from sqlalchemy.orm import Session

from server.errors import NotAuthenticatedError, TooManyRequestsError
from server.models import User
from server.services import users as user_service
from server.services.rate_limit import RateLimiter
from server.settings import Settings

T = TypeVar("T")

WRONG_CREDENTIALS = "wrong username or password"
"""The one answer to a wrong user name and to a wrong password (they must not differ)."""
BUSY_RETRY_AFTER_S = 1
"""What ``Retry-After`` says when every hash slot is busy: hashes take tens of ms."""


class LoginGuard:
    """The per-account and per-address limiters and the hash slots of one server process."""

    def __init__(self, settings: Settings, *, clock: Callable[[], float] = time.monotonic) -> None:
        window_s = settings.login_window_s
        self.per_account = RateLimiter(settings.login_attempts_per_account, window_s, clock=clock)
        self.per_address = RateLimiter(settings.login_attempts_per_address, window_s, clock=clock)
        self.slots = threading.BoundedSemaphore(settings.password_hash_slots)

    def admit(self, username: str, address: str) -> None:
        """Count one attempt; TooManyRequestsError when the account or the address is over."""
        for limiter, key, what in (
            (self.per_account, username.casefold(), "this user name"),
            (self.per_address, address, "this address"),
        ):
            wait_s = limiter.hit(key)
            if wait_s is not None:
                raise TooManyRequestsError(
                    f"too many log-in attempts for {what} "
                    f"(at most {limiter.limit} per {limiter.window_s:g} s); "
                    f"try again in {wait_s} s",
                    retry_after_s=wait_s,
                )

    def succeeded(self, username: str) -> None:
        self.per_account.reset(username.casefold())

    async def authenticate(
        self, session: Session, username: str, password: str, address: str
    ) -> User:
        """The user with these credentials (401 if wrong), throttled (429) and bounded."""
        self.admit(username, address)
        user = await self.hash_bounded(
            lambda: user_service.authenticate(session, username, password)
        )
        if user is None:
            raise NotAuthenticatedError(WRONG_CREDENTIALS)
        self.succeeded(username)
        return user

    async def hash_bounded(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` (which verifies a password) in a worker thread, if a slot is free."""
        if not self.slots.acquire(blocking=False):
            raise TooManyRequestsError(
                "the server is checking too many passwords at once; "
                f"try again in {BUSY_RETRY_AFTER_S} s",
                retry_after_s=BUSY_RETRY_AFTER_S,
            )
        try:
            return await anyio.to_thread.run_sync(fn)
        finally:
            self.slots.release()
