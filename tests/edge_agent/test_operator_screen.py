"""The operator screen: its HTTP API, and the page in Debian's Chromium (Playwright)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Page, expect

from edge_agent.control import ManualMode
from edge_agent.operator_screen import OperatorScreen
from edge_agent.runtime.route import package_geojson, parse_package
from tests.chromium import CHROMIUM, CHROMIUM_ARGS
from tests.edge_agent.test_runtime import Rig, drive, rig
from tests.edge_agent.test_runtime_data import Drive, package


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args: dict[str, Any]) -> dict[str, Any]:
    return {
        **browser_type_launch_args,
        "executable_path": CHROMIUM,
        "args": CHROMIUM_ARGS,
    }


@pytest.fixture()
def screen(tmp_path: Path) -> Iterator[tuple[Rig, OperatorScreen]]:
    pkg = package(segments=[(150.0, 180.0)])
    r = rig(tmp_path, pkg)
    saved: list[int] = []

    def save() -> dict[str, Any]:
        path = r.agent.save_recording(tmp_path / "drafts")
        saved.append(1)
        return {"detail": f"saved {path.name if path else 'nothing'}", "sent": False}

    s = OperatorScreen(
        r.agent,
        port=0,
        route_geojson=lambda: package_geojson(parse_package(pkg)),
        save_recording=save,
    )
    s.start()
    yield r, s
    s.stop()


def test_screen_api_modes_override_marks_and_errors(screen: tuple[Rig, OperatorScreen]) -> None:
    r, s = screen
    with httpx.Client(base_url=s.url) as c:
        state = c.get("/api/state").json()
        assert state["applicator_on"] is False and state["mode"] == "auto"
        assert c.post("/api/manual", json={"manual": "on"}).json()["manual"] == "on"
        assert r.agent.manual is ManualMode.ON
        bad = c.post("/api/manual", json={"manual": "maybe"})
        assert bad.status_code == 400 and "manual must be one of" in bad.json()["detail"]
        assert c.post("/api/mark", json={"kind": "bridge"}).status_code == 400  # not mapping
        assert c.post("/api/mode", json={"mode": "map"}).json()["mode"] == "map"
        drive(r, Drive(duration_s=2.0))
        mark = c.post("/api/mark", json={"kind": "bridge"}).json()["mark"]
        assert mark["kind"] == "bridge"
        assert c.post("/api/mode", json={"mode": "warp"}).status_code == 400
        assert c.post("/api/nothing", json={}).status_code == 404
        route = c.get("/api/route").json()
        kinds = [f["properties"]["kind"] for f in route["features"]]
        assert kinds == ["route", "bridge"]
        assert c.get("/static/../server.py").status_code == 404
        assert c.get("/static/vendor/leaflet/leaflet.js").status_code == 200
        assert c.post("/api/map/save", json={}).json()["detail"].startswith("saved route-draft")


@pytest.mark.browser
def test_page_turns_red_on_ice_and_marks_points(
    screen: tuple[Rig, OperatorScreen], page: Page
) -> None:
    r, s = screen
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("requestfailed", lambda req: problems.append(f"failed {req.url}"))
    page.route(
        "**/*",
        lambda route: route.continue_() if route.request.url.startswith(s.url) else route.abort(),
    )
    page.goto(s.url + "/")
    indicator = page.locator("#indicator")
    expect(indicator).to_have_class("indicator off")
    expect(page.locator("#indicator-state")).to_have_text("OFF")
    expect(page.locator("#mapping")).to_be_hidden()

    # drive onto an ice patch: the wheel finds it, the applicator reaches it. The test feeds
    # the drive faster than real time and a lock is not fair, so the screen's poll would
    # wait for the whole drive (and rightly say "no contact" after 1.5 s): hand the page a
    # turn every simulated second, as the real 250 Hz loop's idle time does.
    def page_polls() -> None:
        with page.expect_response(lambda resp: resp.url.endswith("/api/state")):
            pass

    every_s = {float(t): page_polls for t in range(1, 10)}
    drive(r, Drive(duration_s=10.0, ice_m=[(100.0, 130.0)]), at=every_s)
    assert r.agent.state().applicator_on
    expect(indicator).to_have_class("indicator on")
    expect(page.locator("#indicator-reason")).to_have_text("LOW FRICTION")
    expect(page.locator("#mu")).not_to_have_text("–")
    expect(page.locator("#speed")).to_contain_text("mph")
    # map-creation mode: one tap per mark
    page.get_by_role("button", name="Map creation").click()
    expect(page.locator("#mapping")).to_be_visible()
    page.get_by_role("button", name="Stop sign").click()
    expect(page.locator("#save-result")).to_have_text("Stop sign marked")
    page.get_by_role("button", name="Bridge").click()
    expect(page.locator("#rec-marks")).to_have_text("2")
    assert r.agent.recording is not None
    assert [m["kind"] for m in r.agent.recording.marks] == ["stop_sign", "bridge"]
    page.get_by_role("button", name="Save and send route draft").click()
    expect(page.locator("#save-result")).to_contain_text("saved route-draft")
    page.get_by_role("button", name="Force OFF").click()
    expect(page.locator("#mode-label")).to_contain_text("manual off")
    assert r.agent.manual is ManualMode.OFF
    assert problems == []
