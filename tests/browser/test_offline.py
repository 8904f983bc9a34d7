"""Pages that must work with no network: the API docs (vendored Swagger UI)."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, NetworkGuard

pytestmark = pytest.mark.browser


def test_api_docs_load_from_our_server_alone(
    page: Page, live_server: LiveServer, guard: NetworkGuard
) -> None:
    page.goto(live_server.url("/docs"))
    expect(page.locator(".swagger-ui .info .title")).to_contain_text("frictionmap fleet server")
    expect(page.locator(".opblock-tag-section").first).to_be_visible()
    assert guard.blocked == []  # nothing asked of a CDN
    assert page.request.get(live_server.url("/redoc")).status == 404
