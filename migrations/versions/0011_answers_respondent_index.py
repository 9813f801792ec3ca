"""Drop ``ix_answers_respondent_id``: the unique index on (respondent_id, scenario_id) already
serves every lookup by respondent (its leading column), so the second index only cost each
answer one more index entry to write and its WAL (and, at 10 million answers, a few hundred
megabytes of disk).

Revision ID: 0011
Revises: 0010
Create Date: 2027-02-10
"""

from alembic import op

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.drop_index("ix_answers_respondent_id", "answers")


def downgrade() -> None:
    op.create_index("ix_answers_respondent_id", "answers", ["respondent_id"])
