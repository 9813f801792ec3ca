"""The policy's experience memory is ``memory``: ``policies.replay`` renamed, values kept.

The column always held the experience memory a policy was trained with (``accident`` or
``uniform``), not anything about its replays; the trainer's replay index calls it ``memory``
from version 2 on. In batch mode like the other revisions, but never recreating the table:
SQLite renames the column in place (``ALTER TABLE ... RENAME COLUMN``, SQLite 3.25+), whereas
rebuilding ``policies`` would drop it, and with foreign keys on, dropping a parent table
cascade-deletes every decision, replay and training window that refers to it.

Revision ID: 0007
Revises: 0006
Create Date: 2027-01-08
"""

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def _rename(old: str, new: str) -> None:
    with op.batch_alter_table("policies", recreate="never") as batch:
        batch.alter_column(old, new_column_name=new, existing_type=sa.String(32),
                           existing_nullable=False)


def upgrade() -> None:
    _rename("replay", "memory")


def downgrade() -> None:
    _rename("memory", "replay")
