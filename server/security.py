"""Secrets: password hashes (argon2 via pwdlib), truck tokens, signed user tokens, the key.

Truck tokens are 256-bit random strings, so a fast SHA-256 digest is enough to store
them (a slow password hash would cost ~50 ms of CPU on every upload for no gain);
passwords are low-entropy and get argon2. User sessions (cookie) and user API tokens
(bearer) are itsdangerous-signed, time-limited payloads naming the user and the user's
token version; every request re-reads the user, so bumping the version (log-out,
password, role or activity change) ends every session and token issued before.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

from itsdangerous import BadSignature, TimestampSigner, URLSafeTimedSerializer
from pwdlib import PasswordHash

from server.settings import Settings

TRUCK_TOKEN_PREFIX = "fmt_"
USER_TOKEN_PREFIX = "fmu_"
SESSION_COOKIE = "fm_session"
SESSION_MAX_AGE_S = 12 * 3600
"""A browser session lasts one long shift."""
API_TOKEN_MAX_AGE_S = 30 * 24 * 3600
"""An API client's bearer token lasts 30 days (unless the user's token version moves)."""

PUBLIC_SECRET_KEYS = frozenset({"change-me-in-production", "change-me", "secret", "changeme"})
"""Keys that were published as defaults (in this repository or commonly): never sign with them."""
SECRET_KEY_FILE = "secret_key"
"""Name of the generated key's file inside the data dir."""

_password_hash = PasswordHash.recommended()


def hash_password(password: str) -> str:
    return _password_hash.hash(password)


def verify_password(password: str, password_hash: str) -> bool:
    return _password_hash.verify(password, password_hash)


def new_truck_token() -> str:
    """A fresh truck token; shown once, stored only as ``token_digest``."""
    return TRUCK_TOKEN_PREFIX + secrets.token_urlsafe(32)


def token_digest(token: str) -> str:
    """Hex SHA-256 of a truck token (what the database stores and looks up)."""
    return hashlib.sha256(token.encode()).hexdigest()


class InsecureSecretKeyError(ValueError):
    """The configured signing key is empty or a published default."""


def check_secret_key(key: str) -> str:
    """``key`` if it may sign tokens; else InsecureSecretKeyError naming the variable."""
    if not key or key in PUBLIC_SECRET_KEYS:
        raise InsecureSecretKeyError(
            f"FRICTIONMAP_SECRET_KEY is {'empty' if not key else 'a published default'}: "
            "set it to a long random value, or leave it unset to have one generated"
        )
    return key


def load_or_create_secret_key(data_dir: Path) -> str:
    """The key in ``data_dir/secret_key``, made (random, 256 bits, mode 0600) if missing.

    Made with an exclusive link, so server processes starting together agree on one key.
    """
    path = data_dir / SECRET_KEY_FILE
    if not path.exists():
        data_dir.mkdir(parents=True, exist_ok=True)
        tmp = data_dir / f".{SECRET_KEY_FILE}.{os.getpid()}.{secrets.token_hex(4)}"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            with os.fdopen(fd, "w") as f:
                f.write(secrets.token_urlsafe(32) + "\n")
            with contextlib.suppress(FileExistsError):  # another process made it first
                os.link(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
    if path.stat().st_mode & 0o077:
        os.chmod(path, 0o600)
    return check_secret_key(path.read_text().strip())


def resolve_secret_key(settings: Settings) -> str:
    """The configured key (refused if empty or published), else the data dir's generated one."""
    if settings.secret_key:
        return check_secret_key(settings.secret_key)
    return load_or_create_secret_key(settings.data_dir)


def _clocked_signer(clock: Callable[[], float]) -> type[TimestampSigner]:
    class ClockedSigner(TimestampSigner):
        def get_timestamp(self) -> int:
            return int(clock())

    return ClockedSigner


@dataclass(frozen=True)
class TokenClaims:
    """What a valid user token says: whose it is and at which token version it was issued."""

    user_id: int
    version: int


@dataclass(frozen=True)
class UserTokens:
    """Signs and reads user session cookies and user bearer tokens with the server key.

    Refuses an empty or published key. ``clock`` (seconds since the epoch) is injected so
    tests drive expiry instead of waiting.
    """

    secret_key: str
    clock: Callable[[], float] = field(default=time.time, compare=False)

    def __post_init__(self) -> None:
        check_secret_key(self.secret_key)

    def _serializer(self, purpose: str) -> URLSafeTimedSerializer:
        return URLSafeTimedSerializer(
            self.secret_key, salt=f"frictionmap.{purpose}", signer=_clocked_signer(self.clock)
        )

    def issue(self, user_id: int, purpose: str, *, version: int) -> str:
        """A signed token for ``user_id`` at token ``version``; ``purpose`` is session or api."""
        signed = self._serializer(purpose).dumps({"uid": user_id, "ver": version})
        return USER_TOKEN_PREFIX + signed if purpose == "api" else signed

    def read(self, token: str, purpose: str) -> TokenClaims | None:
        """The claims of a valid, unexpired token, else None."""
        max_age = API_TOKEN_MAX_AGE_S if purpose == "api" else SESSION_MAX_AGE_S
        if purpose == "api":
            if not token.startswith(USER_TOKEN_PREFIX):
                return None
            token = token[len(USER_TOKEN_PREFIX) :]
        try:
            payload = self._serializer(purpose).loads(token, max_age=max_age)
        except BadSignature:
            return None
        if not isinstance(payload, dict):
            return None
        uid, ver = payload.get("uid"), payload.get("ver")
        if type(uid) is not int or type(ver) is not int:
            return None
        return TokenClaims(uid, ver)


def safe_next_path(target: str | None, default: str = "/map") -> str:
    """``target`` if it is a path on this origin (as a browser would resolve it), else default.

    Browsers treat ``\\`` like ``/`` and drop tabs and newlines before parsing, so
    ``/\\evil.example`` or ``/\\t/evil.example`` would leave the origin: any backslash or
    control character is refused outright, then the rest must parse as a bare path that
    starts with a single ``/``.
    """
    if not target or any(c == "\\" or ord(c) < 0x20 or ord(c) == 0x7F for c in target):
        return default
    parts = urlsplit(target)
    if parts.scheme or parts.netloc or not target.startswith("/") or target.startswith("//"):
        return default
    return target
