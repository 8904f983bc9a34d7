"""Each truck's own applicator delay and spinner drop height, for the treatment judgement.

Existing trucks get the defaults the server assumed for every truck until now
(``domain.vocabulary``: 0.387 s, 1.35 m), so their spots are judged as before.

Revision ID: 0009_truck_applicator
Revises: 0008_publish
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0009_truck_applicator"
down_revision = "0008_publish"
branch_labels = None
depends_on = None

APPLICATOR_DELAY_S_DEFAULT = 0.387
CONVENTIONAL_DROP_HEIGHT_M_DEFAULT = 1.35
"""frozen copies of domain.vocabulary's defaults as of this revision"""


def upgrade() -> None:
    op.add_column(
        "trucks",
        sa.Column(
            "applicator_delay_s",
            sa.Float(),
            server_default=sa.text(repr(APPLICATOR_DELAY_S_DEFAULT)),
            nullable=False,
        ),
    )
    op.add_column(
        "trucks",
        sa.Column(
            "drop_height_m",
            sa.Float(),
            server_default=sa.text(repr(CONVENTIONAL_DROP_HEIGHT_M_DEFAULT)),
            nullable=False,
        ),
    )
    op.create_check_constraint(
        op.f("ck_trucks_applicator_delay_s"), "trucks", "applicator_delay_s >= 0"
    )
    op.create_check_constraint(op.f("ck_trucks_drop_height_m"), "trucks", "drop_height_m >= 0")


def downgrade() -> None:
    op.drop_constraint(op.f("ck_trucks_drop_height_m"), "trucks", type_="check")
    op.drop_constraint(op.f("ck_trucks_applicator_delay_s"), "trucks", type_="check")
    op.drop_column("trucks", "drop_height_m")
    op.drop_column("trucks", "applicator_delay_s")
