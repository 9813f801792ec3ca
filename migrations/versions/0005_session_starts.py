"""Session starts per hashed address, for the rate limit on new sessions.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-12
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "session_starts",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("address_hash", sa.String(64), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_session_starts_address_hash", "session_starts", ["address_hash"])
    op.create_index("ix_session_starts_at", "session_starts", ["at"])


def downgrade() -> None:
    op.drop_table("session_starts")
