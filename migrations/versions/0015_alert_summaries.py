"""Alert summaries are written from the details when shown, in the server's units.

The stored summary was text in metres whatever ``FRICTIONMAP_UNITS`` said (the map
refresh, which raises spot alerts, sees no settings); the details hold the same facts in
SI units, so the column goes (``server/services/alerts/summaries.py``).

Revision ID: 0015_alert_summaries
Revises: 0014_alerts
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0015_alert_summaries"
down_revision = "0014_alerts"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.drop_column("alerts", "summary")


def downgrade() -> None:
    op.add_column(
        "alerts",
        sa.Column("summary", sa.String(length=300), server_default="", nullable=False),
    )
