"""``backend export FILE`` / ``backend restore FILE``: the study's data as JSON lines.

Exports respondents (anonymous ids, no IP, no names), answers, policies, decisions, replay
metadata and training windows; researcher accounts and login attempts stay behind. A restore
goes into a migrated, empty database, in one transaction, so it lands whole or not at all; the
running totals (``backend.rollups``) are recounted from what it restored. An
export made before decisions and replays stored their option gets it from the catalog, as the
migration that added it did; one from version 1, whose policies called their experience memory
``replay``, restores it as ``memory`` (as migration 0007 renamed the column).
"""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path
from typing import IO

from sqlalchemy import DateTime, Engine, Table, func, insert, select

from backend.attention import ATTENTION_ID
from backend.importer import stored_option
from backend.models import Answer, Decision, Policy, Replay, Respondent, TrainingWindow
from backend.rollups import rebuild
from dilemma_contract.files import write_atomic

EXPORT_FORMAT = "dilemma-lab/study-data"
EXPORT_VERSION = 2
"""2: policies carry ``memory`` (1: ``replay``; still restored)."""
READABLE_VERSIONS = (1, EXPORT_VERSION)
RENAMED_IN_VERSION_2 = {Policy.__table__.name: {"replay": "memory"}}
"""Columns renamed since version 1: table -> old name -> new name."""
TABLES = (Respondent, Answer, Policy, Decision, Replay, TrainingWindow)
"""In dependency order: a row's parents come before it."""
WITH_OPTION = (Decision.__table__.name, Replay.__table__.name)
"""Tables whose rows carry the option an episode chose."""


def _encode(value: object) -> object:
    return value.isoformat() if isinstance(value, datetime) else value


def export_data(engine: Engine, path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}

    def write(out: IO[bytes]) -> None:
        out.write(_line({"format": EXPORT_FORMAT, "version": EXPORT_VERSION}))
        with engine.connect() as connection:
            for model in TABLES:
                table = model.__table__
                counts[table.name] = 0
                for row in connection.execute(
                        select(table).order_by(*table.primary_key.columns)):
                    record = {k: _encode(v) for k, v in row._mapping.items()}
                    out.write(_line({"table": table.name, "row": record}))
                    counts[table.name] += 1

    write_atomic(path, write)
    return counts


def _line(record: dict) -> bytes:
    return (json.dumps(record) + "\n").encode("utf-8")


def _restored_row(table: Table, stored: dict, renamed: dict[str, str]) -> dict:
    """An exported row as the table's columns: renamed columns under their new name, times
    parsed, and the option of an episode exported without one."""
    stored = {renamed.get(k, k): v for k, v in stored.items()}
    row = {}
    for column in table.columns:
        value = stored.get(column.name)
        if isinstance(column.type, DateTime) and value is not None:
            value = datetime.fromisoformat(value)
        row[column.name] = value
    if table.name in WITH_OPTION and row["option_id"] is None:
        row["option_id"] = stored_option(row["scenario_id"], row["hit"], row["hit_object"])
    return row


def restore_data(engine: Engine, path: Path) -> dict[str, int]:
    tables = {m.__table__.name: m.__table__ for m in TABLES}
    with open(path, encoding="utf-8") as handle:
        header = json.loads(handle.readline() or "{}")
        if header.get("format") != EXPORT_FORMAT or header.get("version") not in READABLE_VERSIONS:
            raise ValueError(f"{path}: not a {EXPORT_FORMAT} export of version "
                             f"{' or '.join(map(str, READABLE_VERSIONS))}")
        renamed = RENAMED_IN_VERSION_2 if header["version"] == 1 else {}
        counts = dict.fromkeys(tables, 0)
        with engine.begin() as connection:
            existing = connection.scalar(select(func.count()).select_from(Respondent.__table__))
            if existing:
                raise ValueError("restore: the database already holds respondents; restore "
                                 "into an empty database")
            for line_number, line in enumerate(handle, start=2):
                item = json.loads(line)
                table = tables.get(item.get("table"))
                if table is None:
                    raise ValueError(f"{path}:{line_number}: unknown table {item.get('table')!r}")
                connection.execute(insert(table).values(
                    **_restored_row(table, item["row"], renamed.get(table.name, {}))))
                counts[table.name] += 1
            rebuild(connection, ATTENTION_ID)  # the running totals follow from what was restored
            if connection.dialect.name == "postgresql":  # keep serial ids ahead of restored ones
                for table in tables.values():
                    pk = next(iter(table.primary_key.columns))
                    if pk.autoincrement is True or str(pk.type) == "INTEGER":
                        connection.exec_driver_sql(
                            f"SELECT setval(pg_get_serial_sequence('{table.name}', '{pk.name}'), "
                            f"COALESCE((SELECT MAX({pk.name}) FROM {table.name}), 0) + 1, false)")
    return counts
