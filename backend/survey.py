"""The questionnaire's rules over the database: start, tier 1, next dilemma, answer, results.

Each respondent's dilemmas (every one of the study's, or ``DILEMMAS_PER_RESPONDENT`` of them
drawn at random), their order and each dilemma's option order are drawn once and stored, so a
reload, a closed tab or a server restart resumes exactly where they were. A dilemma retired from
the catalog after a respondent started (renamed or removed) is skipped: it no longer counts
towards their completion.

Every survey request runs this module on an autocommit connection with Core statements: the
respondent and their answers come back in one query, and nearly every write is a single
statement, committed when it returns. On PostgreSQL an answer and tier 1 are one round trip
each, awaited by the routes (``IN_TURN``, ``TIER1``: raw SQL for psycopg, whose parameters and
rows are plain); no ORM bookkeeping anywhere (the survey's hot path; see
tests/bench/survey_load.py). The answer that settles completion commits it and the running
totals with it: in that one statement on PostgreSQL, in one transaction on SQLite (where the
attention check's answer and its result share one too).
"""

from __future__ import annotations

import json
import random
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime

from sqlalchemy import (
    Connection,
    bindparam,
    delete,
    func,
    insert,
    literal_column,
    select,
    update,
)
from sqlalchemy.exc import IntegrityError

from backend import rollups
from backend.attention import (
    ATTENTION_CORRECT,
    ATTENTION_DESCRIPTION,
    ATTENTION_ID,
    ATTENTION_OPTIONS,
    ATTENTION_TITLE,
    AttentionOption,
)
from backend.db import transaction
from backend.models import Answer, Respondent, utcnow
from dilemma_contract.catalog import Option, Scenario, Text

_random = random.Random(secrets.randbits(128))
"""Draws each respondent's dilemmas and orders: counterbalancing needs uniform draws, not
unpredictable ones (the system's generator's shuffles took 56 µs of a new session under
cProfile); seeded from the system's in each worker process (spawned, so none shares a seed)."""
RESPONDENTS = Respondent.__table__
ANSWERS = Answer.__table__
PAIR_SEPARATOR = "="
LIST_SEPARATOR = ","
"""Catalog ids are ``[a-z0-9-]``, so these never occur inside one."""


class SurveyError(Exception):
    """A request the survey's rules refuse; ``status`` is the HTTP code, message names the field."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class Item:
    """One question of the sequence: a catalog dilemma or the attention check."""

    id: str
    title: Text
    description: Text
    options: tuple[Option | AttentionOption, ...]
    attention_check: bool

    def option(self, option_id: str) -> Option | AttentionOption | None:
        return next((o for o in self.options if o.id == option_id), None)


def survey_items(catalog: dict[str, Scenario]) -> dict[str, Item]:
    items = {s.id: Item(s.id, s.title, s.description, s.options, False)
             for s in catalog.values()}
    items[ATTENTION_ID] = Item(ATTENTION_ID, ATTENTION_TITLE, ATTENTION_DESCRIPTION,
                               ATTENTION_OPTIONS, True)
    return items


@dataclass
class RespondentState:
    """What the survey's rules need of one respondent: their stored orders, progress and
    answers (scenario -> chosen option). A plain value, read fresh on every request."""

    id: str
    locale: str
    item_order: list[str]
    option_orders: dict[str, list[str]]
    tier1_at: datetime | None = None
    completed_at: datetime | None = None
    answers: dict[str, str] = field(default_factory=dict)
    attention_passed: bool | None = None
    profile: dict[str, object] = field(default_factory=dict)
    """Their tier-1 answers (the groups a finished survey is counted in)."""


@dataclass(frozen=True)
class Recorded:
    """The outcome of submitting an answer."""

    scenario_id: str
    option_id: str
    position: int
    duplicate: bool
    next_id: str | None


def _answers_column():
    pairs = ANSWERS.c.scenario_id + literal_column(f"'{PAIR_SEPARATOR}'") + ANSWERS.c.option_id
    return (select(func.aggregate_strings(pairs, LIST_SEPARATOR))
            .where(ANSWERS.c.respondent_id == RESPONDENTS.c.id).scalar_subquery())


# Built once: building and hashing a statement per request cost more than running it.
_BY_ID = RESPONDENTS.c.id == bindparam("respondent_key")
_LOAD = select(RESPONDENTS.c.id, RESPONDENTS.c.locale, RESPONDENTS.c.item_order,
               RESPONDENTS.c.option_orders, RESPONDENTS.c.tier1_at, RESPONDENTS.c.completed_at,
               RESPONDENTS.c.attention_passed,
               *(RESPONDENTS.c[c] for c in rollups.GROUP_COLUMNS),
               _answers_column().label("answers")).where(_BY_ID)
_INSERT_RESPONDENT = insert(RESPONDENTS)
_UPDATE_RESPONDENT = update(RESPONDENTS).where(_BY_ID)
"""Executed with ``respondent_key`` and the columns to set."""
_INSERT_ANSWER = insert(ANSWERS)
_STORED_OPTION = select(ANSWERS.c.option_id).where(
    ANSWERS.c.respondent_id == bindparam("respondent_key"),
    ANSWERS.c.scenario_id == bindparam("scenario_key"))
_COMPLETE = update(RESPONDENTS).where(_BY_ID, RESPONDENTS.c.completed_at.is_(None))
"""Completion happens once: of two requests racing to finish one survey, one counts it."""
_DELETE_RESPONDENT = delete(RESPONDENTS).where(_BY_ID).returning(
    RESPONDENTS.c.id, RESPONDENTS.c.completed_at, RESPONDENTS.c.attention_passed,
    RESPONDENTS.c.answer_pattern, *(RESPONDENTS.c[c] for c in rollups.GROUP_COLUMNS))
_PANEL_ENTRY = select(RESPONDENTS.c.from_panel, RESPONDENTS.c.participant_id).where(_BY_ID)


def _update(conn: Connection, respondent_id: str, **values) -> None:
    conn.execute(_UPDATE_RESPONDENT, {"respondent_key": respondent_id, **values})


def load_respondent(conn: Connection, respondent_id: str,
                    items: Mapping[str, Item] | None = None) -> RespondentState | None:
    """The respondent and all their answers, in one round trip. Given the survey's ``items``,
    the dilemmas retired from the catalog since the respondent started (renamed or removed)
    drop out of their order and answers, so they finish with the dilemmas still asked."""
    row = conn.execute(_LOAD, {"respondent_key": respondent_id}).first()
    return None if row is None else _respondent(conn, tuple(row), items)


def _respondent(conn: Connection, row: tuple, items: Mapping[str, Item] | None
                ) -> RespondentState:
    """A respondent from a row of ``_LOAD``'s columns, in its order (see load_respondent)."""
    (respondent_id, locale, order, option_orders, tier1_at, completed_at, passed,
     *groups, stored) = row
    answers = dict(pair.split(PAIR_SEPARATOR, 1) for pair in stored.split(LIST_SEPARATOR)
                   ) if stored else {}
    respondent = RespondentState(respondent_id, locale, order, option_orders, tier1_at,
                                 completed_at, answers, passed,
                                 dict(zip(rollups.GROUP_COLUMNS, groups, strict=True)))
    if items is not None and not all(i in items for i in respondent.item_order):
        _skip_retired(conn, respondent, items)
    return respondent


def _skip_retired(conn: Connection, respondent: RespondentState,
                  items: Mapping[str, Item]) -> None:
    """Leave out the items no longer asked; a respondent whose only unanswered items were
    retired has finished, and is marked so (once: the mark is stored)."""
    respondent.item_order = [i for i in respondent.item_order if i in items]
    respondent.answers = {i: o for i, o in respondent.answers.items() if i in items}
    if respondent.completed_at is None and respondent.tier1_at is not None and \
            next_item_id(respondent) is None:
        marks = {"completed_at": utcnow()}
        with transaction(conn) as tx:
            _complete(tx, respondent, items, marks)
        respondent.completed_at = marks["completed_at"]


def drawn_items(items: Mapping[str, Item], dilemmas: int = 0) -> list[str]:
    """A respondent's items in the order they are asked: ``dilemmas`` of the study's dilemmas
    drawn at random (0, or at least as many as there are: every one) and the attention check,
    shuffled together."""
    checks = [i for i, item in items.items() if item.attention_check]
    pool = [i for i, item in items.items() if not item.attention_check]
    if not pool:
        raise SurveyError(503, "survey: this study has no dilemmas to ask yet (STUDY_ITEMS="
                               "generated needs a publication with generated scenarios: "
                               "`trainer publish --generated DIR`, then `backend import`)")
    chosen = _random.sample(pool, dilemmas) if 0 < dilemmas < len(pool) else pool
    order = [*chosen, *checks]
    _random.shuffle(order)
    return order


def drawn_respondent(items: Mapping[str, Item], locale: str, dilemmas: int = 0
                     ) -> RespondentState:
    """A new respondent (not stored yet) with their items (``drawn_items``) and each item's
    option order drawn."""
    order = drawn_items(items, dilemmas)
    option_orders = {}
    for item_id in order:
        ids = [o.id for o in items[item_id].options]
        _random.shuffle(ids)
        option_orders[item_id] = ids
    return RespondentState(secrets.token_hex(16), locale, order, option_orders)


def start(conn: Connection, items: dict[str, Item], locale: str,
          participant_id: str | None, from_panel: bool = False,
          dilemmas: int = 0) -> RespondentState:
    """A new respondent (``drawn_respondent``), stored."""
    respondent = drawn_respondent(items, locale, dilemmas)
    now = utcnow()
    conn.execute(_INSERT_RESPONDENT, {
        "id": respondent.id, "created_at": now, "consent_at": now, "locale": locale,
        "participant_id": participant_id, "from_panel": from_panel,
        "item_order": respondent.item_order, "option_orders": respondent.option_orders})
    return respondent


START = """
WITH recent AS (
    SELECT count(*) AS n FROM (
        SELECT 1 FROM session_starts
        WHERE address_hash = CAST(%(digest)s AS text) AND at >= %(since)s LIMIT %(limit)s) AS w
), allowed AS (
    INSERT INTO session_starts (address_hash, at)
    SELECT CAST(%(digest)s AS text), %(now)s FROM recent WHERE recent.n < %(limit)s
    RETURNING 1
)
INSERT INTO respondents (id, created_at, consent_at, locale, participant_id, from_panel,
                         item_order, option_orders)
SELECT %(id)s, %(now)s, %(now)s, %(locale)s, %(participant_id)s, %(from_panel)s,
       CAST(%(item_order)s AS json), CAST(%(option_orders)s AS json)
FROM allowed
RETURNING id
"""
"""A new session in one round trip (PostgreSQL): the address's start recorded and the
respondent stored only while the address is under its limit (``backend.ratelimit``'s sliding
window, the same rule as ``SlidingWindowLimit.allow``); no row when it is over."""


def start_params(respondent: RespondentState, participant_id: str | None, from_panel: bool,
                 window: Mapping[str, object]) -> dict:
    """``START``'s parameters: the drawn respondent and the limit's ``window`` parameters
    (``SlidingWindowLimit.window_params``)."""
    return {**window, "id": respondent.id, "locale": respondent.locale,
            "participant_id": participant_id, "from_panel": from_panel,
            "item_order": json.dumps(respondent.item_order),
            "option_orders": json.dumps(respondent.option_orders)}


def finished(respondent: RespondentState) -> bool:
    """Every answer is stored: each dilemma drawn for them and the attention check. Only then may a
    respondent see what the policies did or what others chose (earlier it would prime them),
    and from then on their answers are locked."""
    return respondent.completed_at is not None


def stage(respondent: RespondentState) -> str:
    if finished(respondent):
        return "done"
    if respondent.tier1_at is None:
        return "tier1"
    return "dilemmas"


def next_item_id(respondent: RespondentState) -> str | None:
    return next((i for i in respondent.item_order if i not in respondent.answers), None)


def set_locale(conn: Connection, respondent: RespondentState, locale: str) -> None:
    _update(conn, respondent.id, locale=locale)
    respondent.locale = locale


def set_tier1(conn: Connection, respondent: RespondentState, values: dict) -> None:
    if finished(respondent):
        raise SurveyError(409, "tier1: the survey is complete and its answers are locked")
    respondent.tier1_at = utcnow()
    _update(conn, respondent.id, **values, tier1_at=respondent.tier1_at)


def record_answer(conn: Connection, respondent: RespondentState, items: dict[str, Item],
                  scenario_id: str, option_id: str, time_ms: int) -> Recorded:
    """Store an answer once. The same answer again returns the stored one (duplicate=True)."""
    item = items.get(scenario_id)
    if item is None or scenario_id not in respondent.item_order:  # well formed, but not asked
        raise SurveyError(409, f"scenario_id: {scenario_id!r} is not a dilemma of this survey")
    option = item.option(option_id)
    if option is None:
        raise SurveyError(409, f"option_id: {option_id!r} is not an option of {scenario_id!r}")
    position = respondent.item_order.index(scenario_id)
    if scenario_id in respondent.answers:
        return _resubmitted(respondent, scenario_id, option_id, position)
    if respondent.tier1_at is None:
        raise SurveyError(409, "tier1: answer the questions about yourself first")
    current = next_item_id(respondent)
    if current != scenario_id:
        raise SurveyError(409, f"scenario_id: {scenario_id!r} is not the current dilemma "
                               f"(expected {current!r})")
    answer = {"respondent_id": respondent.id, "scenario_id": scenario_id,
              "option_id": option_id, "outcome": option.outcome, "position": position,
              "time_to_answer_ms": time_ms, "locale": respondent.locale,
              "created_at": utcnow()}
    marks = _marks_after(respondent, scenario_id, option_id)
    try:
        if marks:  # the answer and what it settles about the respondent commit together
            with transaction(conn) as tx:
                tx.execute(_INSERT_ANSWER, answer)
                if "completed_at" in marks:
                    _complete(tx, respondent, items, marks, {scenario_id: option_id})
                else:
                    _update(tx, respondent.id, **marks)
        else:
            conn.execute(_INSERT_ANSWER, answer)
    except IntegrityError:  # the same answer arrived twice at once: keep the first
        conn.rollback()
        stored = conn.scalar(_STORED_OPTION, {"respondent_key": respondent.id,
                                              "scenario_key": scenario_id})
        if stored is None:  # no duplicate: the respondent was withdrawn meanwhile
            raise SurveyError(401, "session: this survey session no longer exists") from None
        respondent.answers[scenario_id] = stored
        return _resubmitted(respondent, scenario_id, option_id, position)
    respondent.answers[scenario_id] = option_id
    respondent.completed_at = marks.get("completed_at", respondent.completed_at)
    return Recorded(scenario_id, option_id, position, False, next_item_id(respondent))


_GROUPS = ", ".join(rollups.GROUP_COLUMNS)
IN_TURN = """
WITH r AS (
    SELECT id, locale, item_order, attention_passed, """ + _GROUPS + """ FROM respondents
    WHERE id = %(respondent_key)s AND tier1_at IS NOT NULL AND completed_at IS NULL
), n AS (
    SELECT count(*) AS answered FROM answers WHERE respondent_id = %(respondent_key)s
), stored AS (
    INSERT INTO answers (respondent_id, scenario_id, option_id, outcome, position,
                         time_to_answer_ms, locale, created_at)
    SELECT r.id, CAST(%(scenario_id)s AS text), %(option_id)s, %(outcome)s, n.answered, %(time_ms)s,
           r.locale, %(now)s
    FROM r, n
    WHERE (r.item_order ->> CAST(n.answered AS integer)) = CAST(%(scenario_id)s AS text)
    ON CONFLICT DO NOTHING
    RETURNING position
), choices AS (
    SELECT scenario_id, option_id, outcome FROM answers
    WHERE respondent_id = %(respondent_key)s AND scenario_id <> '""" + ATTENTION_ID + """'
    UNION ALL
    SELECT CAST(%(scenario_id)s AS text), CAST(%(option_id)s AS text), CAST(%(outcome)s AS text)
    WHERE CAST(%(scenario_id)s AS text) <> '""" + ATTENTION_ID + """'
), finished AS (
    SELECT COALESCE(CAST(%(attention_passed)s AS boolean), r.attention_passed, false) AS passed,
           """ + rollups.finished_pattern_sql("choices") + """ AS pattern, """ + ", ".join(
    f"r.{c}" for c in rollups.GROUP_COLUMNS) + """
    FROM r, n, stored WHERE n.answered + 1 = json_array_length(r.item_order)
), marked AS (
    UPDATE respondents
    SET attention_passed = COALESCE(CAST(%(attention_passed)s AS boolean), attention_passed),
        completed_at = CASE WHEN EXISTS (SELECT 1 FROM finished) THEN %(now)s END,
        answer_pattern = (SELECT pattern FROM finished)
    WHERE id = %(respondent_key)s AND EXISTS (SELECT 1 FROM stored)
      AND (CAST(%(attention_passed)s AS boolean) IS NOT NULL OR EXISTS (SELECT 1 FROM finished))
    RETURNING completed_at
), """ + rollups.finished_survey_sql("finished", "choices") + """
SELECT stored.position, (SELECT completed_at FROM marked), respondents.id, locale, item_order,
       option_orders, tier1_at, completed_at, attention_passed, """ + _GROUPS + """,
       CASE WHEN stored.position IS NULL THEN (
           SELECT string_agg(scenario_id || '""" + PAIR_SEPARATOR + """' || option_id,
                             '""" + LIST_SEPARATOR + """')
           FROM answers WHERE respondent_id = %(respondent_key)s) END AS answers
FROM respondents LEFT JOIN stored ON true
WHERE respondents.id = %(respondent_key)s
"""
"""An answer in turn, or else the respondent, in one round trip (PostgreSQL). The answer is
stored only if the respondent exists, gave tier 1, has not finished, and ``scenario_id`` is the
item after the ones answered; an attention check's answer sets its result in the same
statement, and the last answer the completion, its ``answer_pattern`` and its running totals
(``rollups.finished_survey_sql``): all of it commits together, or none of it. When nothing was
stored the row carries the respondent as ``_LOAD`` reads them (the statement's snapshot: from
before it), so the rules can decide without another query."""


IN_TURN_BATCH = """
WITH given AS (
    SELECT * FROM unnest(CAST(%(respondent_keys)s AS text[]), CAST(%(scenario_ids)s AS text[]),
                         CAST(%(option_ids)s AS text[]), CAST(%(outcomes)s AS text[]),
                         CAST(%(times_ms)s AS integer[]), CAST(%(attention)s AS boolean[]))
        AS g(respondent_key, scenario_id, option_id, outcome, time_ms, attention_passed)
), r AS (
    SELECT g.*, respondents.locale, item_order, option_orders, tier1_at,
           (SELECT count(*) FROM answers WHERE respondent_id = g.respondent_key) AS answered
    FROM given AS g JOIN respondents ON respondents.id = g.respondent_key
    WHERE tier1_at IS NOT NULL AND completed_at IS NULL
), stored AS (
    INSERT INTO answers (respondent_id, scenario_id, option_id, outcome, position,
                         time_to_answer_ms, locale, created_at)
    SELECT respondent_key, scenario_id, option_id, outcome, answered, time_ms, locale, %(now)s
    FROM r
    WHERE (item_order ->> CAST(answered AS integer)) = scenario_id
      AND answered + 1 < json_array_length(item_order)
    ON CONFLICT DO NOTHING
    RETURNING respondent_id, position
), marked AS (
    UPDATE respondents SET attention_passed = r.attention_passed
    FROM r JOIN stored ON stored.respondent_id = r.respondent_key
    WHERE respondents.id = r.respondent_key AND r.attention_passed IS NOT NULL
)
SELECT stored.position, CAST(NULL AS timestamptz), r.respondent_key, r.locale, r.item_order,
       r.option_orders, r.tier1_at
FROM stored JOIN r ON r.respondent_key = stored.respondent_id
"""
"""Many respondents' answers in turn in one round trip and one commit (PostgreSQL;
``backend.answer_batches`` gathers them, one answer per respondent). It stores what ``IN_TURN``
would store but the last answer, which completes the survey: an answer to the respondent's
current item, and an attention check's with its result. Each stored answer comes back as the first
seven columns of ``IN_TURN``'s row (``in_turn_outcome`` reads it); an answer that does not
come back was not stored, and ``IN_TURN`` then decides it alone (the last answer, which
completes the survey, among them)."""


def in_turn_batch_params(answers: list[Mapping[str, object]]) -> dict:
    """``IN_TURN_BATCH``'s parameters for ``in_turn_params`` of different respondents."""
    return {"respondent_keys": [a["respondent_key"] for a in answers],
            "scenario_ids": [a["scenario_id"] for a in answers],
            "option_ids": [a["option_id"] for a in answers],
            "outcomes": [a["outcome"] for a in answers],
            "times_ms": [a["time_ms"] for a in answers],
            "attention": [a["attention_passed"] for a in answers], "now": utcnow()}


_LOADED_COLUMNS = ("id, locale, item_order, option_orders, tier1_at, completed_at, "
                   "attention_passed, " + ", ".join(rollups.GROUP_COLUMNS))
_ANSWERS_OF = ("(SELECT string_agg(scenario_id || '" + PAIR_SEPARATOR + "' || option_id, '"
               + LIST_SEPARATOR + "') FROM answers WHERE respondent_id = %(respondent_key)s)")
TIER1 = ("UPDATE respondents SET "
         + ", ".join(f"{c} = %({c})s" for c in rollups.GROUP_COLUMNS)
         + ", tier1_at = %(now)s WHERE id = %(respondent_key)s AND completed_at IS NULL "
         + "RETURNING " + _LOADED_COLUMNS + ", " + _ANSWERS_OF + " AS answers")
"""Tier 1 stored and the respondent returned, in one round trip (PostgreSQL); no row for a
respondent who does not exist or has finished (``set_tier1`` then says which)."""


def tier1_params(respondent_id: str, values: Mapping[str, object]) -> dict:
    return {"respondent_key": respondent_id, "now": utcnow(),
            **{c: values.get(c) for c in rollups.GROUP_COLUMNS}}


def tier1_outcome(conn: Connection, row: tuple, items: Mapping[str, Item]) -> RespondentState:
    """The respondent ``TIER1`` returned (``conn`` for the rare follow-up: retired items)."""
    return _respondent(conn, row, items)


@dataclass(frozen=True)
class InTurn:
    """What ``IN_TURN`` did: stored the answer (``recorded``), or stored nothing and
    loaded the respondent (None if there is none) for ``record_answer`` to decide."""

    recorded: Recorded | None
    respondent: RespondentState | None


def in_turn_params(respondent_id: str, items: Mapping[str, Item], scenario_id: str,
                   option_id: str, time_ms: int) -> dict | None:
    """``IN_TURN``'s parameters for this answer; None for an option of no item of the study
    (``record_answer`` refuses it, naming the field)."""
    item = items.get(scenario_id)
    option = item.option(option_id) if item is not None else None
    if option is None:
        return None
    return {"respondent_key": respondent_id, "scenario_id": scenario_id,
            "option_id": option_id, "outcome": option.outcome, "time_ms": time_ms,
            "now": utcnow(), "shard": rollups.shard_of(respondent_id),
            "attention_passed": option_id == ATTENTION_CORRECT if item.attention_check else None}


def in_turn_outcome(conn: Connection, row: tuple | None, items: Mapping[str, Item],
                    scenario_id: str, option_id: str) -> InTurn:
    """What ``IN_TURN``'s row says: the answer stored, or the respondent to decide it with.

    The survey's hot path: most answers are the current dilemma's and not the last, so one
    statement checks the turn and stores the answer (no load first); any other answer costs
    the same single round trip, which brings the respondent back instead, and
    ``record_answer`` decides it exactly as for every answer before (its checks are the
    rules). The statement is awaited on psycopg's own connection (backend.async_statements);
    ``conn`` serves the rare follow-up (a respondent whose remaining dilemmas were retired)."""
    if row is None:
        return InTurn(None, None)
    position, completed_at, respondent_id, locale, order, option_orders, tier1_at = row[:7]
    if position is None:
        return InTurn(None, _respondent(conn, row[2:], items))
    answered = dict.fromkeys(order[:position + 1], "")  # which, not what: the next is known
    respondent = RespondentState(respondent_id, locale, order, option_orders, tier1_at,
                                 completed_at, answered)
    next_id = next((i for i in order[position + 1:] if i in items), None)
    if next_id is None and completed_at is None:  # only retired dilemmas were left: loading
        respondent = load_respondent(conn, respondent_id, items)  # settles the completion
    return InTurn(Recorded(scenario_id, option_id, position, False, next_id), respondent)


def _complete(conn: Connection, respondent: RespondentState, items: Mapping[str, Item],
              marks: dict, new_answers: Mapping[str, str] | None = None) -> None:
    """Mark the survey finished and add it to the running totals, in the caller's transaction;
    ``marks`` carry ``completed_at`` (and the attention result if this answer settled it)."""
    answers = {**respondent.answers, **(new_answers or {})}
    passed = marks.get("attention_passed", respondent.attention_passed)
    chosen = [rollups.Choice(sid, oid, option.outcome) for sid, oid in answers.items()
              if sid in items and not items[sid].attention_check
              and (option := items[sid].option(oid)) is not None]
    contribution = rollups.Contribution.of(respondent.id, passed, respondent.profile, chosen,
                                           marks["completed_at"])
    done = conn.execute(_COMPLETE, {"respondent_key": respondent.id, **marks,
                                    "answer_pattern": contribution.pattern})
    if done.rowcount == 1:
        rollups.apply(conn, contribution)


def _marks_after(respondent: RespondentState, scenario_id: str, option_id: str) -> dict:
    """The respondent's columns that answering ``scenario_id`` with ``option_id`` sets: the
    attention check's result, and the completion time with the last answer."""
    answers = {**respondent.answers, scenario_id: option_id}
    marks: dict = {}
    if scenario_id == ATTENTION_ID:
        marks["attention_passed"] = option_id == ATTENTION_CORRECT
    if all(item_id in answers for item_id in respondent.item_order):
        marks["completed_at"] = utcnow()
    return marks


def _resubmitted(respondent: RespondentState, scenario_id: str, option_id: str,
                 position: int) -> Recorded:
    stored = respondent.answers[scenario_id]
    if stored != option_id and finished(respondent):
        raise SurveyError(409, f"option_id: the survey is complete and its answers are locked; "
                               f"{scenario_id!r} stays answered with {stored!r}")
    if stored != option_id:
        raise SurveyError(409, f"option_id: {scenario_id!r} was already answered with "
                               f"{stored!r}; an answer cannot be changed")
    return Recorded(scenario_id, option_id, position, True, next_item_id(respondent))


def came_from_panel(conn: Connection, respondent: RespondentState) -> bool:
    """Whether the respondent's entry URL carried a recruiting panel's id (``?pid=``, kept or
    not): only they are sent back to the panel, with its completion code."""
    row = conn.execute(_PANEL_ENTRY, {"respondent_key": respondent.id}).one_or_none()
    return row is not None and (bool(row.from_panel) or row.participant_id is not None)


def withdraw(conn: Connection, respondent: RespondentState) -> int:
    """Delete the respondent; the database's ON DELETE CASCADE takes every answer they gave
    in the same statement, and a finished survey leaves the running totals in the same
    transaction (the row deleted says what it had added; a survey finishing at that moment is
    waited for). Returns how many answers went."""
    with transaction(conn) as tx:
        row = tx.execute(_DELETE_RESPONDENT, {"respondent_key": respondent.id}).first()
        if row is not None and row.completed_at is not None and row.answer_pattern is not None:
            rollups.apply(tx, rollups.Contribution.stored(row), sign=-1)
    return len(respondent.answers)


def option_counts(conn: Connection) -> dict[str, dict[str, int]]:
    """Everyone's choices so far, by whoever finished the survey (attention check passed or
    not), from the running totals: scenario -> option -> count."""
    counts: dict[str, dict[str, int]] = {}
    for choice, n in rollups.choice_counts(conn, require_attention=False).get(
            rollups.EVERYONE, {}).items():
        counts.setdefault(choice.scenario_id, {})[choice.option_id] = n
    return counts
