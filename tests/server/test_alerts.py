"""Alerts against the real server and PostGIS: an untreated spot on a route reaches a real
webhook receiver (HMAC checked) and a subscriber's mailbox (aiosmtpd); a failing receiver
is retried with back-off in the log; offline trucks and flagged wheels alert once."""

from __future__ import annotations

import re
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from email.header import decode_header, make_header
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.units import M_PER_FT, UnitSystem
from server.app import create_app
from server.models import Role
from server.services import map_refresh
from server.services.alerts import signing
from server.services.alerts.send import email_message
from server.services.alerts.triggers import alert_wheel_flagged
from server.services.alerts.worker import AlertWorker, retry_delay_s
from server.settings import Settings
from tests.server.alert_receivers import (
    Clock,
    Mailbox,
    WebhookReceiver,
    run_smtp_server,
    run_webhook_receiver,
)
from tests.server.fleet import Accounts, make_batch
from tests.server.map_seed import RunPlan, create_route, upload_run

T0 = datetime(2026, 12, 17, 6, 0, tzinfo=UTC)


@pytest.fixture()
def mailbox() -> Iterator[Mailbox]:
    yield from run_smtp_server()


@pytest.fixture()
def receiver() -> Iterator[WebhookReceiver]:
    yield from run_webhook_receiver()


@pytest.fixture()
def units() -> UnitSystem:
    """FRICTIONMAP_UNITS for the test's app (a test parametrizes it to change it)."""
    return UnitSystem.US


@pytest.fixture()
def alert_settings(settings: Settings, mailbox: Mailbox, units: UnitSystem) -> Settings:
    return settings.model_copy(
        update={
            "units": units,
            "webhook_allow_private": True,  # the receiver is on 127.0.0.1
            "smtp_host": mailbox.host,
            "smtp_port": mailbox.port,
            "smtp_tls": "none",
            "smtp_from": "alerts@frictionmap.test",
        }
    )


@pytest.fixture()
def app(alert_settings: Settings) -> FastAPI:
    return create_app(alert_settings)


def _db_now(app: FastAPI) -> datetime:
    """Where the tests start the worker's clock: the database's now, the clock that
    stamped the trucks' reports (then the test steps it)."""
    with app.state.session_factory() as s:
        return s.execute(text("SELECT now()")).scalar_one()  # type: ignore[no-any-return]


def _worker(app: FastAPI, clock: Clock, **changes: Any) -> AlertWorker:
    settings = app.state.settings.model_copy(update=changes)
    return AlertWorker(app.state.session_factory, settings, clock=clock)


def _add_webhook(client: TestClient, accounts: Accounts, receiver: WebhookReceiver) -> dict:
    r = client.post(
        "/api/v1/alerts/webhooks",
        json={"url": receiver.url, "description": "dispatch"},
        headers=accounts.headers(Role.ADMIN),
    )
    assert r.status_code == 201, r.text
    receiver.secret = r.json()["secret"]
    return r.json()


def _icy_run(client: TestClient, accounts: Accounts, run: str = "r1", ice=(300.0, 375.0)) -> int:
    start = datetime.now(UTC) - timedelta(minutes=20)
    return upload_run(client, accounts.headers(Role.TRUCK), RunPlan(start, [(*ice, 0.15)]), run)


def _refresh(client: TestClient, accounts: Accounts) -> None:
    """A map read refreshes the map (and so judges the spots)."""
    r = client.get("/api/v1/maps/spots?untreated=true", headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200, r.text


def _spot_for_a_webhook(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, script: tuple[int, ...] = ()
) -> tuple[dict, dict]:
    """A route, a webhook to the receiver (answering ``script`` first), and an untreated
    spot on the route, judged: one delivery waits. Returns (route, webhook)."""
    route = create_route(client, accounts)
    hook = _add_webhook(client, accounts, receiver)
    receiver.script = list(script)
    _icy_run(client, accounts)
    _refresh(client, accounts)
    return route, hook


def _log(client: TestClient, accounts: Accounts) -> list[dict]:
    r = client.get("/api/v1/alerts/deliveries", headers=accounts.headers(Role.ADMIN))
    assert r.status_code == 200, r.text
    return r.json()  # type: ignore[no-any-return]


def test_untreated_spot_reaches_a_signed_webhook_once(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, app: FastAPI
) -> None:
    route, hook = _spot_for_a_webhook(client, accounts, receiver)

    alerts = client.get("/api/v1/alerts", headers=accounts.headers(Role.SUPERVISOR)).json()
    assert [a["kind"] for a in alerts] == ["untreated_spot"]
    assert alerts[0]["route_id"] == route["id"]
    assert alerts[0]["details"]["treatment"] == "not"
    assert 60 < alerts[0]["details"]["length_m"] < 90  # the 75 m ice patch

    clock = Clock(_db_now(app))
    assert _worker(app, clock).run_once() == (0, 1)
    [got] = receiver.received
    assert got.headers["Content-Type"] == "application/json"
    assert got.headers[signing.EVENT_HEADER] == "untreated_spot"
    assert receiver.verified(got, clock.now.timestamp())
    assert not receiver.verified(got, clock.now.timestamp() + 3600)  # too old to replay later
    forged = WebhookReceiver(url="", secret="whsec_not-the-secret")
    assert not forged.verified(got, clock.now.timestamp())
    assert got.payload["details"]["route"] == route["name"]
    assert got.payload["id"] == alerts[0]["id"]

    [entry] = _log(client, accounts)
    assert entry["status"] == "delivered" and entry["attempts"] == 1
    assert entry["webhook_id"] == hook["id"] and entry["last_status_code"] == 200

    # the same spot judged again (every run requeued, as after a threshold change): no alert
    with app.state.session_factory() as s:
        map_refresh.queue_all_runs(s)
        s.commit()
    _refresh(client, accounts)
    assert len(client.get("/api/v1/alerts", headers=accounts.headers(Role.ADMIN)).json()) == 1
    assert _worker(app, clock).run_once() == (0, 0)
    assert len(receiver.received) == 1


def test_failing_receiver_is_retried_with_back_off_in_the_log(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, app: FastAPI
) -> None:
    _spot_for_a_webhook(client, accounts, receiver, (503, 500))  # two failures, then 200
    clock = Clock(_db_now(app))
    t0 = clock.now
    worker = _worker(app, clock, alert_retry_base_s=30.0)

    assert worker.run_once() == (0, 1)
    [entry] = _log(client, accounts)
    assert entry["status"] == "pending" and entry["attempts"] == 1
    assert entry["last_error"] == "HTTP 503 Service Unavailable"
    assert datetime.fromisoformat(entry["next_attempt_at"]) == t0 + timedelta(seconds=30)

    clock.step(29)
    assert worker.run_once() == (0, 0)  # not due yet
    clock.step(1)
    assert worker.run_once() == (0, 1)
    [entry] = _log(client, accounts)
    assert entry["attempts"] == 2 and entry["last_status_code"] == 500
    assert datetime.fromisoformat(entry["next_attempt_at"]) == clock.now + timedelta(seconds=60)

    clock.step(60)
    assert worker.run_once() == (0, 1)
    [entry] = _log(client, accounts)
    assert entry["status"] == "delivered" and entry["attempts"] == 3
    assert entry["last_error"] == "" and entry["next_attempt_at"] is None
    assert [r.answered for r in receiver.received] == [503, 500, 200]
    # each try is signed afresh with its own time; the body is the same alert
    assert all(receiver.verified(r, clock.now.timestamp()) for r in receiver.received[2:])
    assert len({r.payload["id"] for r in receiver.received}) == 1


def test_a_receiver_that_keeps_failing_is_given_up(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, app: FastAPI
) -> None:
    _spot_for_a_webhook(client, accounts, receiver, (500,) * 10)
    clock = Clock(_db_now(app))
    worker = _worker(
        app, clock, alert_max_attempts=3, alert_retry_base_s=10.0, alert_offline_after_s=7200.0
    )
    for wait_s in (0, 10, 20):
        clock.step(wait_s)
        assert worker.run_once() == (0, 1)
    clock.step(3600)
    assert worker.run_once() == (0, 0)
    [entry] = _log(client, accounts)
    assert entry["status"] == "failed" and entry["attempts"] == 3
    assert entry["last_error"] == "HTTP 500 Internal Server Error"


def test_back_off_doubles_up_to_its_cap() -> None:
    assert [retry_delay_s(n, 30, 200) for n in (1, 2, 3, 4, 5)] == [30, 60, 120, 200, 200]


def test_subscriber_gets_an_email_and_others_do_not(
    client: TestClient, accounts: Accounts, mailbox: Mailbox, app: FastAPI
) -> None:
    route = create_route(client, accounts)
    other = create_route(client, accounts, name="elsewhere")
    r = client.put(
        f"/api/v1/alerts/subscriptions/{route['id']}",
        json={"email": "night-supervisor@county.test"},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    assert r.json()["route"] == "north"
    # an operator subscribed to the other route only
    r = client.put(
        f"/api/v1/alerts/subscriptions/{other['id']}",
        json={"email": "operator@county.test"},
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 200, r.text
    mine = client.get("/api/v1/alerts/subscriptions", headers=accounts.headers(Role.OPERATOR))
    assert [s["route_id"] for s in mine.json()] == [other["id"]]

    _icy_run(client, accounts)
    _refresh(client, accounts)
    # "elsewhere" is the same line as "north" (create_route draws one geometry), so the
    # spot is on both: each subscriber gets the alert of their route
    assert _worker(app, Clock(_db_now(app))).run_once()[1] == 2
    by_to = {m["To"]: m for m in mailbox.messages}
    assert set(by_to) == {"night-supervisor@county.test", "operator@county.test"}
    msg = by_to["night-supervisor@county.test"]
    assert msg["From"] == "alerts@frictionmap.test"
    assert msg["Subject"].startswith("[frictionmap] Untreated slippery spot on route north")
    assert "treatment: not" in msg.get_payload()
    assert {e["status"] for e in _log(client, accounts)} == {"delivered"}

    # unsubscribed: the next spot mails only the one still subscribed
    r = client.delete(
        f"/api/v1/alerts/subscriptions/{other['id']}", headers=accounts.headers(Role.OPERATOR)
    )
    assert r.status_code == 204
    _icy_run(client, accounts, run="r2")
    _refresh(client, accounts)
    assert _worker(app, Clock(_db_now(app))).run_once()[1] == 1
    assert [m["To"] for m in mailbox.messages[2:]] == ["night-supervisor@county.test"]


@pytest.mark.parametrize(("units", "unit"), [(UnitSystem.US, "ft"), (UnitSystem.METRIC, "m")])
def test_a_spot_summary_speaks_the_servers_units(
    units: UnitSystem,
    unit: str,
    client: TestClient,
    accounts: Accounts,
    receiver: WebhookReceiver,
    mailbox: Mailbox,
    app: FastAPI,
) -> None:
    """The spot's length in FRICTIONMAP_UNITS wherever its summary is read or sent: the
    alerts API (the pages), the delivery log, the webhook body and the e-mail."""
    route = create_route(client, accounts)
    _add_webhook(client, accounts, receiver)
    r = client.put(
        f"/api/v1/alerts/subscriptions/{route['id']}",
        json={"email": "night-supervisor@county.test"},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    _icy_run(client, accounts)
    _refresh(client, accounts)

    [alert] = client.get("/api/v1/alerts", headers=accounts.headers(Role.SUPERVISOR)).json()
    length_m = alert["details"]["length_m"]  # the facts stay in SI units
    assert 60 < length_m < 90
    said = re.fullmatch(
        r"Untreated slippery spot on route north: (\d+) (\S+), min μ (\d\.\d\d), "
        r"found by plow-1 at \d\d:\d\d UTC",
        alert["summary"],
    )
    assert said is not None, alert["summary"]
    assert said[2] == unit
    shown = int(said[1])
    assert shown == round(length_m / M_PER_FT if unit == "ft" else length_m)
    assert said[3] == f"{alert['details']['min_mu']:.2f}"

    assert _worker(app, Clock(_db_now(app))).run_once() == (0, 2)
    [posted] = receiver.received
    assert posted.payload["summary"] == alert["summary"]
    [mail] = mailbox.messages
    assert str(make_header(decode_header(mail["Subject"]))) == f"[frictionmap] {alert['summary']}"
    assert mail.get_payload(decode=True).decode().splitlines()[0] == alert["summary"]
    assert {e["summary"] for e in _log(client, accounts)} == {alert["summary"]}


def test_a_spot_the_truck_has_not_yet_passed_is_not_judged(
    client: TestClient, accounts: Accounts
) -> None:
    create_route(client, accounts)
    _icy_run(client, accounts, ice=(975.0, 1000.0))  # ice up to the end of the data
    _refresh(client, accounts)
    spots = client.get("/api/v1/maps/spots", headers=accounts.headers(Role.ADMIN)).json()
    assert len(spots["features"]) == 1  # the map shows it ...
    assert client.get("/api/v1/alerts", headers=accounts.headers(Role.ADMIN)).json() == []


def test_the_spot_is_judged_once_more_of_the_run_arrives(
    client: TestClient, accounts: Accounts
) -> None:
    create_route(client, accounts)
    start = datetime.now(UTC) - timedelta(minutes=20)
    plan = RunPlan(start, [(975.0, 1000.0, 0.15)])
    upload_run(client, accounts.headers(Role.TRUCK), plan, "r1")
    _refresh(client, accounts)
    assert client.get("/api/v1/alerts", headers=accounts.headers(Role.ADMIN)).json() == []
    # the same run goes on (a second lap, two minutes later): the first spot is behind it
    later = RunPlan(start + timedelta(minutes=2), [(975.0, 1000.0, 0.15)], seed=1)
    upload_run(client, accounts.headers(Role.TRUCK), later, "r1")
    _refresh(client, accounts)
    alerts = client.get("/api/v1/alerts", headers=accounts.headers(Role.ADMIN)).json()
    assert len(alerts) == 1  # the first lap's spot; the second lap's is at the data's end
    assert datetime.fromisoformat(alerts[0]["details"]["seen_at"]) < start + timedelta(minutes=2)


def test_a_failing_alert_leaves_the_map_alone(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, app: FastAPI
) -> None:
    create_route(client, accounts)
    _add_webhook(client, accounts, receiver)
    with app.state.session_factory() as s:  # break the alerts' part of the database
        s.execute(text("DROP TABLE alert_deliveries"))
        s.commit()
    _icy_run(client, accounts)
    _refresh(client, accounts)
    spots = client.get("/api/v1/maps/spots", headers=accounts.headers(Role.ADMIN)).json()
    assert len(spots["features"]) == 1  # the map refresh stored the spot all the same
    with app.state.session_factory() as s:
        assert s.execute(text("SELECT count(*) FROM alerts")).scalar_one() == 0  # rolled back


def _last_report(session: Session, truck_id: int) -> datetime:
    return session.execute(
        text("SELECT last_report_at FROM trucks WHERE id = :t"), {"t": truck_id}
    ).scalar_one()


def test_a_truck_silent_during_its_shift_alerts_once(
    client: TestClient,
    accounts: Accounts,
    receiver: WebhookReceiver,
    app: FastAPI,
    session: Session,
) -> None:
    _add_webhook(client, accounts, receiver)
    batch = make_batch(30)
    r = client.post("/api/v1/uploads", json=batch, headers=accounts.headers(Role.TRUCK))
    assert r.status_code in (200, 201), r.text
    last = _last_report(session, accounts.truck_ids["plow-1"])

    clock = Clock(last)
    worker = _worker(app, clock, alert_offline_after_s=600.0)
    clock.step(599)
    assert worker.run_once() == (0, 0)  # quiet, not yet offline
    clock.step(2)
    assert worker.run_once() == (1, 1)
    clock.step(300)
    assert worker.run_once() == (0, 0)  # still silent: the same silence, no new alert
    [got] = receiver.received
    assert got.payload["kind"] == "truck_offline"
    assert got.payload["details"]["truck"] == "plow-1"
    assert got.payload["details"]["last_report_at"] == last.isoformat()
    assert got.payload["summary"] == (
        f"Truck plow-1 has sent nothing for 10 min during its shift "
        f"(last report {last.astimezone(UTC):%H:%M} UTC)"
    )

    clock.step(13 * 3600)  # past the shift: a truck gone since yesterday is not "offline"
    later = _worker(app, clock, alert_offline_after_s=600.0)
    assert later.run_once() == (0, 0)


def test_a_truck_that_parked_is_not_offline(
    client: TestClient, accounts: Accounts, app: FastAPI, session: Session
) -> None:
    batch = make_batch(30)
    for o in batch["observations"]:
        o["speed_mps"] = 0.0
    r = client.post("/api/v1/uploads", json=batch, headers=accounts.headers(Role.TRUCK))
    assert r.status_code in (200, 201), r.text
    clock = Clock(_last_report(session, accounts.truck_ids["plow-1"]) + timedelta(hours=1))
    assert _worker(app, clock).run_once() == (0, 0)


def test_a_flagged_wheel_alerts_once_a_day(
    client: TestClient,
    accounts: Accounts,
    receiver: WebhookReceiver,
    app: FastAPI,
    session: Session,
) -> None:
    _add_webhook(client, accounts, receiver)
    accounts.truck("plow-7")
    truck_id = accounts.truck_ids["plow-7"]
    details = {"bias": 0.071, "gain": 1.02, "pairs": 48, "since": T0}
    first = alert_wheel_flagged(session, truck_id, details, at=T0)
    again = alert_wheel_flagged(
        session, truck_id, {**details, "bias": 0.075}, at=T0 + timedelta(hours=3)
    )
    next_day = alert_wheel_flagged(session, truck_id, details, at=T0 + timedelta(days=1))
    unknown = alert_wheel_flagged(session, 999_999, details, at=T0)
    session.commit()
    assert first is not None and again is None and next_day not in (None, first)
    assert unknown is None
    assert _worker(app, Clock(_db_now(app))).run_once() == (0, 2)
    got = receiver.received[0].payload
    assert got["kind"] == "wheel_flagged"
    assert got["details"] == {
        "truck_id": truck_id,
        "truck": "plow-7",
        "route_id": None,
        "bias": 0.071,
        "gain": 1.02,
        "pairs": 48,
        "since": str(T0),
    }
    assert (
        got["summary"] == "Friction wheel of plow-7 drifts from the fleet (bias +0.071, gain 1.020)"
    )


@pytest.mark.parametrize(
    ("url", "says"),
    [
        ("ftp://example.com/hook", "must start with http:// or https://"),
        ("https://user:pw@example.com/hook", "may not carry a user name or password"),
        ("http:///hook", "has no host"),
        ("http://127.0.0.1:9/hook", "127.0.0.1, which is not a public address"),
        ("http://10.1.2.3/hook", "not a public address"),
        ("http://169.254.169.254/latest/meta-data", "not a public address"),
        ("http://[::1]:8080/", "not a public address"),
        ("http://[::ffff:127.0.0.1]/", "not a public address"),
    ],
)
def test_webhook_urls_are_checked(settings: Settings, url: str, says: str) -> None:
    plain = create_app(settings)  # default settings: private addresses refused
    with TestClient(plain) as c, plain.state.session_factory() as s:
        accounts = Accounts(s, settings.secret_key)
        r = c.post(
            "/api/v1/alerts/webhooks", json={"url": url}, headers=accounts.headers(Role.ADMIN)
        )
    assert r.status_code == 422, r.text
    [problem] = r.json()["errors"]
    assert problem["field"] == "url" and says in problem["message"]


def test_webhook_admin_api(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver
) -> None:
    hook = _add_webhook(client, accounts, receiver)
    assert hook["secret"].startswith("whsec_") and len(hook["secret"]) > 40
    listed = client.get("/api/v1/alerts/webhooks", headers=accounts.headers(Role.ADMIN)).json()
    assert [h["url"] for h in listed] == [receiver.url] and "secret" not in listed[0]
    for role in (Role.SUPERVISOR, Role.OPERATOR, Role.TRUCK):
        assert (
            client.get("/api/v1/alerts/webhooks", headers=accounts.headers(role)).status_code == 403
        )
        assert (
            client.post(
                "/api/v1/alerts/webhooks",
                json={"url": receiver.url},
                headers=accounts.headers(role),
            ).status_code
            == 403
        )
    assert (
        client.get(
            "/api/v1/alerts/deliveries", headers=accounts.headers(Role.SUPERVISOR)
        ).status_code
        == 403
    )
    bad = client.post(
        "/api/v1/alerts/webhooks",
        json={"url": receiver.url, "extra": 1},
        headers=accounts.headers(Role.ADMIN),
    )
    assert bad.status_code == 422
    gone = client.delete("/api/v1/alerts/webhooks/424242", headers=accounts.headers(Role.ADMIN))
    assert gone.status_code == 404 and "webhook 424242" in gone.json()["detail"]
    r = client.delete(f"/api/v1/alerts/webhooks/{hook['id']}", headers=accounts.headers(Role.ADMIN))
    assert r.status_code == 204
    assert client.get("/api/v1/alerts/webhooks", headers=accounts.headers(Role.ADMIN)).json() == []


def test_a_deleted_webhook_fails_its_pending_deliveries(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, app: FastAPI
) -> None:
    _, hook = _spot_for_a_webhook(client, accounts, receiver)
    client.delete(f"/api/v1/alerts/webhooks/{hook['id']}", headers=accounts.headers(Role.ADMIN))
    assert _worker(app, Clock(_db_now(app))).run_once() == (0, 0)
    [entry] = _log(client, accounts)
    assert entry["status"] == "failed" and entry["last_error"] == "the webhook was deleted"
    assert entry["webhook_id"] is None and entry["target"] == receiver.url
    assert receiver.received == []


def test_delivery_time_check_refuses_a_private_address(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, app: FastAPI
) -> None:
    """A webhook allowed when made is checked again at each delivery (a name can be
    re-pointed): with private addresses refused, nothing is sent and no retry is made."""
    _spot_for_a_webhook(client, accounts, receiver)
    assert _worker(app, Clock(_db_now(app)), webhook_allow_private=False).run_once() == (0, 1)
    [entry] = _log(client, accounts)
    assert entry["status"] == "failed" and "not a public address" in entry["last_error"]
    assert receiver.received == []


def test_subscription_mistakes_are_4xx(client: TestClient, accounts: Accounts) -> None:
    route = create_route(client, accounts)
    h = accounts.headers(Role.SUPERVISOR)
    for email in ("not-an-address", "a@b.c, d@e.f", "x" * 250 + "@b.co", 5):
        r = client.put(
            f"/api/v1/alerts/subscriptions/{route['id']}", json={"email": email}, headers=h
        )
        assert r.status_code == 422, (email, r.text)
        assert r.json()["errors"][0]["field"] == "email"
    r = client.put("/api/v1/alerts/subscriptions/999999", json={"email": "a@b.co"}, headers=h)
    assert r.status_code == 404 and "route 999999" in r.json()["detail"]
    r = client.delete(f"/api/v1/alerts/subscriptions/{route['id']}", headers=h)
    assert r.status_code == 404
    assert client.get("/api/v1/alerts/subscriptions").status_code == 401
    # a second PUT changes the address, it does not add a row
    for email in ("a@b.co", "c@d.co"):
        assert (
            client.put(
                f"/api/v1/alerts/subscriptions/{route['id']}", json={"email": email}, headers=h
            ).status_code
            == 200
        )
    assert [s["email"] for s in client.get("/api/v1/alerts/subscriptions", headers=h).json()] == [
        "c@d.co"
    ]


def test_signature_is_stripe_like() -> None:
    body = b'{"a":1}'
    header = signing.signature_header("whsec_k", 1_700_000_000, body)
    assert header.startswith("t=1700000000,v1=") and len(header.split("v1=")[1]) == 64
    assert signing.verify("whsec_k", header, body, 1_700_000_100)
    assert not signing.verify("whsec_k", header, b'{"a":2}', 1_700_000_100)
    assert not signing.verify("whsec_k", "garbage", body, 1_700_000_100)
    assert not signing.verify(
        "whsec_k", header.replace("t=1700000000", "t=1700000001"), body, 1_700_000_100
    )


A, OP, S, T = Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR, Role.TRUCK
ALERT_MATRIX: list[tuple[str, str, set[Role]]] = [
    ("GET", "/api/v1/alerts", {A, OP, S}),
    ("GET", "/api/v1/alerts/webhooks", {A}),
    ("POST", "/api/v1/alerts/webhooks", {A}),
    ("DELETE", "/api/v1/alerts/webhooks/{webhook_id}", {A}),
    ("GET", "/api/v1/alerts/deliveries", {A}),
    ("GET", "/api/v1/alerts/subscriptions", {A, OP, S}),
    ("PUT", "/api/v1/alerts/subscriptions/{route_id}", {A, OP, S}),
    ("DELETE", "/api/v1/alerts/subscriptions/{route_id}", {A, OP, S}),
]


def test_every_alert_route_is_in_the_matrix(app: FastAPI) -> None:
    documented = {
        (method.upper(), path)
        for path, operations in app.openapi()["paths"].items()
        if path.startswith("/api/v1/alerts")
        for method in operations
    }
    assert documented == {(m, p) for m, p, _ in ALERT_MATRIX}


@pytest.mark.parametrize("role", [A, OP, S, T, None], ids=lambda r: r.value if r else "anonymous")
def test_alert_roles(
    client: TestClient, accounts: Accounts, receiver: WebhookReceiver, role: Role | None
) -> None:
    route = create_route(client, accounts)
    caller = accounts.headers(role)
    for method, template, allowed in ALERT_MATRIX:
        hook = _add_webhook(client, accounts, receiver)  # something to delete, each time
        if method == "DELETE" and "subscriptions" in template and role in (A, OP, S):
            client.put(
                f"/api/v1/alerts/subscriptions/{route['id']}",
                json={"email": "x@y.co"},
                headers=caller,
            )
        path = template.format(webhook_id=hook["id"], route_id=route["id"])
        json = (
            {"url": receiver.url}
            if method == "POST"
            else {"email": "x@y.co"}
            if method == "PUT"
            else None
        )
        r = client.request(method, path, json=json, headers=caller)
        where = f"{method} {template} as {role}"
        if role is None:
            assert r.status_code == 401, where
        elif role in allowed:
            assert r.status_code < 400, f"{where}: {r.status_code} {r.text}"
        else:
            assert r.status_code == 403, f"{where}: {r.status_code}"


def test_an_email_subject_never_carries_a_line_break(alert_settings: Settings) -> None:
    payload = {
        "summary": "Untreated slippery spot on route North\r\nBcc: everyone@example.com",
        "kind": "untreated_spot",
        "occurred_at": "2026-12-17T06:00:00+00:00",
        "details": {"route": "North"},
    }
    msg = email_message(alert_settings, "a@b.co", payload)
    assert msg["Subject"] == (
        "[frictionmap] Untreated slippery spot on route North Bcc: everyone@example.com"
    )
    assert msg["Bcc"] is None
