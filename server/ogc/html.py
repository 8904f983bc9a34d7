"""HTML views of the feed's documents (conformance class ``html``), rendered with Jinja2.

Templates in server/ogc/templates extend one base page; autoescaping is on, and the pages
have no scripts at all (the feed's map is /public, which reads the JSON).
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path
from typing import Any

from jinja2 import Environment, FileSystemLoader, select_autoescape

from server.ogc.collections import CLASS_COLORS

TEMPLATES = Path(__file__).resolve().parent / "templates"


def show(value: Any) -> str:
    """A property value for a table cell: times in UTC to the second, yes/no, JSON."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, dict | list):
        return json.dumps(value)
    if isinstance(value, str) and len(value) >= 19 and value[10:11] == "T":
        try:
            t = datetime.fromisoformat(value)
        except ValueError:
            return value
        if t.tzinfo is not None:
            return f"{t.astimezone(UTC):%Y-%m-%d %H:%M:%S} UTC"
    return str(value)


@lru_cache(maxsize=1)
def _env() -> Environment:
    env = Environment(
        loader=FileSystemLoader(TEMPLATES),
        autoescape=select_autoescape(["html"]),
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["show"] = show
    return env


def delay_text(delay_s: float) -> str:
    if delay_s % 3600 == 0 and delay_s >= 3600:
        return f"{delay_s / 3600:g} h"
    if delay_s % 60 == 0:
        return f"{delay_s / 60:g} min"
    return f"{delay_s:g} s"


def render(
    template: str,
    *,
    title: str,
    doc: dict[str, Any],
    crumbs: list[tuple[str, str]],
    json_href: str,
    delay_s: float,
    **extra: Any,
) -> str:
    return (
        _env()
        .get_template(template)
        .render(
            title=title,
            doc=doc,
            links=doc.get("links", []),
            crumbs=crumbs,
            json_href=json_href,
            delay_text=delay_text(delay_s),
            colors=CLASS_COLORS,
            **extra,
        )
    )
