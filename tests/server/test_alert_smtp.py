"""Alert e-mail over STARTTLS with an SMTP log-in, against aiosmtpd that insists on both,
with a throwaway self-signed certificate the client trusts through FRICTIONMAP_SMTP_CA_FILE
(certificate checks stay on): a wrong password or an untrusted certificate is a failed try
in the delivery log and the server log, retried with back-off; no password goes in clear."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from datetime import datetime, timedelta
from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from pydantic import SecretStr, ValidationError
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.app import create_app
from server.models import Role
from server.models.alerts import AlertKind
from server.services.alerts import send, store
from server.services.alerts.worker import AlertWorker
from server.settings import Settings
from tests.server.alert_receivers import (
    Clock,
    Mailbox,
    SelfSignedCert,
    make_certificate,
    run_smtp_server,
)
from tests.server.fleet import Accounts
from tests.server.map_seed import create_route

USER, PASSWORD = "alerts@county.test", "correct horse battery staple"
TO = "night-supervisor@county.test"
PAYLOAD = {
    "id": 1,
    "delivery_id": 1,
    "kind": "untreated_spot",
    "summary": "Untreated slippery spot on route north: 192 ft, min μ 0.17",
    "occurred_at": "2026-12-17T04:28:11+00:00",
    "details": {"route": "north", "length_m": 58.5},
}


@pytest.fixture(scope="module")
def certificate(tmp_path_factory: pytest.TempPathFactory) -> SelfSignedCert:
    return make_certificate(tmp_path_factory.mktemp("smtp-tls"))


@pytest.fixture()
def mailbox(certificate: SelfSignedCert) -> Iterator[Mailbox]:
    yield from run_smtp_server(certificate, accounts={USER: PASSWORD})


def _smtp_settings(
    settings: Settings, mailbox: Mailbox, certificate: SelfSignedCert, **changes: object
) -> Settings:
    return settings.model_copy(
        update={
            "smtp_host": mailbox.host,
            "smtp_port": mailbox.port,
            "smtp_tls": "starttls",
            "smtp_ca_file": certificate.cert_file,
            "smtp_user": USER,
            "smtp_password": SecretStr(PASSWORD),
            "smtp_from": "alerts@frictionmap.test",
            **changes,
        }
    )


def test_starttls_then_login_then_the_message(
    settings: Settings, mailbox: Mailbox, certificate: SelfSignedCert
) -> None:
    outcome = send.send_email(_smtp_settings(settings, mailbox, certificate), TO, PAYLOAD)
    assert outcome == send.Outcome(True)
    assert mailbox.logins == [(USER, True)]
    assert mailbox.over_tls == [True]
    [msg] = mailbox.messages
    assert msg["To"] == TO and msg["From"] == "alerts@frictionmap.test"


def test_the_server_refuses_mail_without_starttls_and_login(
    settings: Settings, mailbox: Mailbox, certificate: SelfSignedCert
) -> None:
    """The receiver really insists (so the test above proves the client did both)."""
    plain = _smtp_settings(settings, mailbox, certificate, smtp_tls="none", smtp_user="")
    outcome = send.send_email(plain, TO, PAYLOAD)
    assert not outcome.ok and not outcome.permanent
    assert "STARTTLS" in outcome.error
    no_login = _smtp_settings(settings, mailbox, certificate, smtp_user="")
    outcome = send.send_email(no_login, TO, PAYLOAD)
    assert not outcome.ok and "authentication required" in outcome.error.lower()
    assert mailbox.messages == []


@pytest.mark.filterwarnings("ignore:Requiring AUTH while not requiring TLS")  # it is all TLS
def test_implicit_tls_then_login(settings: Settings, certificate: SelfSignedCert) -> None:
    """FRICTIONMAP_SMTP_TLS=ssl (port 465): TLS from the first byte, the same CA file."""
    for box in run_smtp_server(certificate, accounts={USER: PASSWORD}, implicit_tls=True):
        outcome = send.send_email(
            _smtp_settings(settings, box, certificate, smtp_tls="ssl"), TO, PAYLOAD
        )
        assert outcome == send.Outcome(True)
        assert box.logins == [(USER, True)] and box.over_tls == [True]
        untrusted = _smtp_settings(settings, box, certificate, smtp_tls="ssl", smtp_ca_file=None)
        outcome = send.send_email(untrusted, TO, PAYLOAD)
        assert not outcome.ok and "CERTIFICATE_VERIFY_FAILED" in outcome.error
        assert len(box.messages) == 1


def test_the_certificate_is_checked_by_default(
    settings: Settings, mailbox: Mailbox, certificate: SelfSignedCert
) -> None:
    """Without the CA file the self-signed certificate is not trusted: nothing is sent,
    not even the log-in."""
    outcome = send.send_email(
        _smtp_settings(settings, mailbox, certificate, smtp_ca_file=None), TO, PAYLOAD
    )
    assert not outcome.ok and not outcome.permanent
    assert "CERTIFICATE_VERIFY_FAILED" in outcome.error
    assert mailbox.logins == [] and mailbox.messages == []


def test_the_host_name_is_checked(
    settings: Settings, tmp_path: Path, certificate: SelfSignedCert
) -> None:
    """A certificate from a trusted CA but for another name than the host connected to is
    refused too."""
    elsewhere = make_certificate(tmp_path, names="DNS:mail.county.test", stem="elsewhere")
    for box in run_smtp_server(elsewhere, accounts={USER: PASSWORD}):
        trusting = _smtp_settings(settings, box, certificate, smtp_ca_file=elsewhere.cert_file)
        outcome = send.send_email(trusting, TO, PAYLOAD)
        assert not outcome.ok and not outcome.permanent
        assert "CERTIFICATE_VERIFY_FAILED" in outcome.error and "mismatch" in outcome.error
        assert box.logins == [] and box.messages == []


def test_no_password_in_clear(
    settings: Settings, mailbox: Mailbox, certificate: SelfSignedCert
) -> None:
    outcome = send.send_email(
        _smtp_settings(settings, mailbox, certificate, smtp_tls="none"), TO, PAYLOAD
    )
    assert not outcome.ok and outcome.permanent
    assert "not sent in clear" in outcome.error
    assert mailbox.logins == []


def test_a_missing_ca_file_is_a_settings_error(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="smtp_ca_file"):
        Settings(smtp_ca_file=tmp_path / "no-such-ca.pem")


@pytest.fixture()
def app(settings: Settings, mailbox: Mailbox, certificate: SelfSignedCert) -> FastAPI:
    return create_app(_smtp_settings(settings, mailbox, certificate))


def test_a_wrong_password_is_a_logged_failed_try_retried_with_back_off(
    client: TestClient,
    accounts: Accounts,
    app: FastAPI,
    session: Session,
    mailbox: Mailbox,
    caplog: pytest.LogCaptureFixture,
) -> None:
    route = create_route(client, accounts)
    r = client.put(
        f"/api/v1/alerts/subscriptions/{route['id']}",
        json={"email": TO},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    clock = Clock(session.execute(text("SELECT now()")).scalar_one())
    assert store.raise_alert(
        session,
        AlertKind.UNTREATED_SPOT,
        "spot:test-smtp",
        occurred_at=clock.now,
        details={"route": route["name"], "truck": "plow-1", "length_m": 58.5},
        route_id=route["id"],
    )
    session.commit()

    wrong = app.state.settings.model_copy(
        update={"smtp_password": SecretStr("Tr0ub4dor&3"), "alert_retry_base_s": 30.0}
    )
    worker = AlertWorker(app.state.session_factory, wrong, clock=clock)
    with caplog.at_level(logging.WARNING, logger="server.services.alerts.worker"):
        assert worker.run_once() == (0, 1)
    [entry] = client.get("/api/v1/alerts/deliveries", headers=accounts.headers(Role.ADMIN)).json()
    assert entry["status"] == "pending" and entry["attempts"] == 1
    assert entry["last_error"].startswith("SMTP: SMTPAuthenticationError: (535")
    assert PASSWORD not in entry["last_error"] and "Tr0ub4dor" not in entry["last_error"]
    assert datetime.fromisoformat(entry["next_attempt_at"]) == clock.now + timedelta(seconds=30)
    [record] = [r for r in caplog.records if "failed" in r.getMessage()]
    assert f"alert delivery {entry['id']} (email) failed, try 1" in record.getMessage()
    assert "retried later" in record.getMessage()
    assert "Tr0ub4dor" not in caplog.text
    # smtplib tries each mechanism the server offers (PLAIN, then LOGIN): all refused
    refused = list(mailbox.logins)
    assert refused and set(refused) == {(USER, False)} and mailbox.messages == []

    clock.step(29)
    assert worker.run_once() == (0, 0)  # not due yet
    # the password mended (a restart with the right setting): the next try delivers
    clock.step(1)
    mended = AlertWorker(app.state.session_factory, app.state.settings, clock=clock)
    assert mended.run_once() == (0, 1)
    [entry] = client.get("/api/v1/alerts/deliveries", headers=accounts.headers(Role.ADMIN)).json()
    assert entry["status"] == "delivered" and entry["attempts"] == 2
    assert mailbox.logins == [*refused, (USER, True)]
    assert mailbox.over_tls == [True]
