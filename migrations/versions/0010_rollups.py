"""Running totals of finished surveys (``backend.rollups``): the ``rollup_counts`` table and
``respondents.answer_pattern`` (what each finished survey added to them), filled from the
answers already stored, so the dashboard and the results page stop scanning every answer.

Revision ID: 0010
Revises: 0009
Create Date: 2027-02-02
"""

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "rollup_counts",
        sa.Column("measure", sa.String(8), primary_key=True),
        sa.Column("attention_passed", sa.Boolean(), primary_key=True),
        sa.Column("group_column", sa.String(16), primary_key=True),
        sa.Column("group_value", sa.String(64), primary_key=True),
        sa.Column("key", sa.Text(), primary_key=True),
        sa.Column("shard", sa.SmallInteger(), primary_key=True),
        sa.Column("n", sa.BigInteger(), nullable=False),
    )
    with op.batch_alter_table("respondents", recreate="never") as batch:
        batch.add_column(sa.Column("answer_pattern", sa.Text(), nullable=True))
    from backend.attention import ATTENTION_ID
    from backend.rollups import rebuild  # the recount `backend rollups --rebuild` runs

    rebuild(op.get_bind(), ATTENTION_ID)


def downgrade() -> None:
    with op.batch_alter_table("respondents", recreate="never") as batch:
        batch.drop_column("answer_pattern")
    op.drop_table("rollup_counts")
