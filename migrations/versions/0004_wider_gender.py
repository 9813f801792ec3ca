"""Widen respondents.gender: "prefer-not-to-say" is 17 characters (down: it becomes NULL).

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-12
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("respondents") as batch:
        batch.alter_column("gender", type_=sa.String(24), existing_type=sa.String(16),
                           existing_nullable=True)


def downgrade() -> None:
    # 0003 knew no "prefer-not-to-say" and its column cannot hold it: it becomes "not given"
    respondents = sa.table("respondents", sa.column("gender", sa.String))
    op.execute(respondents.update().where(respondents.c.gender == "prefer-not-to-say")
               .values(gender=None))
    with op.batch_alter_table("respondents") as batch:
        batch.alter_column("gender", type_=sa.String(16), existing_type=sa.String(24),
                           existing_nullable=True)
