"""Static web assets: the ``web/`` folder served under ``/static``, and folium pointed at it.

folium loads Leaflet, jQuery, Bootstrap and Font Awesome from CDNs by default; the
pages we render with it must work offline, so every asset URL is replaced by our own.
"""

from __future__ import annotations

from pathlib import Path

import folium

WEB_DIR = Path(__file__).resolve().parent.parent / "web"
STATIC_PREFIX = "/static"

_FOLIUM_JS = {
    "leaflet": "vendor/leaflet/leaflet.js",
    "jquery": "vendor/jquery/jquery.min.js",
    "bootstrap": "vendor/bootstrap/bootstrap.bundle.min.js",
    "awesome_markers": "vendor/awesome-markers/leaflet.awesome-markers.js",
}
_FOLIUM_CSS = {
    "leaflet_css": "vendor/leaflet/leaflet.css",
    "bootstrap_css": "vendor/bootstrap/bootstrap.min.css",
    "awesome_markers_font_css": "vendor/fontawesome/css/all.min.css",
    "awesome_markers_css": "vendor/awesome-markers/leaflet.awesome-markers.css",
}


def offline_folium_map(base_url: str = STATIC_PREFIX, **kwargs: object) -> folium.Map:
    """A ``folium.Map`` whose scripts and stylesheets come from ``base_url`` (our server).

    Assets folium would fetch that we do not serve (glyphicons, the rotate css) are dropped:
    use ``folium.Icon(prefix="fa")`` for icons.
    """
    m = folium.Map(**kwargs)  # type: ignore[arg-type]
    m.glyphicons_css = ""  # folium inlines an @font-face that loads glyphicons from a CDN
    base = base_url.rstrip("/")
    m.default_js = [
        (name, f"{base}/{_FOLIUM_JS[name]}") for name, _ in m.default_js if name in _FOLIUM_JS
    ]
    m.default_css = [
        (name, f"{base}/{_FOLIUM_CSS[name]}") for name, _ in m.default_css if name in _FOLIUM_CSS
    ]
    return m
