"""Shareable pages rendered server-side with folium: a run's map report and a snapshot of
the friction map. Both embed their data (GeoJSON in the HTML) and load Leaflet and its
styles from our own server (``offline_folium_map``), never from a CDN.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from datetime import datetime
from typing import Any

import folium
from branca.element import Element, Figure

from domain.display import NO_DATA_COLOR, mu_classes
from domain.units import UnitSystem, display_units
from server.services.inline_assets import inline_assets
from server.settings import Settings
from server.web_assets import offline_folium_map

SEGMENT_COLOR = "#ffd400"
"""Treatment segments are yellow, as in the report's Figure 3.24."""


_TEMPLATE_LITERAL = str.maketrans({"`": "&#96;", "$": "&#36;", "\\": "&#92;"})


def tooltip_text(text: str) -> str:
    """``text`` inert where folium puts a tooltip: inside a JavaScript template literal
    (`` `...` ``) whose value Leaflet then shows as HTML. HTML-escaping alone leaves
    ``${...}`` to run as code; the characters that mean something to a template literal
    (backtick, ``$``, backslash) become HTML character references, which the literal
    passes through untouched and the browser shows as the characters themselves."""
    return html.escape(text, quote=True).translate(_TEMPLATE_LITERAL)


def mu_color(mu: float | None, threshold: float) -> str:
    """The legend's colour for ``mu`` (domain/display.py's classes; grey for no reading)."""
    if mu is None:
        return NO_DATA_COLOR
    return next(
        c["color"] for c in mu_classes(threshold) if c["min_mu"] is None or mu >= c["min_mu"]
    )


def _legend_html(threshold: float, extra: Sequence[tuple[str, str]] = ()) -> str:
    """The supervisor map's legend (domain/display.py), as a fixed box on the page."""
    classes = mu_classes(threshold)
    rows = "".join(
        f'<div data-class="{c["key"]}"><span style="display:inline-block;width:22px;height:9px;'
        f'background:{c["color"]};margin-right:6px"></span>{html.escape(c["label"])} '
        f"({_range_text(c, classes[i - 1] if i else None)})</div>"
        for i, c in enumerate(classes)
    )
    rows += "".join(
        f'<div><span style="display:inline-block;width:22px;height:9px;background:{color};'
        f'margin-right:6px"></span>{html.escape(label)}</div>'
        for color, label in extra
    )
    return (
        '<div role="group" aria-label="Legend" style="position:fixed;bottom:24px;right:12px;'
        "z-index:1000;background:#fff;padding:8px 10px;border-radius:4px;font:13px sans-serif;"
        f'box-shadow:0 1px 4px rgba(0,0,0,.3)"><b>Road friction μ</b>{rows}</div>'
    )


def _range_text(c: dict[str, Any], above: dict[str, Any] | None) -> str:
    if c["min_mu"] is None:
        return f"μ < {above['min_mu']:.2f}" if above else "any μ"
    return f"μ ≥ {c['min_mu']:.2f}"


def _length_text(length_m: float, units: UnitSystem) -> str:
    """A run's length in the long unit of the page's units (mi or km)."""
    long = display_units(units)["long"]
    return f"{length_m / long['m_per']:.2f} {long['unit']}"


def _title_html(title: str, subtitle: str) -> str:
    return (
        '<div style="position:fixed;top:10px;left:60px;z-index:1000;background:#fff;'
        "padding:6px 10px;border-radius:4px;font:14px sans-serif;"
        f'box-shadow:0 1px 4px rgba(0,0,0,.3)"><h1 style="font-size:16px;margin:0">'
        f"{html.escape(title)}</h1><div>{html.escape(subtitle)}</div></div>"
    )


def _root(m: folium.Map) -> Figure:
    root = m.get_root()
    assert isinstance(root, Figure)
    return root


def _base_map(settings: Settings, asset_base: str, title: str) -> folium.Map:
    tiles: Any = None
    attr = None
    if settings.tile_url:
        tiles, attr = settings.tile_url, "&copy; OpenStreetMap contributors"
    m = offline_folium_map(asset_base, tiles=tiles, attr=attr, control_scale=True)
    _root(m).header.add_child(Element(f"<title>{html.escape(title)}</title>"))
    _root(m).header.add_child(Element('<link rel="icon" href="data:,">'))
    return m


def _stretches(
    coords: Sequence[tuple[float, float]], mus: Sequence[float], threshold: float
) -> Iterable[tuple[str, list[tuple[float, float]]]]:
    """Consecutive vertices of the same colour, as (colour, [(lat, lon), ...])."""
    current: list[tuple[float, float]] = []
    colour = None
    for (lon, lat), mu in zip(coords, mus, strict=True):
        c = mu_color(mu, threshold)
        if c != colour and current:
            current.append((lat, lon))
            yield colour or c, current
            current = []
        colour = c
        current.append((lat, lon))
    if len(current) >= 2 and colour:
        yield colour, current


def run_report_html(
    run: dict[str, Any], track: dict[str, Any], settings: Settings, asset_base: str
) -> str:
    """A run's map: its track coloured by μ, where the applicator was on, start and end."""
    threshold = settings.mu_threshold
    title = f"Run {run['client_run_id']} of {run['truck_name']}"
    props = track["properties"]
    prof = props["coordinateProperties"]
    coords = [tuple(c) for c in (track.get("geometry") or {}).get("coordinates", [])]
    m = _base_map(settings, asset_base, title)
    started = _fmt_time(run.get("started_at"))
    lowest = "–" if props["mu_min"] is None else f"{props['mu_min']:.2f}"
    subtitle = (
        f"{started} · {_length_text(props['length_m'], settings.units)} · "
        f"{props['observation_count']} observations · lowest μ {lowest}"
    )
    if coords:
        for colour, line in _stretches(coords, prof["mu"], threshold):
            folium.PolyLine(line, color=colour, weight=6, opacity=0.95).add_to(m)
        on_group = folium.FeatureGroup(name="applicator on").add_to(m)
        for (lon, lat), on in zip(coords, prof["applicator_on"], strict=True):
            if on:
                folium.CircleMarker(
                    (lat, lon), radius=3, color="#d7191c", fill=True, weight=0, fill_opacity=0.9
                ).add_to(on_group)
        folium.Marker(
            (coords[0][1], coords[0][0]),
            tooltip="start",
            icon=folium.Icon(color="green", icon="play", prefix="fa"),
        ).add_to(m)
        folium.Marker(
            (coords[-1][1], coords[-1][0]),
            tooltip="end",
            icon=folium.Icon(color="darkblue", icon="flag-checkered", prefix="fa"),
        ).add_to(m)
        lats = [c[1] for c in coords]
        lons = [c[0] for c in coords]
        m.fit_bounds([(min(lats), min(lons)), (max(lats), max(lons))])
    _root(m).html.add_child(Element(_title_html(title, subtitle)))
    _root(m).html.add_child(Element(_legend_html(threshold, [("#d7191c", "applicator on (dots)")])))
    return str(_root(m).render())


def _fmt_time(value: Any) -> str:
    if isinstance(value, datetime):
        return value.strftime("%Y-%m-%d %H:%M UTC")
    return str(value or "")


def snapshot_html(
    *,
    pieces: dict[str, Any],
    spots: dict[str, Any],
    segments: dict[str, Any],
    trucks: Sequence[dict[str, Any]],
    since: datetime,
    until: datetime,
    settings: Settings,
    asset_base: str,
) -> str:
    """The friction map of a time window as one HTML file: pieces by μ, spots, segments, trucks."""
    threshold = settings.mu_threshold
    title = "Fleet friction map snapshot"
    m = _base_map(settings, asset_base, title)
    bounds: list[tuple[float, float]] = []

    def track_bounds(fc: dict[str, Any]) -> None:
        for f in fc.get("features", []):
            for lon, lat, *_ in _coords(f.get("geometry")):
                bounds.append((lat, lon))

    folium.GeoJson(
        segments,
        name="treatment segments",
        style_function=lambda f: {"color": SEGMENT_COLOR, "weight": 13, "opacity": 0.8},
    ).add_to(m)
    folium.GeoJson(
        pieces,
        name="road friction",
        style_function=lambda f: {
            "color": mu_color(f["properties"].get("latest_mu"), threshold),
            "weight": 5,
        },
        tooltip=folium.GeoJsonTooltip(
            fields=["latest_mu", "min_mu"], aliases=["latest μ", "lowest μ"], localize=True
        )
        if pieces.get("features")
        else None,
    ).add_to(m)
    folium.GeoJson(
        spots,
        name="untreated slippery spots",
        style_function=lambda f: {"color": "#d7191c", "weight": 9, "dashArray": "10 6"},
    ).add_to(m)
    for t in trucks:
        state = t.get("state") or {}
        pos = state.get("position")
        if pos:
            folium.Marker(
                (pos["lat"], pos["lon"]),
                tooltip=tooltip_text(
                    f"{t['name']} · applicator {'on' if state.get('applicator_on') else 'off'}"
                ),
                icon=_truck_icon(state.get("heading_deg"), bool(state.get("applicator_on"))),
            ).add_to(m)
            bounds.append((pos["lat"], pos["lon"]))
    for fc in (pieces, spots, segments):
        track_bounds(fc)
    if bounds:
        lats, lons = [b[0] for b in bounds], [b[1] for b in bounds]
        m.fit_bounds([(min(lats), min(lons)), (max(lats), max(lons))])
    else:
        m.location, m.options["zoom"] = [45.0, -93.2], 10
    folium.LayerControl(collapsed=True).add_to(m)
    subtitle = f"{_fmt_time(since)} – {_fmt_time(until)} · {len(spots.get('features', []))} "
    subtitle += "untreated spots"
    _root(m).html.add_child(Element(_title_html(title, subtitle)))
    _root(m).html.add_child(
        Element(
            _legend_html(threshold, [(SEGMENT_COLOR, "treatment segment"), ("#d7191c", "spot")])
        )
    )
    return inline_assets(str(_root(m).render()))  # one file that works with no server


def _truck_icon(heading_deg: float | None, applicator_on: bool) -> folium.DivIcon:
    """A round marker with an arrow along the heading (no icon font: a snapshot opened from
    a file could not load one from our server)."""
    colour = "#d7191c" if applicator_on else "#34495e"
    return folium.DivIcon(
        icon_size=(26, 26),
        icon_anchor=(13, 13),
        html=f'<div style="width:24px;height:24px;border-radius:50%;background:{colour};'
        "border:2px solid #fff;box-shadow:0 0 3px rgba(0,0,0,.6);color:#fff;display:flex;"
        "align-items:center;justify-content:center;font:bold 13px sans-serif;"
        f'transform:rotate({heading_deg or 0:.0f}deg)">&#9650;</div>',
    )


def _coords(geometry: dict[str, Any] | None) -> list[list[float]]:
    if not geometry:
        return []
    kind, c = geometry.get("type"), geometry.get("coordinates", [])
    if kind == "Point":
        return [c]
    if kind == "LineString":
        return list(c)
    if kind == "MultiLineString":
        return [p for line in c for p in line]
    return []
