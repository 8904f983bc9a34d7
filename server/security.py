"""Secrets: password hashes (argon2 via pwdlib), truck tokens, signed user tokens.

Truck tokens are 256-bit random strings, so a fast SHA-256 digest is enough to store
them (a slow password hash would cost ~50 ms of CPU on every upload for no gain);
passwords are low-entropy and get argon2. User sessions (cookie) and user API tokens
(bearer) are itsdangerous-signed, time-limited payloads naming the user; every request
re-reads the user, so deactivating an account ends its sessions at once.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass

from itsdangerous import BadSignature, URLSafeTimedSerializer
from pwdlib import PasswordHash

TRUCK_TOKEN_PREFIX = "fmt_"
USER_TOKEN_PREFIX = "fmu_"
SESSION_COOKIE = "fm_session"
SESSION_MAX_AGE_S = 12 * 3600
"""A browser session lasts one long shift."""
API_TOKEN_MAX_AGE_S = 30 * 24 * 3600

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


@dataclass(frozen=True)
class UserTokens:
    """Signs and reads user session cookies and user bearer tokens with the server key."""

    secret_key: str

    def _serializer(self, purpose: str) -> URLSafeTimedSerializer:
        return URLSafeTimedSerializer(self.secret_key, salt=f"frictionmap.{purpose}")

    def issue(self, user_id: int, purpose: str) -> str:
        """A signed token for ``user_id``; ``purpose`` is ``session`` or ``api``."""
        signed = self._serializer(purpose).dumps({"uid": user_id})
        return USER_TOKEN_PREFIX + signed if purpose == "api" else signed

    def read(self, token: str, purpose: str) -> int | None:
        """The user id in a valid, unexpired token, else None."""
        max_age = API_TOKEN_MAX_AGE_S if purpose == "api" else SESSION_MAX_AGE_S
        if purpose == "api":
            if not token.startswith(USER_TOKEN_PREFIX):
                return None
            token = token[len(USER_TOKEN_PREFIX) :]
        try:
            payload = self._serializer(purpose).loads(token, max_age=max_age)
        except BadSignature:
            return None
        uid = payload.get("uid") if isinstance(payload, dict) else None
        return uid if isinstance(uid, int) else None
