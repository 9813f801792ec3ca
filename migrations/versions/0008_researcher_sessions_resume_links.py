"""Server-side researcher sessions, failed logins per client address, rotating resume links.

``researcher_sessions`` holds one row per login (the keyed digest of the cookie's random id),
so that logging out, a password reset or ``backend researcher revoke`` ends it;
``login_address_attempts`` counts failed logins per client address beside the per-e-mail
``login_attempts``; ``respondents.resume_nonce`` names the one resume link still valid. The
column is added in batch mode without recreating ``respondents`` (SQLite's ``ALTER TABLE ... ADD
COLUMN`` / ``DROP COLUMN``, 3.35+): rebuilding it with foreign keys on would cascade-delete
every answer.

Revision ID: 0008
Revises: 0007
Create Date: 2027-01-15
"""

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "researcher_sessions",
        sa.Column("id_hash", sa.String(64), primary_key=True),
        sa.Column("researcher_id", sa.Integer(),
                  sa.ForeignKey("researchers.id", ondelete="CASCADE"), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_seen_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("idle_timeout_s", sa.Integer(), nullable=False),
    )
    op.create_index("ix_researcher_sessions_researcher_id", "researcher_sessions",
                    ["researcher_id"])
    op.create_index("ix_researcher_sessions_created_at", "researcher_sessions", ["created_at"])
    op.create_table(
        "login_address_attempts",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("address_hash", sa.String(64), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_login_address_attempts_address_hash", "login_address_attempts",
                    ["address_hash"])
    op.create_index("ix_login_address_attempts_at", "login_address_attempts", ["at"])
    with op.batch_alter_table("respondents", recreate="never") as batch:
        batch.add_column(sa.Column("resume_nonce", sa.String(32), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("respondents", recreate="never") as batch:
        batch.drop_column("resume_nonce")
    op.drop_table("login_address_attempts")
    op.drop_table("researcher_sessions")
