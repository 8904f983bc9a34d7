"""Make a rendered page self-contained: its vendored scripts and stylesheets inlined, and
the files their CSS points at (images, fonts) as data: URLs, so the file works opened
from disk on a machine that cannot reach our server.
"""

from __future__ import annotations

import base64
import mimetypes
import re
from pathlib import Path

from server.web_assets import WEB_DIR

_SCRIPT = re.compile(r'<script\s+src="[^"]*?/static/(vendor/[^"?#]+)"[^>]*>\s*</script>')
_STYLE = re.compile(r'<link\s+rel="stylesheet"\s+href="[^"]*?/static/(vendor/[^"?#]+)"[^>]*/?>')
_CSS_URL = re.compile(r"""url\((['"]?)(?!data:|https?:|#)([^'")?#]+)([^'")]*)\1\)""")
_MIME = {".woff2": "font/woff2", ".woff": "font/woff", ".ttf": "font/ttf", ".svg": "image/svg+xml"}


def _file(rel: str) -> Path:
    path = (WEB_DIR / rel).resolve()
    if WEB_DIR.resolve() not in path.parents or not path.is_file():
        raise FileNotFoundError(f"no vendored asset {rel}")
    return path


def _data_url(path: Path) -> str:
    mime = (
        _MIME.get(path.suffix) or mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    )
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}"


def _css(rel: str) -> str:
    """The stylesheet with its relative url(...)s as data: URLs."""
    path = _file(rel)
    text = path.read_text(encoding="utf-8")

    def sub(m: re.Match[str]) -> str:
        target = (path.parent / m.group(2)).resolve()
        if not target.is_file():
            return m.group(0)
        return f'url("{_data_url(target)}")'

    return _CSS_URL.sub(sub, text)


def _leaflet_icons() -> str:
    """Leaflet's default marker images as data: URLs (it would load them beside its CSS)."""
    img = WEB_DIR / "vendor" / "leaflet" / "images"
    urls = {
        "iconUrl": "marker-icon.png",
        "iconRetinaUrl": "marker-icon-2x.png",
        "shadowUrl": "marker-shadow.png",
    }
    opts = ", ".join(f'{k}: "{_data_url(img / v)}"' for k, v in urls.items())
    return (
        f"<script>L.Icon.Default.imagePath = ''; L.Icon.Default.mergeOptions({{{opts}}});</script>"
    )


def inline_assets(html: str) -> str:
    """``html`` with every ``/static/vendor/...`` script and stylesheet inlined."""

    def script(m: re.Match[str]) -> str:
        code = _file(m.group(1)).read_text(encoding="utf-8").replace("</script", "<\\/script")
        extra = _leaflet_icons() if m.group(1) == "vendor/leaflet/leaflet.js" else ""
        return f"<script>{code}</script>{extra}"

    def style(m: re.Match[str]) -> str:
        return "<style>" + _css(m.group(1)).replace("</style", "<\\/style") + "</style>"

    return _STYLE.sub(style, _SCRIPT.sub(script, html))
