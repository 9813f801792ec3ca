"""Running totals of finished surveys, so the dashboard and the results page never scan every
answer: their cost grows with the number of distinct choices and groups, not with the answers.

A respondent's contribution is added in the transaction that sets their ``completed_at`` (with
their last answer: on PostgreSQL that answer's one statement, ``finished_survey_sql``; on SQLite
``apply``) and stored beside it as ``respondents.answer_pattern``; withdrawing deletes
the respondent and subtracts that stored contribution in one transaction. So the totals are
exact at every commit, with no staleness: what a finished survey adds, one rollback takes back.

Three measures, each kept apart by the attention check's result:

- ``choice``: each dilemma's chosen option and the kind of object it hits (key
  ``scenario=option=kind``), for everyone (group ``''``) and for each tier-1 group stated;
- ``people``: the respondent, for everyone and for each of their groups;
- ``pattern``: their whole set of choices (the key lists them by scenario), for the kappas;
- ``hour``: the UTC hour they finished in (``YYYY-MM-DD HH:00``), for the activity timeline.

Contention: every row exists in ``ROLLUP_SHARDS`` copies and a respondent always writes the
copy their random id picks, so two respondents finishing at once rarely wait on one row; the
rows of one contribution are written in one sorted order, so two that do never deadlock.
Only the sum over shards means anything.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy import Connection, bindparam, delete, func, select, text
from sqlalchemy.dialects import sqlite

from backend.models import Answer, Respondent, RollupCount

ROLLUPS = RollupCount.__table__
RESPONDENTS = Respondent.__table__
ANSWERS = Answer.__table__
ROLLUP_SHARDS = 16
"""Copies of every row: enough that 2 workers x a pool of connections rarely collide
(tests/bench/rollup_contention.py, all choosing alike: 1.95x the finished surveys/s of one
copy)."""
GROUP_COLUMNS = ("gender", "driving_licence", "would_own", "age_band", "country")
EVERYONE = ""
CHOICE, PEOPLE, PATTERN, HOUR = "choice", "people", "pattern", "hour"
HOUR_FORMAT = "%Y-%m-%d %H:00"
HOUR_FORMAT_SQL = "YYYY-MM-DD HH24:00"
"""``HOUR_FORMAT`` for PostgreSQL's ``to_char`` (digits are literal there)."""
FIELD_SEPARATOR, CHOICE_SEPARATOR = "=", ","
"""Catalog ids are ``[a-z0-9-]`` and kinds ``[a-z]``, so neither separator occurs in one."""
KEY_COLUMNS = ("measure", "attention_passed", "group_column", "group_value", "key", "shard")


def group_value(value: object) -> str:
    """A tier-1 answer as a group's name (``True`` -> ``true``)."""
    return str(value).lower()


def hour_of(moment: datetime) -> str:
    """The UTC hour of a time stored with a zone (PostgreSQL) or as UTC without one (SQLite)."""
    aware = moment if moment.tzinfo else moment.replace(tzinfo=UTC)
    return aware.astimezone(UTC).strftime(HOUR_FORMAT)


def shard_of(respondent_id: str) -> int:
    """The shard a respondent always writes: their id is random hex, so shards fill evenly."""
    return int(respondent_id[-4:], 16) % ROLLUP_SHARDS


@dataclass(frozen=True)
class Choice:
    scenario_id: str
    option_id: str
    outcome: str

    @property
    def key(self) -> str:
        return FIELD_SEPARATOR.join((self.scenario_id, self.option_id, self.outcome))

    @classmethod
    def parse(cls, key: str) -> Choice:
        return cls(*key.split(FIELD_SEPARATOR))


@dataclass(frozen=True)
class Contribution:
    """What one finished survey adds to the totals."""

    respondent_id: str
    attention_passed: bool
    groups: Mapping[str, str]
    """tier-1 column -> group value, for the questions this respondent answered."""
    choices: tuple[Choice, ...]
    """Sorted by scenario; the attention check is not among them."""
    hour: str
    """When they finished (``hour_of``)."""

    @property
    def pattern(self) -> str:
        return CHOICE_SEPARATOR.join(c.key for c in self.choices)

    @classmethod
    def of(cls, respondent_id: str, attention_passed: bool | None, profile: Mapping[str, object],
           choices: Iterable[Choice], completed_at: datetime) -> Contribution:
        return cls(respondent_id, bool(attention_passed),
                   {c: group_value(profile[c]) for c in GROUP_COLUMNS
                    if profile.get(c) is not None},
                   tuple(sorted(choices, key=lambda c: c.scenario_id)), hour_of(completed_at))

    @classmethod
    def stored(cls, row) -> Contribution:
        """From a respondent row carrying ``answer_pattern``, ``completed_at`` and the tier-1
        columns."""
        choices = [Choice.parse(k) for k in row.answer_pattern.split(CHOICE_SEPARATOR) if k]
        return cls.of(row.id, row.attention_passed, row._mapping, choices, row.completed_at)

    def rows(self, sign: int) -> list[dict]:
        """The rows to add ``sign`` to, in the one order every writer uses."""
        shard = shard_of(self.respondent_id)
        groups = [(EVERYONE, ""), *sorted(self.groups.items())]
        keys = [(PATTERN, EVERYONE, "", self.pattern), (HOUR, EVERYONE, "", self.hour)]
        for column, value in groups:
            keys.append((PEOPLE, column, value, ""))
            keys.extend((CHOICE, column, value, c.key) for c in self.choices)
        return [{"measure": m, "attention_passed": self.attention_passed, "group_column": col,
                 "group_value": value, "key": key, "shard": shard, "n": sign}
                for m, col, value, key in sorted(keys)]


def _upsert():
    statement = sqlite.insert(ROLLUPS)
    return statement.on_conflict_do_update(index_elements=list(KEY_COLUMNS),
                                           set_={"n": ROLLUPS.c.n + statement.excluded.n})


_UPSERT = _upsert()
"""SQLite: one statement run per row (executemany), built once."""
_UPSERT_ARRAYS = text(f"""
INSERT INTO rollup_counts ({", ".join(KEY_COLUMNS)}, n)
SELECT * FROM unnest(CAST(:measure AS text[]), CAST(:attention_passed AS boolean[]),
                     CAST(:group_column AS text[]), CAST(:group_value AS text[]),
                     CAST(:key AS text[]), CAST(:shard AS smallint[]), CAST(:n AS bigint[]))
ON CONFLICT ({", ".join(KEY_COLUMNS)}) DO UPDATE SET n = rollup_counts.n + excluded.n
""")
"""PostgreSQL: every row in one statement, as one array per column (a fixed shape, so it is
prepared once; one statement per row cost ~2 ms more per finished survey)."""


def apply(conn: Connection, contribution: Contribution, sign: int = 1) -> None:
    """Add (1) or take away (-1) one finished survey, in the caller's transaction."""
    rows = contribution.rows(sign)
    if conn.dialect.name == "postgresql":
        conn.execute(_UPSERT_ARRAYS, {c: [r[c] for r in rows] for c in (*KEY_COLUMNS, "n")})
    else:
        conn.execute(_UPSERT, rows)


def finished_survey_sql(finished: str, choices: str) -> str:
    """PostgreSQL: a CTE (``counted``) adding one finished survey to the totals, inside the
    statement that finishes it, so the answer, the completion and the totals commit as one.
    ``finished`` names a CTE of at most one row (``passed``, ``pattern``, the tier-1 columns),
    ``choices`` one of that survey's choices (``scenario_id``, ``option_id``, ``outcome``); the
    statement's parameters carry ``shard`` and ``now`` (when it finished). Its rows are
    ``Contribution.rows``'s, written in the same order (``COLLATE "C"`` is Python's code-point
    order), so it never deadlocks with ``apply``; tests/backend/test_rollups.py checks them
    against a recount."""
    groups = ", ".join(["('', '')", *(
        f"('{c}', lower(CAST({finished}.{c} AS text)))" for c in GROUP_COLUMNS)])
    key = f"c.scenario_id || '{FIELD_SEPARATOR}' || c.option_id || '{FIELD_SEPARATOR}' || c.outcome"
    return f"""counted_groups AS (
    SELECT g.col, g.value FROM {finished}
    CROSS JOIN LATERAL (VALUES {groups}) AS g(col, value) WHERE g.value IS NOT NULL
), counted AS (
    INSERT INTO rollup_counts ({", ".join(KEY_COLUMNS)}, n)
    SELECT t.measure, (SELECT passed FROM {finished}), t.col, t.value, t.key,
           CAST(%(shard)s AS smallint), 1
    FROM (SELECT '{PATTERN}', '', '', pattern FROM {finished}
          UNION ALL SELECT '{HOUR}', '', '', to_char(CAST(%(now)s AS timestamptz)
                                                     AT TIME ZONE 'UTC', '{HOUR_FORMAT_SQL}')
                    FROM {finished}
          UNION ALL SELECT '{PEOPLE}', col, value, '' FROM counted_groups
          UNION ALL SELECT '{CHOICE}', g.col, g.value, {key}
                    FROM counted_groups AS g, {choices} AS c
                    WHERE EXISTS (SELECT 1 FROM {finished})) AS t(measure, col, value, key)
    ORDER BY t.measure COLLATE "C", t.col COLLATE "C", t.value COLLATE "C", t.key COLLATE "C"
    ON CONFLICT ({", ".join(KEY_COLUMNS)}) DO UPDATE SET n = rollup_counts.n + excluded.n
)"""


def finished_pattern_sql(choices: str) -> str:
    """PostgreSQL: the ``pattern`` of the choices in CTE ``choices`` (``Contribution.pattern``:
    ordered by scenario in code-point order)."""
    key = f"scenario_id || '{FIELD_SEPARATOR}' || option_id || '{FIELD_SEPARATOR}' || outcome"
    return (f"COALESCE((SELECT string_agg({key}, '{CHOICE_SEPARATOR}' ORDER BY scenario_id "
            f"COLLATE \"C\") FROM {choices}), '')")


# -- reading ---------------------------------------------------------------------------------

_SUMS = (select(ROLLUPS.c.group_column, ROLLUPS.c.group_value, ROLLUPS.c.key,
                func.sum(ROLLUPS.c.n))
         .where(ROLLUPS.c.measure == bindparam("measure"),
                ROLLUPS.c.attention_passed.in_(bindparam("attention", expanding=True)))
         .group_by(ROLLUPS.c.group_column, ROLLUPS.c.group_value, ROLLUPS.c.key))
_SUMS_OF_COLUMN = _SUMS.where(ROLLUPS.c.group_column == bindparam("group_column"))
"""One group column's totals only: the database skips the other columns' rows (a few
thousand choice rows per poll), which Python used to receive and drop."""


def _attention(require_attention: bool) -> list[bool]:
    return [True] if require_attention else [True, False]


def sums(conn, measure: str, require_attention: bool, group_column: str | None = EVERYONE
         ) -> dict[tuple[str, str, str], int]:
    """(group column, group value, key) -> total, for one measure; ``group_column=None``: every
    group column. Rows that sum to zero (everyone withdrew) are left out."""
    params = {"measure": measure, "attention": _attention(require_attention)}
    rows = (conn.execute(_SUMS, params) if group_column is None else
            conn.execute(_SUMS_OF_COLUMN, {**params, "group_column": group_column}))
    return {(col, value, key): int(n) for col, value, key, n in rows if n}


def choice_counts(conn, require_attention: bool, group_column: str = EVERYONE
                  ) -> dict[str, dict[Choice, int]]:
    """group value -> choice -> finished respondents who made it."""
    out: dict[str, dict[Choice, int]] = {}
    for (_, value, key), n in sums(conn, CHOICE, require_attention, group_column).items():
        out.setdefault(value, {})[Choice.parse(key)] = n
    return out


def people(conn, require_attention: bool, group_column: str = EVERYONE) -> dict[str, int]:
    """group value -> finished respondents (``''`` for everyone under ``group_column=''``)."""
    return {value: n for (_, value, _), n in
            sums(conn, PEOPLE, require_attention, group_column).items()}


def completions_per_hour(conn) -> dict[str, int]:
    """UTC hour -> surveys finished in it (attention check passed or not)."""
    return {key: n for (_, _, key), n in sums(conn, HOUR, require_attention=False).items()}


def pattern_sums(conn, require_attention: bool) -> dict[str, int]:
    """Each whole set of choices (its key: ``pattern_choices`` splits it) -> the finished
    respondents who gave it. Keys, not parsed choices: a poll reads a few thousand patterns of
    a few dozen distinct choices, and strings hash once."""
    return {key: n for (_, _, key), n in sums(conn, PATTERN, require_attention).items()}


def pattern_choices(key: str) -> list[str]:
    """A pattern key's choices, as ``Choice.key`` strings (``Choice.parse`` reads one)."""
    return [k for k in key.split(CHOICE_SEPARATOR) if k]


# -- recounting ------------------------------------------------------------------------------

_FINISHED = RESPONDENTS.c.completed_at.is_not(None)
_JOINED = ANSWERS.join(RESPONDENTS, RESPONDENTS.c.id == ANSWERS.c.respondent_id)


def _answered(attention_id: str):
    return ANSWERS.c.scenario_id != attention_id


def _joined(keys: list[tuple[str, str]]) -> str:
    """A pattern's choices in scenario order (Python's, not the database's collation)."""
    return CHOICE_SEPARATOR.join(key for _, key in sorted(keys))


def recount(conn: Connection, attention_id: str) -> tuple[Counter, dict[str, str]]:
    """Every total counted again from the stored answers of every finished respondent, the
    truth the running totals must equal: (key columns but the shard -> total, respondent ->
    the pattern they add). Counts in SQL; only the patterns are folded here, one answer at a
    time in respondent order."""
    totals: Counter = Counter()
    attention = func.coalesce(RESPONDENTS.c.attention_passed, False)
    for column in (None, *GROUP_COLUMNS):
        group = [RESPONDENTS.c[column]] if column else []
        present = [RESPONDENTS.c[column].is_not(None)] if column else []
        for passed, *value, n in conn.execute(
                select(attention, *group, func.count()).where(_FINISHED, *present)
                .group_by(attention, *group)):
            totals[(PEOPLE, bool(passed), column or EVERYONE,
                    group_value(value[0]) if column else "", "")] += int(n)
        for passed, *value, sid, option, outcome, n in conn.execute(
                select(attention, *group, ANSWERS.c.scenario_id, ANSWERS.c.option_id,
                       ANSWERS.c.outcome, func.count()).select_from(_JOINED)
                .where(_FINISHED, _answered(attention_id), *present)
                .group_by(attention, *group, ANSWERS.c.scenario_id, ANSWERS.c.option_id,
                          ANSWERS.c.outcome)):
            totals[(CHOICE, bool(passed), column or EVERYONE,
                    group_value(value[0]) if column else "",
                    Choice(sid, option, outcome).key)] += int(n)
    patterns_of = {rid: "" for rid in conn.scalars(select(RESPONDENTS.c.id).where(_FINISHED))}
    finished = {rid: (passed, at) for rid, passed, at in conn.execute(
        select(RESPONDENTS.c.id, attention, RESPONDENTS.c.completed_at).where(_FINISHED))}
    current, keys = None, []
    rows = conn.execute(select(ANSWERS.c.respondent_id, ANSWERS.c.scenario_id,
                               ANSWERS.c.option_id, ANSWERS.c.outcome).select_from(_JOINED)
                        .where(_FINISHED, _answered(attention_id))
                        .order_by(ANSWERS.c.respondent_id)).yield_per(50_000)
    for rid, sid, option, outcome in rows:
        if rid != current:
            if current is not None:
                patterns_of[current] = _joined(keys)
            current, keys = rid, []
        keys.append((sid, FIELD_SEPARATOR.join((sid, option, outcome))))
    if current is not None:
        patterns_of[current] = _joined(keys)
    for rid, pattern in patterns_of.items():
        passed, at = finished[rid]
        totals[(PATTERN, bool(passed), EVERYONE, "", pattern)] += 1
        totals[(HOUR, bool(passed), EVERYONE, "", hour_of(at))] += 1
    return totals, patterns_of


def stored_totals(conn: Connection) -> Counter:
    """The running totals as stored, shards summed, zeros left out (to compare with recount)."""
    columns = [ROLLUPS.c[c] for c in KEY_COLUMNS[:-1]]
    return Counter({tuple(row[:-1]): int(row[-1]) for row in conn.execute(
        select(*columns, func.sum(ROLLUPS.c.n)).group_by(*columns)) if row[-1]})


BATCH_ROWS = 10_000


def rebuild(conn: Connection, attention_id: str) -> int:
    """Replace the totals with a recount from the stored answers, and each finished
    respondent's ``answer_pattern`` with what it now adds (``backend rollups --rebuild``; the
    migration that introduced them). In the caller's transaction. Returns the rows written."""
    totals, patterns_of = recount(conn, attention_id)
    conn.execute(delete(ROLLUPS))
    rows = [dict(zip(KEY_COLUMNS, (*key, 0), strict=True)) | {"n": n}
            for key, n in sorted(totals.items())]
    for start in range(0, len(rows), BATCH_ROWS):
        conn.execute(ROLLUPS.insert(), rows[start:start + BATCH_ROWS])
    update = (RESPONDENTS.update().where(RESPONDENTS.c.id == bindparam("rid"))
              .values(answer_pattern=bindparam("pattern")))
    stored = dict(conn.execute(select(RESPONDENTS.c.id, RESPONDENTS.c.answer_pattern)
                               .where(_FINISHED)).all())
    batch = [{"rid": rid, "pattern": pattern} for rid, pattern in patterns_of.items()
             if stored.get(rid) != pattern]
    for start in range(0, len(batch), BATCH_ROWS):
        conn.execute(update, batch[start:start + BATCH_ROWS])
    return len(rows)
