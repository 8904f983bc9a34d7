"""GeoAlchemy2 against the real PostGIS: points in SRID 4326, distances in metres."""

from __future__ import annotations

from geoalchemy2 import Geography, Geometry
from geoalchemy2.shape import from_shape, to_shape
from shapely.geometry import Point
from sqlalchemy import Column, Integer, MetaData, String, Table, cast, func, select
from sqlalchemy.engine import Engine


def test_geoalchemy2_round_trip_and_dwithin_in_metres(engine: Engine) -> None:
    meta = MetaData()
    places = Table(
        "places_roundtrip",
        meta,
        Column("id", Integer, primary_key=True),
        Column("name", String),
        Column("geom", Geometry("POINT", srid=4326)),
    )
    meta.create_all(engine)
    # Minneapolis; ~111 m north; ~1.1 km north
    origin = (-93.2650, 44.9778)
    rows = [
        {"name": "origin", "geom": from_shape(Point(*origin), srid=4326)},
        {"name": "near", "geom": from_shape(Point(origin[0], origin[1] + 0.001), srid=4326)},
        {"name": "far", "geom": from_shape(Point(origin[0], origin[1] + 0.01), srid=4326)},
    ]
    with engine.begin() as conn:
        conn.execute(places.insert(), rows)
        back = conn.execute(select(places.c.name, places.c.geom).order_by(places.c.id)).all()
        assert [r.name for r in back] == ["origin", "near", "far"]
        p = to_shape(back[1].geom)
        assert abs(p.x - origin[0]) < 1e-9 and abs(p.y - (origin[1] + 0.001)) < 1e-9
        assert conn.execute(select(func.ST_SRID(places.c.geom)).limit(1)).scalar_one() == 4326

        here = cast(from_shape(Point(*origin), srid=4326), Geography)
        within_200m = (
            conn.execute(
                select(places.c.name)
                .where(func.ST_DWithin(cast(places.c.geom, Geography), here, 200.0))
                .order_by(places.c.id)
            )
            .scalars()
            .all()
        )
        assert within_200m == ["origin", "near"]

        d_far = conn.execute(
            select(func.ST_Distance(cast(places.c.geom, Geography), here)).where(
                places.c.name == "far"
            )
        ).scalar_one()
        assert 1100 < d_far < 1120  # 0.01° of latitude ≈ 1111 m
