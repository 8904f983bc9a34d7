"""Webhook signatures: HMAC-SHA256 over ``"<timestamp>.<body>"``, like Stripe's.

The header ``Frictionmap-Signature: t=<unix seconds>,v1=<hex digest>`` lets a receiver
check that the body came from us (the per-webhook secret) and is fresh (the timestamp is
signed too, so an old delivery replayed later fails a receiver's tolerance check).
"""

from __future__ import annotations

import hashlib
import hmac
import secrets

SIGNATURE_HEADER = "Frictionmap-Signature"
EVENT_HEADER = "Frictionmap-Event"
DELIVERY_HEADER = "Frictionmap-Delivery"
SECRET_PREFIX = "whsec_"
DEFAULT_TOLERANCE_S = 300


def new_secret() -> str:
    """A fresh webhook secret (256 bits, URL-safe)."""
    return SECRET_PREFIX + secrets.token_urlsafe(32)


def signature(secret: str, timestamp_s: int, body: bytes) -> str:
    """The hex HMAC-SHA256 of ``"<timestamp>.<body>"`` under ``secret``."""
    signed = str(timestamp_s).encode() + b"." + body
    return hmac.new(secret.encode(), signed, hashlib.sha256).hexdigest()


def signature_header(secret: str, timestamp_s: int, body: bytes) -> str:
    return f"t={timestamp_s},v1={signature(secret, timestamp_s, body)}"


def verify(
    secret: str,
    header: str,
    body: bytes,
    now_s: float,
    tolerance_s: float = DEFAULT_TOLERANCE_S,
) -> bool:
    """What a receiver does: the header parses, the timestamp is within ``tolerance_s`` of
    ``now_s`` and one ``v1`` signature matches (compared in constant time)."""
    parts: dict[str, list[str]] = {}
    for item in header.split(","):
        key, sep, value = item.strip().partition("=")
        if sep:
            parts.setdefault(key, []).append(value)
    try:
        timestamp_s = int(parts["t"][0])
    except (KeyError, ValueError):
        return False
    if abs(now_s - timestamp_s) > tolerance_s:
        return False
    expected = signature(secret, timestamp_s, body)
    return any(hmac.compare_digest(expected, v) for v in parts.get("v1", []))
