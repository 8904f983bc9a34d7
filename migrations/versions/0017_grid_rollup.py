"""The observation grid's roll-up: ``observation_cell_hours`` (per grid cell of each zoom
below the raw zoom, run and UTC hour) and ``observation_cell_days`` (per cell and UTC day
over all runs), filled from the observations there are
(``server/services/observation_cells.py`` keeps them from then on).

Revision ID: 0017_grid_rollup
Revises: 0016_map_scale
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0017_grid_rollup"
down_revision = "0016_map_scale"
branch_labels = None
depends_on = None

# frozen copies of server.services.observation_cells' constants and SQL as of this revision
_FINEST = 14
_WORLD_M = 2 * 20037508.342789244
_HALF_CELL_M = _WORLD_M / (1 << _FINEST) / 512
_HALF_CELLS = f"""
SELECT o.run_id, date_trunc('hour', o.t, 'UTC') AS hour,
       floor((ST_X(o.p) + {_WORLD_M / 2!r}) / {_HALF_CELL_M!r})::int AS ux,
       floor((ST_Y(o.p) + {_WORLD_M / 2!r}) / {_HALF_CELL_M!r})::int AS uy,
       count(*) AS n, sum(o.mu::float8) AS mu_sum, min(o.mu) AS min_mu
FROM (
    SELECT run_id, t, mu, ST_Transform(geom, 3857) AS p FROM observations
    WHERE truck_id = :truck AND run_id = ANY(:runs) AND ST_Y(geom) BETWEEN -85.0511 AND 85.0511
      AND ST_X(geom) >= -180 AND ST_X(geom) < 180
) o
GROUP BY 1, 2, 3, 4"""
_HALF = [f"f{_FINEST} AS MATERIALIZED ({_HALF_CELLS})"] + [
    f"f{z} AS MATERIALIZED (SELECT run_id, hour, ux >> 1 AS ux, uy >> 1 AS uy, "
    f"sum(n) AS n, sum(mu_sum) AS mu_sum, min(min_mu) AS min_mu FROM f{z + 1} GROUP BY 1, 2, 3, 4)"
    for z in range(_FINEST - 1, -1, -1)
]
_CELLS = [
    f"SELECT {z}, (ux >> 9) * {1 << z} + ({(1 << z) - 1} - (uy >> 9)), hour, "
    "(((ux & 511) + 1) >> 1) * 257 + (((uy & 511) + 1) >> 1), run_id, "
    f"sum(n), sum(mu_sum), min(min_mu) FROM f{z} GROUP BY 2, 3, 4, 5"
    for z in range(_FINEST, -1, -1)
]
_HOURS = (
    "WITH " + ",\n".join(_HALF) + "\n"
    "INSERT INTO observation_cell_hours (zoom, tile, hour, cell, run_id, n, mu_sum, min_mu)\n"
    + "\nUNION ALL\n".join(_CELLS)
)
_DAYS = """
INSERT INTO observation_cell_days (zoom, tile, day, cell, n, mu_sum, min_mu)
SELECT h.zoom, h.tile, date_trunc('day', h.hour, 'UTC'), h.cell,
       sum(h.n), sum(h.mu_sum), min(h.min_mu)
FROM observation_cell_hours h WHERE h.zoom = :z
GROUP BY 1, 2, 3, 4"""
_RUNS_PER_STATEMENT = 20
"""a statement groups ~15 zooms × its runs' half cells: bounded, whatever the history"""


def _bucket_columns() -> list[sa.Column]:
    return [
        sa.Column("zoom", sa.SmallInteger(), nullable=False),
        sa.Column("tile", sa.Integer(), nullable=False),
        sa.Column("cell", sa.Integer(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("mu_sum", sa.Float(), nullable=False),
        sa.Column("min_mu", sa.REAL(), nullable=False),
    ]


def upgrade() -> None:
    # the keys and indexes are made after the fill: one build each instead of ~10 M inserts
    op.create_table(
        "observation_cell_hours",
        *_bucket_columns(),
        sa.Column("hour", sa.DateTime(timezone=True), nullable=False),
        sa.Column("run_id", sa.BigInteger(), nullable=False),
    )
    op.create_table(
        "observation_cell_days",
        *_bucket_columns(),
        sa.Column("day", sa.DateTime(timezone=True), nullable=False),
    )
    bind = op.get_bind()
    bind.execute(sa.text("SET LOCAL work_mem = '256MB'"))
    by_truck: dict[int, list[int]] = {}
    for run_id, truck_id in bind.execute(sa.text("SELECT id, truck_id FROM runs ORDER BY id")):
        by_truck.setdefault(truck_id, []).append(run_id)
    for truck_id, runs in by_truck.items():  # (truck, run): the observations' key prefix
        for i in range(0, len(runs), _RUNS_PER_STATEMENT):
            batch = runs[i : i + _RUNS_PER_STATEMENT]
            bind.execute(sa.text(_HOURS), {"truck": truck_id, "runs": batch})
    for z in range(_FINEST + 1):
        bind.execute(sa.text(_DAYS), {"z": z})
    op.create_primary_key(
        op.f("pk_observation_cell_hours"),
        "observation_cell_hours",
        ["zoom", "tile", "hour", "cell", "run_id"],
    )
    op.create_index("ix_observation_cell_hours_run_id", "observation_cell_hours", ["run_id"])
    op.create_primary_key(
        op.f("pk_observation_cell_days"), "observation_cell_days", ["zoom", "tile", "day", "cell"]
    )


def downgrade() -> None:
    op.drop_table("observation_cell_days")
    op.drop_index("ix_observation_cell_hours_run_id", table_name="observation_cell_hours")
    op.drop_table("observation_cell_hours")
