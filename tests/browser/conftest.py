"""Browser tests: a live server on a real PostGIS, driven by Debian's Chromium through Playwright.

Every page gets a :class:`NetworkGuard`: each failed request, each answer >= 400 the test
did not declare with ``guard.allow(...)``, each console error and each uncaught page error
fails the test. Requests to anything but the live server are aborted, so base-map tiles
and CDNs are unreachable and the pages must work without them.
"""

from __future__ import annotations

import os
import re
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit

import pytest
import uvicorn
from playwright.sync_api import Browser, ConsoleMessage, Page, Request, Response, Route

from server.app import create_app
from server.settings import Settings
from tests.browser.seed import PASSWORD, Seeded, seed, seed_route
from tests.chromium import CHROMIUM, CHROMIUM_ARGS
from tests.postgis import PostgisServer, fresh_database


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args: dict[str, Any]) -> dict[str, Any]:
    """Debian's Chromium (pytest-playwright has no option for it); never a download."""
    return {**browser_type_launch_args, "executable_path": CHROMIUM, "args": CHROMIUM_ARGS}


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class LiveServer:
    """A uvicorn server running ``create_app(settings)`` in a background thread."""

    settings: Settings
    base_url: str
    database_url: str

    def url(self, path: str) -> str:
        return self.base_url + path


def run_live_server(settings: Settings) -> Iterator[LiveServer]:
    port = _free_port()
    config = uvicorn.Config(
        create_app(settings), host="127.0.0.1", port=port, log_level="warning", lifespan="on"
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="live-uvicorn", daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the live server did not start")
        time.sleep(0.02)
    try:
        assert settings.database_url is not None
        yield LiveServer(settings, f"http://127.0.0.1:{port}", settings.database_url)
    finally:
        server.should_exit = True
        thread.join(timeout=10)


@pytest.fixture(scope="session")
def live_database_url(postgis_server: PostgisServer, template_db: str) -> Iterator[str]:
    """One migrated database shared by the browser tests (seeded once, see seed.py)."""
    yield from fresh_database(postgis_server, template_db)


@pytest.fixture(scope="session")
def live_settings(live_database_url: str, tmp_path_factory: pytest.TempPathFactory) -> Settings:
    return Settings(
        database_url=live_database_url,
        data_dir=tmp_path_factory.mktemp("live-data"),
        secret_key="browser-test-secret",
        tile_url="",
        login_attempts_per_address=10_000,  # every test logs in from 127.0.0.1
        alert_interval_s=0,  # the alerts test steps the worker with its own clock
    )


@pytest.fixture(scope="session")
def live_server(live_settings: Settings) -> Iterator[LiveServer]:
    yield from run_live_server(live_settings)


@dataclass
class NetworkGuard:
    """Collects everything that went wrong on a page; ``check()`` raises if anything did."""

    origin: str
    problems: list[str] = field(default_factory=list)
    blocked: list[str] = field(default_factory=list)
    allowed: list[tuple[int, re.Pattern[str]]] = field(default_factory=list)
    allowed_seen: list[str] = field(default_factory=list)

    def allow(self, status: int, path_pattern: str) -> None:
        """Declare that an answer ``status`` to a URL path matching ``path_pattern`` is expected."""
        self.allowed.append((status, re.compile(path_pattern)))

    def _is_allowed(self, status: int, url: str) -> bool:
        path = urlsplit(url).path
        return any(s == status and p.search(path) for s, p in self.allowed)

    def on_request_failed(self, request: Request) -> None:
        if request.url in self.blocked:
            return  # we aborted it ourselves (not our server); recorded in ``blocked``
        self.problems.append(f"request failed: {request.method} {request.url} ({request.failure})")

    def on_response(self, response: Response) -> None:
        if response.status < 400:
            return
        if self._is_allowed(response.status, response.url):
            self.allowed_seen.append(response.url)
            return
        self.problems.append(
            f"unexpected HTTP {response.status}: {response.request.method} {response.url}"
        )

    def on_console(self, msg: ConsoleMessage) -> None:
        if msg.type != "error":
            return
        url = str(msg.location.get("url", ""))
        if msg.text.startswith("Failed to load resource") and (
            url in self.blocked or url in self.allowed_seen or self._any_allowed(url)
        ):
            return  # the network side is judged by on_response / on_request_failed
        self.problems.append(f"console error: {msg.text} ({url})")

    def _any_allowed(self, url: str) -> bool:
        return any(self._is_allowed(s, url) for s, _ in self.allowed)

    def on_page_error(self, error: Exception) -> None:
        self.problems.append(f"page error: {error}")

    def route(self, route: Route) -> None:
        url = route.request.url
        if url.startswith((self.origin, "data:", "blob:", "file:")):
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort("internetdisconnected")

    def check(self) -> None:
        if self.problems:
            raise AssertionError(
                "the page had problems:\n  " + "\n  ".join(dict.fromkeys(self.problems))
            )


def open_guarded_page(
    browser: Browser, server: LiveServer, **context_args: Any
) -> tuple[Page, NetworkGuard]:
    context = browser.new_context(**{"viewport": {"width": 1366, "height": 850}, **context_args})
    guard = NetworkGuard(origin=server.base_url)
    context.route("**/*", guard.route)
    page = context.new_page()
    page.on("requestfailed", guard.on_request_failed)
    page.on("response", guard.on_response)
    page.on("console", guard.on_console)
    page.on("pageerror", guard.on_page_error)
    page.set_default_timeout(10_000)
    return page, guard


@pytest.fixture()
def guarded(
    browser: Browser, live_server: LiveServer, request: pytest.FixtureRequest
) -> Iterator[tuple[Page, NetworkGuard]]:
    """A fresh browser context and page on the live server, with its network guard."""
    page, guard = open_guarded_page(browser, live_server)
    request.node._network_guard = guard
    yield page, guard
    page.context.close()


@pytest.fixture()
def page(guarded: tuple[Page, NetworkGuard]) -> Page:
    return guarded[0]


@pytest.fixture()
def guard(guarded: tuple[Page, NetworkGuard]) -> NetworkGuard:
    return guarded[1]


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Iterator[None]:
    """After the test body: fail it on any network or console problem its page had."""
    guard = getattr(item, "_network_guard", None)
    try:
        result = yield
    except BaseException as exc:
        if guard is not None and guard.problems:  # say what the page saw, too
            exc.add_note("the page had problems:\n  " + "\n  ".join(guard.problems))
        raise
    if guard is not None:
        guard.check()
    return result


@pytest.fixture(scope="session")
def seeded(live_server: LiveServer) -> Seeded:
    """Users, trucks and two uploaded runs (see ``tests/browser/seed.py``)."""
    return seed(live_server.database_url, live_server.base_url)


@pytest.fixture(scope="session")
def seeded_with_route(seeded: Seeded, live_server: LiveServer) -> Seeded:
    """``seeded`` plus a route made from its first run (road pieces, an auto curve)."""
    if seeded.route_id is None:
        seed_route(live_server.base_url, seeded)
    return seeded


def screenshot(page: Page, name: str) -> None:
    """Save ``<name>.png`` into $FRICTIONMAP_SCREENSHOT_DIR when set (docs/img for the docs)."""
    folder = os.environ.get("FRICTIONMAP_SCREENSHOT_DIR")
    if folder:
        size = page.viewport_size
        page.set_viewport_size({"width": 1366, "height": 1024})
        page.locator(".side").first.evaluate("e => e.scrollTo(0, 0)")
        page.wait_for_timeout(400)  # Leaflet follows the resize
        page.screenshot(path=os.path.join(folder, f"{name}.png"))
        if size:
            page.set_viewport_size(size)


def log_in(page: Page, server: LiveServer, username: str, password: str = PASSWORD) -> None:
    """Log the page's browser context in through the API (the log-in form has its own test)."""
    response = page.request.post(
        server.url("/api/v1/auth/login"), data={"username": username, "password": password}
    )
    assert response.ok, response.text()
