"""Real receivers for the alert tests: a local HTTP server (webhooks) and aiosmtpd (e-mail,
optionally insisting on STARTTLS and a log-in), and the clock the tests step the alert
worker with.

The HTTP receiver answers each POST with the next status of its ``script`` (then 200)
and checks the signature the way a customer's receiver would, with the secret it is
given and its own notion of now.
"""

from __future__ import annotations

import json
import socket
import ssl
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from email import message_from_bytes
from email.message import Message
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from aiosmtpd.controller import Controller
from aiosmtpd.smtp import SMTP, AuthResult, Envelope, LoginPassword, Session

from server.services.alerts import signing


class Clock:
    """The alert worker's clock, stepped by the test (no sleeping)."""

    def __init__(self, now: datetime) -> None:
        self.now = now

    def __call__(self) -> datetime:
        return self.now

    def step(self, seconds: float) -> datetime:
        self.now += timedelta(seconds=seconds)
        return self.now


@dataclass
class Received:
    headers: dict[str, str]
    body: bytes
    answered: int

    @property
    def payload(self) -> dict[str, Any]:
        return json.loads(self.body)  # type: ignore[no-any-return]


@dataclass
class WebhookReceiver:
    url: str
    script: list[int] = field(default_factory=list)
    received: list[Received] = field(default_factory=list)
    secret: str = ""

    def verified(self, item: Received, now_s: float) -> bool:
        return signing.verify(
            self.secret, item.headers.get(signing.SIGNATURE_HEADER, ""), item.body, now_s
        )


def run_webhook_receiver() -> Iterator[WebhookReceiver]:
    receiver = WebhookReceiver(url="")

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self) -> None:  # noqa: N802  (http.server's name)
            body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
            code = receiver.script.pop(0) if receiver.script else 200
            receiver.received.append(Received(dict(self.headers.items()), body, code))
            self.send_response(code)
            self.send_header("Content-Length", "0")
            self.end_headers()

        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    receiver.url = f"http://127.0.0.1:{server.server_address[1]}/hook"
    thread = threading.Thread(target=server.serve_forever, name="webhook-receiver", daemon=True)
    thread.start()
    try:
        yield receiver
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


@dataclass
class Mailbox:
    host: str
    port: int
    messages: list[Message] = field(default_factory=list)
    over_tls: list[bool] = field(default_factory=list)
    """per message: was the session under TLS (STARTTLS done) when it was sent"""
    logins: list[tuple[str, bool]] = field(default_factory=list)
    """every AUTH tried: (user name, accepted)"""
    accounts: dict[str, str] = field(default_factory=dict)
    """user name → password the server accepts"""

    async def handle_DATA(self, server: SMTP, session: Session, envelope: Any) -> str:  # noqa: N802
        self.messages.append(message_from_bytes(envelope.original_content))
        transport = server.transport
        tls = transport is not None and transport.get_extra_info("ssl_object") is not None
        self.over_tls.append(tls)  # after STARTTLS, or implicit TLS
        return "250 OK"

    def authenticate(
        self, server: SMTP, session: Session, envelope: Envelope, mechanism: str, data: Any
    ) -> AuthResult:
        assert isinstance(data, LoginPassword)
        user, password = data.login.decode(), data.password.decode()
        ok = user in self.accounts and self.accounts[user] == password
        self.logins.append((user, ok))
        return AuthResult(success=ok, handled=False)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class SelfSignedCert:
    """A throwaway self-signed certificate for 127.0.0.1 and localhost."""

    cert_file: Path
    key_file: Path

    def server_context(self) -> ssl.SSLContext:
        ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
        ctx.load_cert_chain(self.cert_file, self.key_file)
        return ctx


def make_certificate(
    directory: Path, names: str = "DNS:localhost,IP:127.0.0.1", stem: str = "smtp"
) -> SelfSignedCert:
    """``openssl req -x509``: a P-256 key and a one-day certificate for ``names`` (its
    subjectAltName) in ``directory``."""
    cert, key = directory / f"{stem}-cert.pem", directory / f"{stem}-key.pem"
    subprocess.run(
        [
            "openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
            "-nodes", "-days", "1", "-subj", "/CN=frictionmap test SMTP",
            "-addext", f"subjectAltName={names}",
            "-keyout", str(key), "-out", str(cert),
        ],
        check=True,
        capture_output=True,
    )  # fmt: skip
    return SelfSignedCert(cert, key)


def run_smtp_server(
    certificate: SelfSignedCert | None = None,
    accounts: dict[str, str] | None = None,
    *,
    implicit_tls: bool = False,
) -> Iterator[Mailbox]:
    """aiosmtpd on a free port. With ``certificate`` it offers STARTTLS and refuses mail
    before it (or, ``implicit_tls``, speaks TLS from the start, as on port 465); with
    ``accounts`` it also refuses mail before a log-in (offered only under TLS)."""
    box = Mailbox("127.0.0.1", _free_port(), accounts=dict(accounts or {}))
    options: dict[str, Any] = {}
    if certificate is not None and implicit_tls:
        # aiosmtpd counts only STARTTLS as TLS for offering AUTH; here all of it is TLS
        options |= {"ssl_context": certificate.server_context(), "auth_require_tls": False}
    elif certificate is not None:
        options |= {"tls_context": certificate.server_context(), "require_starttls": True}
    if accounts is not None:
        options |= {"authenticator": box.authenticate, "auth_required": True}
    controller = Controller(box, hostname=box.host, port=box.port, **options)
    controller.start()
    try:
        yield box
    finally:
        controller.stop()
