"""The web pages: log-in, the supervisor's friction map, the run view and the route editor.

Each page is a static HTML file from ``web/`` with a small JSON configuration put in its
``<script id="fm-config">`` (the base-map tile URL, the μ threshold, the user and role),
so the scripts need no extra request to start. Pages that need a user redirect to the
log-in page when there is none. The pages are not part of the JSON API's schema.
"""

from __future__ import annotations

import json
from functools import lru_cache
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from domain.display import display_config
from server.deps import SessionDep
from server.errors import NotFoundError
from server.routers.maps import REFRESH_BUDGET_S, BBoxDep, WindowDep
from server.security import safe_next_path
from server.services import folium_pages, friction_map, map_refresh
from server.services import routes as route_service
from server.services import runs as run_service
from server.services import trucks as truck_service
from server.services.pages import PageUser, page_user
from server.settings import Settings
from server.web_assets import STATIC_PREFIX, WEB_DIR

router = APIRouter(include_in_schema=False)

API_BASE = "/api/v1"


@lru_cache(maxsize=16)
def _template(name: str, mtime_ns: int) -> str:
    return (WEB_DIR / name).read_text(encoding="utf-8")


def _page_config(settings: Settings, user: PageUser | None) -> dict[str, Any]:
    return {
        "api_base": API_BASE,
        "static": STATIC_PREFIX,
        "tile_url": settings.tile_url,
        "mu_threshold": settings.mu_threshold,
        "display": display_config(settings.mu_threshold, settings.units),
        "user": None if user is None else {"username": user.username, "role": user.role},
        "can_edit_routes": user is not None and user.can_edit_routes,
    }


def render_page(name: str, settings: Settings, user: PageUser | None) -> HTMLResponse:
    """``web/<name>`` with its configuration filled in (JSON made safe inside ``<script>``)."""
    path = WEB_DIR / name
    html = _template(name, path.stat().st_mtime_ns)
    payload = json.dumps(_page_config(settings, user)).replace("<", "\\u003c")
    return HTMLResponse(
        html.replace("__FM_CONFIG__", payload),
        headers={"Cache-Control": "no-store"},
    )


def _login_redirect(request: Request) -> RedirectResponse:
    target = request.url.path + (f"?{request.url.query}" if request.url.query else "")
    from urllib.parse import quote

    return RedirectResponse(f"/login?next={quote(target, safe='')}", status_code=303)


def _user_page(request: Request, name: str) -> Response:
    settings: Settings = request.app.state.settings
    user = page_user(request)
    if user is None:
        return _login_redirect(request)
    return render_page(name, settings, user)


@router.get("/", response_class=RedirectResponse)
def home(request: Request) -> Response:
    return RedirectResponse("/map" if page_user(request) else "/login", status_code=303)


@router.get("/login", response_class=HTMLResponse)
def login_page(request: Request) -> Response:
    target = request.query_params.get("next")
    if target is not None and safe_next_path(target, default="") != target:
        return RedirectResponse("/login", status_code=303)  # never offer a way off-origin
    return render_page("login.html", request.app.state.settings, page_user(request))


@router.get("/map", response_class=HTMLResponse)
def map_page(request: Request) -> Response:
    return _user_page(request, "map.html")


@router.get("/editor", response_class=HTMLResponse)
def editor_page(request: Request) -> Response:
    return _user_page(request, "editor.html")


@router.get("/alerts", response_class=HTMLResponse)
def alerts_page(request: Request) -> Response:
    return _user_page(request, "alerts.html")  # issue 18: subscriptions; webhooks, log (admin)


@router.get("/runs/{run_id}", response_class=HTMLResponse)
def run_page(request: Request, run_id: int) -> Response:
    return _user_page(request, "run.html")


def _asset_base(request: Request) -> str:
    """Absolute URL of our static files, so a downloaded page still finds them."""
    return str(request.base_url).rstrip("/") + STATIC_PREFIX


@router.get("/pages/runs/{run_id}/report.html", response_class=HTMLResponse)
def run_report(request: Request, run_id: int, session: SessionDep) -> Response:
    """A run's shareable map report (folium), with its data inside the HTML."""
    if page_user(request) is None:
        return _login_redirect(request)
    try:
        run = run_service.get_run(session, run_id)
    except NotFoundError as exc:
        return HTMLResponse(_not_found_page(str(exc)), status_code=404)
    track = run_service.track(session, run_id)
    html = folium_pages.run_report_html(
        run.model_dump(), track.model_dump(), request.app.state.settings, _asset_base(request)
    )
    filename = f"run-{run_id}-report.html"
    return HTMLResponse(html, headers={"Content-Disposition": f'inline; filename="{filename}"'})


def _not_found_page(message: str) -> str:
    from html import escape

    return (
        '<!doctype html><html lang="en"><meta charset="utf-8"><title>Not found</title>'
        f'<p>{escape(message)}. <a href="/map">Back to the map</a></p></html>'
    )


@router.get("/pages/snapshot.html", response_class=HTMLResponse)
def map_snapshot(
    request: Request,
    session: SessionDep,
    window: WindowDep,
    bbox: BBoxDep,
) -> Response:
    """The friction map of a window (and bbox) as one self-contained HTML file, to share."""
    if page_user(request) is None:
        return _login_redirect(request)
    settings: Settings = request.app.state.settings
    map_refresh.refresh_pending(
        session, settings.mu_threshold, budget_s=REFRESH_BUDGET_S, tally=False
    )
    pieces = json.loads(
        friction_map.pieces_geojson(
            session, window, bbox, settings.mu_threshold, observed_only=True
        )
    )
    spots = json.loads(friction_map.spots_geojson(session, window, bbox, untreated=True))
    segments = route_service.segments_geojson(session, bbox)
    trucks = [t.model_dump(mode="json") for t in truck_service.list_trucks(session)]
    html = folium_pages.snapshot_html(
        pieces=pieces,
        spots=spots,
        segments=segments,
        trucks=trucks,
        since=window.since,
        until=window.until,
        settings=settings,
        asset_base=_asset_base(request),
    )
    name = f"friction-map-{window.until:%Y%m%dT%H%M}Z.html"
    return HTMLResponse(html, headers={"Content-Disposition": f'attachment; filename="{name}"'})


@router.get("/docs")
def api_docs() -> Response:
    """Swagger UI on /openapi.json, from the vendored copy (works offline)."""
    return HTMLResponse((WEB_DIR / "docs.html").read_text(encoding="utf-8"))
