"""The printable shift report (proof of treatment) in Chromium at desk and phone sizes, and
the material figures and report link on the supervisor map.

The seeded run (tests/browser/seed.py) crosses one icy stretch with the applicator off and
one with it on, on a route made from it (with an automatic curve segment on its arc).
"""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import LiveServer, log_in
from tests.browser.seed import Seeded

pytestmark = pytest.mark.browser

SIZES = {"desk": {"width": 1366, "height": 850}, "phone": {"width": 390, "height": 844}}


def _no_sideways_scroll(page: Page) -> None:
    """The page itself never scrolls sideways (wide tables scroll inside their box)."""
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= page.viewport_size["width"], width


@pytest.mark.parametrize("size", SIZES)
def test_shift_report_prints_at_desk_and_phone_sizes(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded, size: str
) -> None:
    page.set_viewport_size(SIZES[size])
    log_in(page, live_server, seeded_with_route.users["supervisor"])
    page.goto(live_server.url("/pages/shift-report.html"))
    expect(page.get_by_role("heading", name="Proof of treatment: shift report")).to_be_visible()
    # the run's route sections: the browser tests' routes all lie on the seeded track, and
    # a stretch is reported under every route whose road it is on, so each of them lists
    # the run's two stretches (how many routes depends on the other tests: not checked)
    headings = page.get_by_role("heading", level=2).all_inner_texts()
    assert [h for h in headings if h != "Trucks"], headings
    sections = page.locator("section.route").filter(has=page.locator("table.low-mu"))
    expect(sections.first).to_be_visible()
    for k in range(sections.count()):
        section = sections.nth(k)
        expect(section.locator("table.low-mu tbody tr")).to_have_count(2)
        expect(section.locator('tr[data-status="untreated"]')).to_have_count(1)
        expect(section.locator('tr[data-status="treated"]')).to_have_count(1)
    untreated = sections.first.locator('tr[data-status="untreated"]')
    expect(untreated).to_be_visible()
    # a segment pass of that route (its kind depends on the route, as above: the seeded
    # route's automatic curve alone, another test's route its stop sign)
    segment = page.locator("table.segments tbody tr").first
    expect(segment).to_contain_text(re.compile(r"#\d+ [a-z_]+"))
    expect(segment).to_contain_text(seeded_with_route.truck_names[0])
    trucks = page.locator("#trucks tbody tr")
    expect(trucks.first).to_contain_text(seeded_with_route.truck_names[0])
    _no_sideways_scroll(page)
    csv = page.get_by_role("link", name="CSV of this report")
    assert "/api/v1/fleet/shift-report.csv?since=" in (csv.get_attribute("href") or "")
    # printed: the links go, the tables stay, and a PDF comes out
    page.emulate_media(media="print")
    expect(page.locator(".actions")).to_be_hidden()
    expect(untreated).to_be_visible()
    pdf = page.pdf(width=f"{SIZES[size]['width']}px")
    assert pdf.startswith(b"%PDF") and len(pdf) > 2000
    page.screenshot(path=f"/tmp/shift-report-{size}.png", full_page=True)


def test_map_shows_material_and_links_the_shift_report(
    page: Page, live_server: LiveServer, seeded_with_route: Seeded
) -> None:
    log_in(page, live_server, seeded_with_route.users["supervisor"])
    page.goto(live_server.url("/map?window=day"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    # the seeded trucks have no spread rate: nothing counted, and the page says so
    expect(page.locator('[data-fig="material"]')).to_have_text("0.0 lb")
    expect(page.locator("#material-unrated")).to_be_visible()
    link = page.get_by_role("link", name="Shift report (print)")
    expect(link).to_have_attribute("href", re.compile(r"^/pages/shift-report\.html\?since="))
