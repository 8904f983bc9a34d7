"""A hostile truck name stored in the database renders inert in the folium snapshot.

The name goes into a Leaflet tooltip, which folium writes inside a JavaScript template
literal: ``${...}`` there ran as code when a supervisor opened the snapshot (HTML-escaping
alone does not stop it). The names are written straight into the table, as an old
database or a bug elsewhere could have left them, past the API's name rule.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect
from sqlalchemy import text

from server.db import make_engine, make_session_factory
from server.models import Role
from server.schemas.users import UserCreate
from server.services import users as user_service
from server.settings import Settings
from server.web_assets import WEB_DIR
from tests.browser.conftest import LiveServer, log_in, open_guarded_page, run_live_server
from tests.browser.seed import PASSWORD

pytestmark = pytest.mark.browser

HOSTILE = [
    "${window.__pwned = 1}",
    '<img src=x onerror="window.__pwned = 2">',
    "`; window.__pwned = 3; `",
    "\\`${window.__pwned = 4}",
    "</script><script>window.__pwned = 5</script>",
]


@pytest.fixture()
def hostile_page(
    browser: Browser, hostile_server: LiveServer, request: pytest.FixtureRequest
) -> Iterator[Page]:
    """A guarded page on this test's own server (not the shared seeded one)."""
    page, guard = open_guarded_page(browser, hostile_server)
    request.node._network_guard = guard
    yield page
    page.context.close()


@pytest.fixture()
def hostile_server(settings: Settings) -> Iterator[LiveServer]:
    assert settings.database_url is not None
    engine = make_engine(settings.database_url, pool_size=1)
    with make_session_factory(engine)() as session:
        user_service.create_user(
            session, UserCreate(username="sup", password=PASSWORD, role=Role.SUPERVISOR)
        )
        for i, name in enumerate(HOSTILE):
            session.execute(
                text(
                    "INSERT INTO trucks (name, applicator_kind, wheel_to_applicator_m, "
                    "token_sha256, last_position, last_position_time, last_report_at) VALUES "
                    "(:n, 'conventional', 3, :tok, ST_SetSRID(ST_MakePoint(:lon, 45.0), 4326), "
                    "now(), now())"
                ),
                {"n": name, "tok": f"{i:064d}", "lon": -93.2 + 0.01 * i},
            )
        session.commit()
    engine.dispose()
    yield from run_live_server(settings)


def test_hostile_truck_names_are_inert_text_in_the_snapshot(
    hostile_page: Page, hostile_server: LiveServer, tmp_path: Path
) -> None:
    page = hostile_page
    log_in(page, hostile_server, "sup")
    response = page.request.get(hostile_server.url("/pages/snapshot.html"))
    assert response.ok, response.text()
    html = response.text()
    for name in HOSTILE:
        assert name not in html  # no payload survives unescaped anywhere in the file
    # no template substitution from our data (the inlined vendored libraries have their own)
    own = html
    for js in (WEB_DIR / "vendor").rglob("*.js"):
        own = own.replace(js.read_text(encoding="utf-8").replace("</script", "<\\/script"), "")
    assert "${" not in own.replace("${{", "")
    snapshot = tmp_path / "snapshot.html"
    snapshot.write_text(html, encoding="utf-8")
    dialogs: list[str] = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    page.goto(snapshot.as_uri())
    page.wait_for_function("() => typeof L === 'object'")
    markers = page.locator(".leaflet-marker-icon")
    expect(markers).to_have_count(len(HOSTILE))  # the script ran to the end: every marker
    shown = []
    for i in range(len(HOSTILE)):
        markers.nth(i).hover()
        tooltip = page.locator(".leaflet-tooltip")
        expect(tooltip).to_have_count(1)
        shown.append(tooltip.inner_text().split(" · ")[0].strip())
        page.mouse.move(0, 0)
        expect(tooltip).to_have_count(0)
    assert sorted(shown) == sorted(HOSTILE)  # each name shown as the text it is
    assert page.evaluate("window.__pwned") is None
    assert dialogs == []
