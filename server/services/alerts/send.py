"""Carrying an alert: a signed JSON POST to a webhook (httpx), or an e-mail (smtplib).

Each returns an :class:`Outcome` instead of raising, so the worker can log the attempt
and schedule the next one; ``permanent`` says a retry cannot help.
"""

from __future__ import annotations

import json
import smtplib
import ssl
from dataclasses import dataclass
from email.message import EmailMessage
from typing import Any

import httpx

from server.services.alerts import signing, targets
from server.settings import Settings

USER_AGENT = "frictionmap-alerts/1"


@dataclass(frozen=True)
class Outcome:
    ok: bool
    status_code: int | None = None
    error: str = ""
    permanent: bool = False


def payload_body(payload: dict[str, Any]) -> bytes:
    """The JSON body, byte for byte what is signed."""
    return json.dumps(payload, separators=(",", ":"), ensure_ascii=False).encode()


def post_webhook(
    client: httpx.Client,
    url: str,
    secret: str,
    payload: dict[str, Any],
    *,
    timestamp_s: int,
    allow_private: bool,
) -> Outcome:
    """POST the payload to ``url`` signed with ``secret``; 2xx is delivered. Redirects are
    not followed and nothing of the answer but its status is kept (docs/server.md)."""
    try:
        targets.check_reachable(url, allow_private)
    except targets.TargetRefusedError as exc:
        return Outcome(False, error=f"the URL {exc}", permanent=True)
    body = payload_body(payload)
    headers = {
        "Content-Type": "application/json",
        "User-Agent": USER_AGENT,
        signing.SIGNATURE_HEADER: signing.signature_header(secret, timestamp_s, body),
        signing.EVENT_HEADER: str(payload["kind"]),
        signing.DELIVERY_HEADER: str(payload["delivery_id"]),
    }
    try:
        response = client.post(url, content=body, headers=headers, follow_redirects=False)
    except httpx.TimeoutException:
        return Outcome(False, error="timed out")
    except httpx.HTTPError as exc:
        return Outcome(False, error=f"could not connect: {type(exc).__name__}: {exc}"[:300])
    if 200 <= response.status_code < 300:
        return Outcome(True, response.status_code)
    reason = response.reason_phrase or ""
    return Outcome(
        False,
        response.status_code,
        error=f"HTTP {response.status_code} {reason}".strip()
        + (" (redirects are not followed)" if 300 <= response.status_code < 400 else ""),
    )


def email_message(settings: Settings, to: str, payload: dict[str, Any]) -> EmailMessage:
    """A plain-text e-mail of the alert."""
    msg = EmailMessage()
    msg["From"] = settings.smtp_from
    msg["To"] = to
    summary = " ".join(str(payload["summary"]).split())  # no line breaks in a header
    msg["Subject"] = f"[frictionmap] {summary}"
    lines = [
        str(payload["summary"]),
        "",
        f"What: {payload['kind']}",
        f"When: {payload['occurred_at']}",
        "",
        *(f"{k}: {v}" for k, v in payload["details"].items()),
        "",
        "You get this because you subscribed to alerts on this route in frictionmap "
        "(the Alerts page).",
    ]
    msg.set_content("\n".join(lines))
    return msg


def smtp_tls_context(settings: Settings) -> ssl.SSLContext:
    """The TLS context of the SMTP connection: certificate and host name checked, against
    ``smtp_ca_file``'s CAs when set, else the system's."""
    return ssl.create_default_context(
        cafile=str(settings.smtp_ca_file) if settings.smtp_ca_file else None
    )


def send_email(settings: Settings, to: str, payload: dict[str, Any]) -> Outcome:
    """Send the alert to ``to`` through the configured SMTP server (STARTTLS or implicit
    TLS, then AUTH when ``smtp_user`` is set)."""
    if not settings.smtp_host:
        return Outcome(
            False, error="no SMTP server is configured (FRICTIONMAP_SMTP_HOST)", permanent=True
        )
    if settings.smtp_user and settings.smtp_tls == "none":
        return Outcome(
            False,
            error="FRICTIONMAP_SMTP_USER is set but FRICTIONMAP_SMTP_TLS is none: "
            "the password is not sent in clear",
            permanent=True,
        )
    msg = email_message(settings, to, payload)
    timeout = settings.alert_timeout_s
    try:
        smtp: smtplib.SMTP
        if settings.smtp_tls == "ssl":
            smtp = smtplib.SMTP_SSL(
                settings.smtp_host,
                settings.smtp_port,
                timeout=timeout,
                context=smtp_tls_context(settings),
            )
        else:
            smtp = smtplib.SMTP(settings.smtp_host, settings.smtp_port, timeout=timeout)
        with smtp:
            if settings.smtp_tls == "starttls":
                smtp.starttls(context=smtp_tls_context(settings))
            if settings.smtp_user:
                smtp.login(settings.smtp_user, settings.smtp_password.get_secret_value())
            smtp.send_message(msg)
    except smtplib.SMTPRecipientsRefused as exc:
        return Outcome(
            False, error=f"the SMTP server refused {to}: {exc.recipients}"[:300], permanent=True
        )
    except (smtplib.SMTPException, OSError) as exc:
        return Outcome(False, error=f"SMTP: {type(exc).__name__}: {exc}"[:300])
    return Outcome(True)
