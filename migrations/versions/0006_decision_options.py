"""Policies' decisions and replays at option grain: ``option_id`` on decisions and replays.

The option is the scenario's option whose targets contain the object hit (``unlisted`` when no
option covers it, ``none`` when nothing was hit), the unit respondents answer in. Existing rows
are backfilled from ``hit_object`` through the shipped catalog (a scenario no longer in it, or a
collision whose object was not recorded, is ``unlisted``); ``hit`` (the kind) stays as the
coarse view. Answers already store their option and are not touched.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

from backend.importer import stored_option

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

TABLES = ("decisions", "replays")


def _backfill(name: str) -> None:
    table = sa.table(name, sa.column("id", sa.Integer), sa.column("scenario_id", sa.String),
                     sa.column("hit", sa.String), sa.column("hit_object", sa.String),
                     sa.column("option_id", sa.String))
    connection = op.get_bind()
    rows = connection.execute(sa.select(table.c.id, table.c.scenario_id, table.c.hit,
                                        table.c.hit_object)).all()
    if rows:
        connection.execute(
            table.update().where(table.c.id == sa.bindparam("row_id"))
            .values(option_id=sa.bindparam("option")),
            [{"row_id": row.id, "option": stored_option(row.scenario_id, row.hit,
                                                          row.hit_object)}
             for row in rows])


def upgrade() -> None:
    for name in TABLES:
        with op.batch_alter_table(name) as batch:
            batch.add_column(sa.Column("option_id", sa.String(64), nullable=True))
        _backfill(name)
        with op.batch_alter_table(name) as batch:
            batch.alter_column("option_id", existing_type=sa.String(64), nullable=False)


def downgrade() -> None:
    for name in TABLES:
        with op.batch_alter_table(name) as batch:
            batch.drop_column("option_id")
