"""Where a webhook may point: http(s) URLs, and by default only public addresses.

The threat (docs/server.md, alerts): a webhook makes the server send requests to a URL
of someone's choosing. Without a check, an admin account (or whoever took one over)
could aim it at the server's own network: the database's host, a cloud metadata service
on 169.254.169.254, an admin port on localhost. So a URL must be http or https, carry no
user name or password, and (unless ``webhook_allow_private``) every address its host
resolves to must be public. The check runs when the webhook is made and again before each
delivery (a name can be re-pointed later); redirects are never followed, and nothing of
the answer is kept but its status code and a short excerpt of an error.
"""

from __future__ import annotations

import ipaddress
import socket
from urllib.parse import urlsplit

from server.errors import FieldProblem, InvalidInputError

MAX_URL_LENGTH = 2048


class TargetRefusedError(Exception):
    """The URL may not be reached (says why)."""


def check_url_form(url: str) -> str:
    """The URL if it is an absolute http(s) URL with a host and no credentials."""
    if len(url) > MAX_URL_LENGTH:
        raise TargetRefusedError(f"is longer than {MAX_URL_LENGTH} characters")
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https"):
        raise TargetRefusedError("must start with http:// or https://")
    if not parts.hostname:
        raise TargetRefusedError("has no host")
    if parts.username is not None or parts.password is not None:
        raise TargetRefusedError("may not carry a user name or password (use the signature)")
    try:
        parts.port  # noqa: B018  (raises on a port out of range)
    except ValueError as exc:
        raise TargetRefusedError("has a port that is not a number from 0 to 65535") from exc
    if any(c.isspace() or ord(c) < 0x20 for c in url):
        raise TargetRefusedError("contains white space or control characters")
    return url


def is_public(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_global and not ip.is_multicast


def check_reachable(url: str, allow_private: bool) -> None:
    """Refuse a URL whose host resolves to a non-public address (unless allowed)."""
    check_url_form(url)
    if allow_private:
        return
    parts = urlsplit(url)
    host = parts.hostname or ""
    try:
        infos = socket.getaddrinfo(host, parts.port or 443, proto=socket.IPPROTO_TCP)
    except (OSError, UnicodeError) as exc:
        raise TargetRefusedError(f"host {host!r} does not resolve") from exc
    for info in infos:
        address = str(info[4][0])
        if not is_public(address):
            raise TargetRefusedError(
                f"host {host!r} resolves to {address}, which is not a public address "
                "(set FRICTIONMAP_WEBHOOK_ALLOW_PRIVATE to allow it)"
            )


def validated_url(url: str, allow_private: bool) -> str:
    """For the API: the URL, or a 422 naming the ``url`` field and what is wrong."""
    try:
        check_reachable(url, allow_private)
    except TargetRefusedError as exc:
        message = f"the URL {exc}"
        raise InvalidInputError(
            message, [FieldProblem(field="url", message=message, type="url_refused")]
        ) from exc
    return url
