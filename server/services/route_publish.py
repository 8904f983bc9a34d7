"""The publish gate: a route's working copy, its published versions, and who fetched them.

Operators edit the working copy (``routes`` and ``treatment_segments``). Publishing
freezes it as the route's next version; route packages carry only published versions,
so a save, a half-finished edit or a cab's route draft never reaches a truck by itself.
The editor shows how the working copy differs from the last version, and which trucks
have fetched that version (recorded from the trucks' own package requests).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from server.errors import NotFoundError
from server.schemas.routes import Publication, RouteChange, TruckFetch

SNAPSHOT_SQL = """
SELECT jsonb_build_object(
  'name', r.name,
  'coordinates', (ST_AsGeoJSON(r.geom, 8)::jsonb) -> 'coordinates',
  'segments', coalesce((
    SELECT jsonb_agg(jsonb_build_object(
      'id', s.id, 'kind', s.kind, 'source', s.source, 'start_m', s.start_m,
      'end_m', s.end_m, 'params', s.params, 'enabled', s.enabled,
      'coordinates', (ST_AsGeoJSON(s.geom, 8)::jsonb) -> 'coordinates'
    ) ORDER BY s.start_m, s.id)
    FROM treatment_segments s WHERE s.route_id = r.id), '[]'::jsonb)
) FROM routes r WHERE r.id = :r
"""
"""a route's working copy as it would be published (the same JSON a publication keeps)"""

_SEGMENT_FIELDS = ("kind", "start_m", "end_m", "params", "enabled")


def working_copy(session: Session, route_id: int) -> dict[str, Any]:
    content = session.execute(text(SNAPSHOT_SQL), {"r": route_id}).scalar_one_or_none()
    if content is None:
        raise NotFoundError(f"route {route_id} does not exist")
    return dict(content)


def latest(session: Session, route_id: int) -> Any:
    """The route's last publication row (version, published_at, published_by, content)."""
    return session.execute(
        text(
            "SELECT version, published_at, published_by, content FROM route_publications "
            "WHERE route_id = :r ORDER BY version DESC LIMIT 1"
        ),
        {"r": route_id},
    ).one_or_none()


def latest_of(session: Session, route_ids: list[int]) -> dict[int, Any]:
    """The last publication of each of ``route_ids`` that has one."""
    rows = session.execute(
        text(
            "SELECT DISTINCT ON (route_id) route_id, version, published_at, published_by, "
            "content FROM route_publications WHERE route_id = ANY(:ids) "
            "ORDER BY route_id, version DESC"
        ),
        {"ids": route_ids},
    ).all()
    return {r.route_id: r for r in rows}


def publish(session: Session, route_id: int, by: str) -> tuple[Any, bool]:
    """Publish the working copy as the next version, unless it equals the last one.

    Returns the (new or unchanged) last publication and whether a version was made."""
    session.execute(
        text("SELECT id FROM routes WHERE id = :r FOR UPDATE"), {"r": route_id}
    ).one_or_none()
    content = working_copy(session, route_id)
    last = latest(session, route_id)
    if last is not None and last.content == content:
        return last, False
    version = 1 if last is None else int(last.version) + 1
    session.execute(
        text(
            "INSERT INTO route_publications (route_id, version, published_by, content) "
            f"SELECT :r, :v, :by, ({SNAPSHOT_SQL})"
        ),
        {"r": route_id, "v": version, "by": by[:64]},
    )
    session.commit()
    return latest(session, route_id), True


def _seg_change(
    change: str, seg: dict[str, Any], detail: str = "", was: dict[str, Any] | None = None
) -> RouteChange:
    return RouteChange(
        change=change,
        segment_id=seg["id"],
        kind=seg["kind"],
        start_m=seg["start_m"],
        end_m=seg["end_m"],
        was_start_m=None if was is None else was["start_m"],
        was_end_m=None if was is None else was["end_m"],
        detail=detail,
    )


def _segment_detail(old: dict[str, Any], new: dict[str, Any]) -> str:
    parts = []
    if old["kind"] != new["kind"]:
        parts.append(f"kind was {old['kind']}")
    if (old["start_m"], old["end_m"]) != (new["start_m"], new["end_m"]):
        parts.append("moved")
    if old["enabled"] != new["enabled"]:
        parts.append("now used" if new["enabled"] else "now not used")
    if old["params"] != new["params"]:
        parts.append("parameters changed")
    return "; ".join(parts)


def differences(published: dict[str, Any] | None, working: dict[str, Any]) -> list[RouteChange]:
    """What publishing ``working`` would change for the trucks, line by line."""
    if published is None:
        return [RouteChange(change="unpublished", detail="never published: no truck has it")]
    out = []
    if published["name"] != working["name"]:
        out.append(RouteChange(change="renamed", detail=f"was {published['name']!r}"))
    if published["coordinates"] != working["coordinates"]:
        out.append(RouteChange(change="line", detail="the route line was re-drawn"))
    old = {s["id"]: s for s in published["segments"]}
    new = {s["id"]: s for s in working["segments"]}
    for sid, seg in new.items():
        if sid not in old:
            out.append(_seg_change("added", seg))
        elif any(old[sid][f] != seg[f] for f in _SEGMENT_FIELDS):
            out.append(_seg_change("changed", seg, _segment_detail(old[sid], seg), old[sid]))
    out.extend(_seg_change("removed", seg) for sid, seg in old.items() if sid not in new)
    return out


def record_fetch(session: Session, truck_id: int, route_versions: dict[int, int]) -> None:
    """A truck got (200) or confirmed (304) a package holding these route versions."""
    if not route_versions:
        return
    session.execute(
        text(
            "INSERT INTO route_package_fetches (truck_id, route_id, route_version) "
            "VALUES (:t, :r, :v) ON CONFLICT (truck_id, route_id, route_version) "
            "DO UPDATE SET last_fetched_at = now()"
        ),
        [{"t": truck_id, "r": r, "v": v} for r, v in route_versions.items()],
    )
    session.commit()


def publication(session: Session, route_id: int, last: Any) -> Publication:
    """The last publication with the trucks that have fetched it (latest first)."""
    rows = session.execute(
        text(
            "SELECT f.truck_id, t.name, f.first_fetched_at, f.last_fetched_at "
            "FROM route_package_fetches f JOIN trucks t ON t.id = f.truck_id "
            "WHERE f.route_id = :r AND f.route_version = :v ORDER BY f.first_fetched_at DESC"
        ),
        {"r": route_id, "v": last.version},
    ).all()
    return Publication(
        version=last.version,
        published_at=last.published_at,
        published_by=last.published_by,
        fetched_by=[
            TruckFetch(
                truck_id=r.truck_id,
                truck_name=r.name,
                first_fetched_at=r.first_fetched_at,
                last_fetched_at=r.last_fetched_at,
            )
            for r in rows
        ],
    )


def state(session: Session, route_id: int) -> tuple[Publication | None, list[RouteChange]]:
    """The route's last publication (None: never published) and the unpublished changes."""
    last = latest(session, route_id)
    changes = differences(None if last is None else last.content, working_copy(session, route_id))
    return (None if last is None else publication(session, route_id, last)), changes
