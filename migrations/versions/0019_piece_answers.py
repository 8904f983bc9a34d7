"""Live map windows read one day of ``road_piece_since``: lay the table out in (day, piece)
order, as ``server/services/piece_state.py`` now writes it, instead of one row per heap
page (rows were written piece by piece: one day's 8,020 rows lay on 2,166 pages). No
schema change; the downgrade has nothing to undo.

Revision ID: 0019_piece_answers
Revises: 0018_material_tally
Create Date: 2026-12-17
"""

from alembic import op

revision = "0019_piece_answers"
down_revision = "0018_material_tally"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.execute("CLUSTER road_piece_since USING pk_road_piece_since")
    op.execute("ALTER TABLE road_piece_since SET WITHOUT CLUSTER")
    op.execute("ANALYZE road_piece_since")


def downgrade() -> None:
    pass
