"""Log-in throttling per account and per address (driven clock), and the bounded hash slots:
when every slot is busy a log-in is refused at once while uploads and reads go on."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from server.models import Role
from server.services import users as user_service
from server.services.login_guard import LoginGuard
from server.settings import Settings
from tests.server.fleet import PASSWORD, Accounts, body, make_batch

Gate = tuple[threading.Event, threading.Event]


class Clock:
    def __init__(self) -> None:
        self.now = 5000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture()
def clock(app: FastAPI, settings: Settings) -> Clock:
    """The app's log-in guard on a clock the test drives (limits: 3 per account, 5 per address)."""
    c = Clock()
    tight = settings.model_copy(
        update={
            "login_attempts_per_account": 3,
            "login_attempts_per_address": 5,
            "login_window_s": 60.0,
            "password_hash_slots": 1,
        }
    )
    app.state.login_guard = LoginGuard(tight, clock=c)
    return c


def _login(client: TestClient, username: str, password: str) -> int:
    r = client.post("/api/v1/auth/login", json={"username": username, "password": password})
    if r.status_code == 429:
        assert int(r.headers["retry-after"]) >= 1
        assert "too many log-in attempts" in r.json()["detail"]
    return r.status_code


def test_an_account_is_throttled_then_let_in_after_the_window(
    client: TestClient, accounts: Accounts, clock: Clock
) -> None:
    accounts.user(Role.OPERATOR, "otto")
    assert [_login(client, "otto", "wrong-guess") for _ in range(3)] == [401, 401, 401]
    clock.now += 10
    r = client.post("/api/v1/auth/login", json={"username": "otto", "password": PASSWORD})
    assert r.status_code == 429  # even the right password: the account is throttled
    assert r.headers["retry-after"] == "50"
    assert "this user name" in r.json()["detail"]
    clock.now += 50
    assert _login(client, "otto", PASSWORD) == 200
    # success forgets the account's failures
    assert [_login(client, "otto", "wrong-guess") for _ in range(2)] == [401, 401]


def test_an_address_is_throttled_across_accounts(
    client: TestClient, accounts: Accounts, clock: Clock
) -> None:
    """Password spraying: one guess per account, many accounts, from one address."""
    statuses = [_login(client, f"user{i}", "Winter2026!") for i in range(6)]
    assert statuses == [401] * 5 + [429]
    r = client.post("/api/v1/auth/token", data={"username": "user9", "password": "x"})
    assert r.status_code == 429 and "this address" in r.json()["detail"]
    clock.now += 60
    assert _login(client, "user9", "x") == 401


@pytest.fixture()
def gated_hash(
    monkeypatch: pytest.MonkeyPatch,
) -> Iterator[tuple[threading.Event, threading.Event]]:
    """Password checks that wait at a gate: (entered, release)."""
    entered, release = threading.Event(), threading.Event()
    real = user_service.verify_password

    def gated(password: str, password_hash: str) -> bool:
        entered.set()
        assert release.wait(30), "the test never released the hash"
        return real(password, password_hash)

    monkeypatch.setattr(user_service, "verify_password", gated)
    yield entered, release
    release.set()


def test_busy_hash_slots_refuse_at_once_and_uploads_go_on(
    client: TestClient,
    accounts: Accounts,
    clock: Clock,
    gated_hash: Gate,
) -> None:
    entered, release = gated_hash
    truck = accounts.headers(Role.TRUCK)
    reader = accounts.headers(Role.SUPERVISOR)
    accounts.user(Role.OPERATOR, "otto")
    first: list[int] = []
    worker = threading.Thread(target=lambda: first.append(_login(client, "otto", PASSWORD)))
    worker.start()
    assert entered.wait(30)  # the one slot is now hashing
    r = client.post("/api/v1/auth/login", json={"username": "otto", "password": PASSWORD})
    assert r.status_code == 429 and r.headers["retry-after"] == "1"
    assert "too many passwords at once" in r.json()["detail"]
    # the event loop is free and the thread pool is not taken by hashes
    assert client.get("/health").status_code == 200
    up = client.post(
        "/api/v1/uploads",
        content=body(make_batch(5)),
        headers={**truck, "Content-Type": "application/json"},
    )
    assert up.status_code in (200, 201), up.text
    assert client.get("/api/v1/runs", headers=reader).status_code == 200
    release.set()
    worker.join(30)
    assert first == [200]
