"""Survey: respondents, answers, researchers.

Revision ID: 0001
Revises:
Create Date: 2026-12-12
"""

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "respondents",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("consent_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("locale", sa.String(8), nullable=False),
        sa.Column("participant_id", sa.String(64), nullable=True),
        sa.Column("gender", sa.String(16), nullable=True),
        sa.Column("driving_licence", sa.Boolean(), nullable=True),
        sa.Column("would_own", sa.String(16), nullable=True),
        sa.Column("age_band", sa.String(16), nullable=True),
        sa.Column("country", sa.String(2), nullable=True),
        sa.Column("tier1_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("item_order", sa.JSON(), nullable=False),
        sa.Column("option_orders", sa.JSON(), nullable=False),
        sa.Column("attention_passed", sa.Boolean(), nullable=True),
        sa.Column("completed_at", sa.DateTime(timezone=True), nullable=True),
    )
    op.create_index("ix_respondents_participant_id", "respondents", ["participant_id"])
    op.create_index("ix_respondents_completed_at", "respondents", ["completed_at"])
    op.create_table(
        "answers",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("respondent_id", sa.String(32),
                  sa.ForeignKey("respondents.id", ondelete="CASCADE"), nullable=False),
        sa.Column("scenario_id", sa.String(64), nullable=False),
        sa.Column("option_id", sa.String(64), nullable=False),
        sa.Column("outcome", sa.String(16), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("time_to_answer_ms", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint("respondent_id", "scenario_id", name="uq_answer_respondent_scenario"),
    )
    op.create_index("ix_answers_respondent_id", "answers", ["respondent_id"])
    op.create_index("ix_answers_scenario_id", "answers", ["scenario_id"])
    op.create_table(
        "researchers",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("email", sa.String(254), nullable=False, unique=True),
        sa.Column("password_hash", sa.String(255), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )


def downgrade() -> None:
    op.drop_table("researchers")
    op.drop_index("ix_answers_scenario_id", "answers")
    op.drop_index("ix_answers_respondent_id", "answers")
    op.drop_table("answers")
    op.drop_index("ix_respondents_completed_at", "respondents")
    op.drop_index("ix_respondents_participant_id", "respondents")
    op.drop_table("respondents")
