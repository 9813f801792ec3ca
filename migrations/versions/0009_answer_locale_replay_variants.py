"""The language each answer was given in, and each replay's variants by audience and language.

``answers.locale`` is the survey language at the moment of the answer (a respondent may switch
language mid-survey or resume in another browser; ``respondents.locale`` is only the latest).
Answers stored before this revision have none (NULL): the export writes it empty.
``replays.variants`` maps ``<audience>-<language>`` (``respondent-en``, ``researcher-zh``...) to
a ``.viser`` file under ``DATA_DIR/replays``; an empty map means the one ``file`` serves all.
Columns are added without recreating either table (SQLite ``ADD COLUMN``): rebuilding with
foreign keys on would cascade-delete the rows that refer to them.

Revision ID: 0009
Revises: 0008
Create Date: 2027-01-22
"""

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("answers", recreate="never") as batch:
        batch.add_column(sa.Column("locale", sa.String(8), nullable=True))
    with op.batch_alter_table("replays", recreate="never") as batch:
        batch.add_column(sa.Column("variants", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("replays", recreate="never") as batch:
        batch.drop_column("variants")
    with op.batch_alter_table("answers", recreate="never") as batch:
        batch.drop_column("locale")
