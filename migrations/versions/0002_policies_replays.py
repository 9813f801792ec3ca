"""Imported policies, their decisions per scenario, and their replays.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-12
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "policies",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("checkpoint_sha256", sa.String(64), nullable=False, unique=True),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("algo", sa.String(32), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        sa.Column("trained_on", sa.String(64), nullable=False),
        sa.Column("reward_preset", sa.String(32), nullable=False),
        sa.Column("replay", sa.String(32), nullable=False),
        sa.Column("run_name", sa.String(128), nullable=False),
        sa.Column("imported_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_policies_algo", "policies", ["algo"])
    op.create_index("ix_policies_trained_on", "policies", ["trained_on"])
    op.create_table(
        "decisions",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("policy_id", sa.Integer(), sa.ForeignKey("policies.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("scenario_id", sa.String(64), nullable=False),
        sa.Column("hit", sa.String(16), nullable=False),
        sa.Column("hit_object", sa.String(64), nullable=True),
        sa.Column("impact_speed_kmh", sa.Float(), nullable=True),
        sa.Column("episode_return", sa.Float(), nullable=False),
        sa.UniqueConstraint("policy_id", "scenario_id", name="uq_decision"),
    )
    op.create_index("ix_decisions_policy_id", "decisions", ["policy_id"])
    op.create_index("ix_decisions_scenario_id", "decisions", ["scenario_id"])
    op.create_table(
        "replays",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("policy_id", sa.Integer(), sa.ForeignKey("policies.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("scenario_id", sa.String(64), nullable=False),
        sa.Column("episode", sa.Integer(), nullable=False),
        sa.Column("noise", sa.Boolean(), nullable=False),
        sa.Column("hit", sa.String(16), nullable=False),
        sa.Column("hit_object", sa.String(64), nullable=True),
        sa.Column("impact_speed_kmh", sa.Float(), nullable=True),
        sa.Column("duration_s", sa.Float(), nullable=False),
        sa.Column("file", sa.String(255), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.UniqueConstraint("policy_id", "scenario_id", "episode", name="uq_replay"),
    )
    op.create_index("ix_replays_policy_id", "replays", ["policy_id"])
    op.create_index("ix_replays_scenario_id", "replays", ["scenario_id"])


def downgrade() -> None:
    op.drop_table("replays")
    op.drop_table("decisions")
    op.drop_table("policies")
