"""Revocable sessions: a per-user token version, signed into every cookie and API token.

Log-out and a password, role or activity change bump it, so every token issued before
stops being accepted (docs/server.md, "Security").

Revision ID: 0007_sessions
Revises: 0006_altitude
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0007_sessions"
down_revision = "0006_altitude"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column(
        "users", sa.Column("token_version", sa.Integer(), server_default="0", nullable=False)
    )


def downgrade() -> None:
    op.drop_column("users", "token_version")
