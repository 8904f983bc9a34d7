"""Vendored assets are served by us and folium pages reference only our URLs."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings
from server.web_assets import offline_folium_map


def test_folium_page_references_only_local_assets(settings: Settings) -> None:
    html = offline_folium_map(location=[45.0, -93.2], zoom_start=12, tiles=None).get_root().render()
    external = [u for u in re.findall(r'(?:src|href)="([^"]+)"', html) if "://" in u]
    assert external == []
    local = re.findall(r'(?:src|href)="(/static/[^"]+)"', html)
    assert any(u.endswith("leaflet.js") for u in local)
    with TestClient(create_app(settings)) as client:
        for url in local:
            response = client.get(url)
            assert response.status_code == 200, url
            assert len(response.content) > 100, url
