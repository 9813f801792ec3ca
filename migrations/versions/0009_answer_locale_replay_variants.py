"""The language each answer was given in, each replay's variants by audience and language, and
whether a respondent came from a recruiting panel.

``answers.locale`` is the survey language at the moment of the answer (a respondent may switch
language mid-survey or resume in another browser; ``respondents.locale`` is only the latest).
Answers stored before this revision have none (NULL): the export writes it empty.
``replays.variants`` maps ``<audience>-<language>`` (``respondent-en``, ``researcher-zh``...) to
a ``.viser`` file under ``DATA_DIR/replays``; an empty map means the one ``file`` serves all.
``respondents.from_panel`` is true when the entry URL carried a panel id, even where
``KEEP_PANEL_IDS=false`` drops the id itself: the results page still owes that respondent the
panel's return link (NULL before this revision: the stored id, if any, says it).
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
    with op.batch_alter_table("respondents", recreate="never") as batch:
        batch.add_column(sa.Column("from_panel", sa.Boolean(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("respondents", recreate="never") as batch:
        batch.drop_column("from_panel")
    with op.batch_alter_table("replays", recreate="never") as batch:
        batch.drop_column("variants")
    with op.batch_alter_table("answers", recreate="never") as batch:
        batch.drop_column("locale")
