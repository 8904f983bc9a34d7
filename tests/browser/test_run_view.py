"""Run view: the track, μ against distance with the applicator under it, exports, report."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from domain.display import mu_classes
from tests.browser.conftest import LiveServer, log_in
from tests.browser.seed import Seeded, road_track

pytestmark = pytest.mark.browser


def test_run_view_plots_mu_and_applicator(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    log_in(page, live_server, seeded.users["supervisor"])
    run_id = seeded.run_ids[0]
    page.goto(live_server.url(f"/runs/{run_id}"))
    expect(page.locator("body")).to_have_attribute("data-ready", "true")
    # one plotted point per uploaded observation
    expect(page.locator("body")).to_have_attribute("data-plotted", str(len(road_track())))
    # the applicator was on over the treated icy stretch only: one band
    expect(page.locator("#plot rect.applicator-on")).to_have_count(1)
    # one definition of the μ classes: the legend is the served one (domain/display.py),
    # and distances speak the page's units (US customary by default)
    classes = [c["key"] for c in mu_classes(live_server.settings.mu_threshold)]
    legend = page.locator(".legend [data-class]")
    expect(legend).to_have_count(len(classes) + 1)  # and "no data"
    assert legend.evaluate_all("ds => ds.map(d => d.dataset.class)") == [*classes, "none"]
    expect(page.locator(".legend")).to_contain_text("good grip")
    expect(page.locator("#run-facts")).to_contain_text(re.compile(r"length\s*[\d.]+ (ft|mi)"))
    ticks = page.locator("#plot text.tick-d").all_text_contents()
    assert ticks and all(re.fullmatch(r"[\d.]+ (ft|mi)", t) for t in ticks), ticks
    for fmt in ("geojson", "csv", "gpx"):
        link = page.locator(f'#exports a[data-format="{fmt}"]')
        expect(link).to_have_attribute("href", f"/api/v1/maps/runs/{run_id}/export.{fmt}")
    with page.expect_download() as download:
        page.locator('#exports a[data-format="gpx"]').click()
    gpx = download.value.path().read_text()
    assert gpx.count("<trkpt") == len(road_track())
    expect(page.get_by_role("link", name="Map report (shareable HTML)")).to_have_attribute(
        "href", f"/pages/runs/{run_id}/report.html"
    )


def test_run_report_is_a_folium_page_served_offline(
    page: Page, live_server: LiveServer, seeded: Seeded
) -> None:
    log_in(page, live_server, seeded.users["supervisor"])
    page.goto(live_server.url(f"/pages/runs/{seeded.run_ids[0]}/report.html"))
    # Leaflet came from our server (all else is blocked) and drew the coloured track
    assert page.evaluate("typeof L") == "object"
    strokes = page.locator("path.leaflet-interactive").evaluate_all(
        "ps => ps.map(p => p.getAttribute('stroke'))"
    )
    assert strokes.count("#7b0a2a") == 2  # the two icy stretches, in the ice colour
    assert strokes.count("#1a9850") == 3  # dry before, between and after
    expect(page.get_by_role("heading", name="Run run-001 of Plow 12")).to_be_visible()
    # the legend is the supervisor map's (domain/display.py), the length in the page's units
    classes = [c["key"] for c in mu_classes(live_server.settings.mu_threshold)]
    keys = page.locator("[aria-label=Legend] [data-class]").evaluate_all(
        "ds => ds.map(d => d.dataset.class)"
    )
    assert keys == classes
    expect(page.locator("body")).to_contain_text(re.compile(r"· [\d.]+ mi ·"))
    page.screenshot(path="/tmp/run-report.png")
