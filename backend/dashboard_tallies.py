"""Where the dashboard's counts come from: the running totals of finished surveys
(``backend.rollups``, cost independent of the number of answers) whenever the exclusions allow,
otherwise a scan of every answer in SQL.

The totals count finished surveys, split by the attention check's result, so they serve the
default view (finished surveys, attention passed or not) exactly. Two exclusions need every
answer: a minimum time to answer (a property of each answer, not of the survey) and counting
unfinished surveys; under either the report says it was counted by scanning (``source``).
Both sources give the same numbers where both apply (tests/backend/test_rollups.py).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from sqlalchemy import and_, case, distinct, func, literal_column, select
from sqlalchemy.orm import Session

from backend import rollups
from backend.attention import ATTENTION_ID
from backend.dashboard_schemas import Exclusions, Grain, Source
from backend.models import Answer, Respondent
from backend.survey import LIST_SEPARATOR, PAIR_SEPARATOR
from dilemma_contract.catalog import Scenario
from dilemma_contract.vocabulary import OUTCOMES

OPTION: Grain = "option"
MAX_PATTERN_CODE = 2**62
"""The largest mixed-radix code of a pattern the scan sums in SQL (a signed 64-bit integer);
a study with more dilemmas joins each respondent's choices into a string instead."""
ChoiceCounts = dict[str, dict[str, int]]
"""scenario -> option (or kind) -> answers."""
Pattern = tuple[str | None, ...]
"""A respondent's choices, one per scenario in a fixed order; None: not answered (a dilemma not
drawn for them, or a choice the scenario no longer offers)."""


def choices(scenario: Scenario, grain: Grain) -> tuple[str, ...]:
    """What a respondent can answer in ``scenario`` at ``grain``."""
    return tuple(o.id for o in scenario.options) if grain == OPTION else OUTCOMES


class Tallies(Protocol):
    source: Source

    def choice_counts(self) -> tuple[ChoiceCounts, ChoiceCounts]:
        """By option, and by kind of object hit."""

    def respondents(self) -> int: ...

    def patterns(self, scenarios: dict[str, Scenario], grain: Grain,
                 complete: bool = True) -> dict[Pattern, int]:
        """Each pattern of choices (one per scenario of ``scenarios``, in its order, at
        ``grain``) -> respondents; ``complete``: only those with every scenario answered."""

    def group_counts(self, column: str, grain: Grain) -> dict[str, ChoiceCounts]:
        """tier-1 group -> scenario -> choice -> answers."""

    def group_respondents(self, column: str) -> dict[str, int]: ...


def tallies_for(session: Session, ex: Exclusions) -> Tallies:
    if ex.require_complete and ex.min_answer_ms == 0:
        return RollupTallies(session, ex)
    return ScanTallies(session, ex)


class RollupTallies:
    """From the running totals: a few thousand rows, however many answers there are."""

    source: Source = "rollups"

    def __init__(self, session: Session, ex: Exclusions) -> None:
        self.session, self.attention = session, ex.require_attention

    def _counts(self, column: str) -> dict[str, tuple[ChoiceCounts, ChoiceCounts]]:
        out: dict[str, tuple[ChoiceCounts, ChoiceCounts]] = {}
        for group, counts in rollups.choice_counts(self.session, self.attention,
                                                   column).items():
            by_option, by_kind = out.setdefault(group, ({}, {}))
            for choice, n in counts.items():
                by_option.setdefault(choice.scenario_id, {})[choice.option_id] = n
                kinds = by_kind.setdefault(choice.scenario_id, {})
                kinds[choice.outcome] = kinds.get(choice.outcome, 0) + n
        return out

    def choice_counts(self) -> tuple[ChoiceCounts, ChoiceCounts]:
        return self._counts(rollups.EVERYONE).get("", ({}, {}))

    def respondents(self) -> int:
        return rollups.people(self.session, self.attention).get("", 0)

    def patterns(self, scenarios: dict[str, Scenario], grain: Grain,
                 complete: bool = True) -> dict[Pattern, int]:
        column = {sid: i for i, sid in enumerate(scenarios)}
        allowed = [set(choices(s, grain)) for s in scenarios.values()]
        placed: dict[str, tuple[int, str] | None] = {}

        def place(choice_key: str) -> tuple[int, str] | None:
            """Where a choice goes in the pattern and what it says; None: nowhere (a
            scenario not reported, or a choice it no longer offers)."""
            choice = rollups.Choice.parse(choice_key)
            i = column.get(choice.scenario_id)
            value = choice.option_id if grain == OPTION else choice.outcome
            return None if i is None or value not in allowed[i] else (i, value)

        out: dict[Pattern, int] = {}
        for pattern, n in rollups.pattern_sums(self.session, self.attention).items():
            picked: list[str | None] = [None] * len(column)
            for choice_key in rollups.pattern_choices(pattern):
                if choice_key not in placed:
                    placed[choice_key] = place(choice_key)
                if (spot := placed[choice_key]) is not None:
                    picked[spot[0]] = spot[1]
            key = tuple(picked)
            if (None not in key) if complete else any(p is not None for p in key):
                out[key] = out.get(key, 0) + n
        return out

    def group_counts(self, column: str, grain: Grain) -> dict[str, ChoiceCounts]:
        return {group: counts[0] if grain == OPTION else counts[1]
                for group, counts in self._counts(column).items()}

    def group_respondents(self, column: str) -> dict[str, int]:
        return rollups.people(self.session, self.attention, column)


class ScanTallies:
    """From every stored answer, aggregated in SQL (no row per answer reaches Python)."""

    source: Source = "scan"

    def __init__(self, session: Session, ex: Exclusions) -> None:
        self.session, self.ex = session, ex

    def _filter(self) -> list:
        return [Answer.respondent_id.in_(eligible_respondents(self.ex)),
                Answer.scenario_id != ATTENTION_ID,
                Answer.time_to_answer_ms >= self.ex.min_answer_ms]

    def choice_counts(self) -> tuple[ChoiceCounts, ChoiceCounts]:
        by_option: ChoiceCounts = {}
        by_kind: ChoiceCounts = {}
        for sid, option, outcome, count in self.session.execute(
                select(Answer.scenario_id, Answer.option_id, Answer.outcome, func.count())
                .where(*self._filter())
                .group_by(Answer.scenario_id, Answer.option_id, Answer.outcome)):
            by_option.setdefault(sid, {})[option] = int(count)
            kinds = by_kind.setdefault(sid, {})
            kinds[outcome] = kinds.get(outcome, 0) + int(count)
        return by_option, by_kind

    def respondents(self) -> int:
        return self.session.scalar(select(func.count()).select_from(
            eligible_respondents(self.ex).subquery()))

    def patterns(self, scenarios: dict[str, Scenario], grain: Grain,
                 complete: bool = True) -> dict[Pattern, int]:
        """Each respondent's answers fold into one mixed-radix integer in SQL (a digit per
        scenario: 1 + the choice's place in ``choices``, 0 for a scenario not answered or a
        choice the catalog no longer offers), then the integers are counted."""
        scenario_ids = list(scenarios)
        categories = [choices(s, grain) for s in scenarios.values()]
        if math.prod(len(c) + 1 for c in categories) > MAX_PATTERN_CODE:
            return self._joined_patterns(scenarios, grain, complete)
        weights = np.cumprod([1] + [len(c) + 1 for c in categories[:-1]]).tolist()
        column = _choice_column(grain)
        code = case({s: case({c: weight * (digit + 1) for digit, c in enumerate(cats)},
                             value=column, else_=0)
                     for s, cats, weight in zip(scenario_ids, categories, weights, strict=True)},
                    value=Answer.scenario_id, else_=0)
        per_respondent = (select(func.sum(code).label("pattern"),
                                 func.count().label("answered"))
                          .where(*self._filter(), Answer.scenario_id.in_(scenario_ids))
                          .group_by(Answer.respondent_id).subquery())
        query = select(per_respondent.c.pattern, func.count()).group_by(per_respondent.c.pattern)
        if complete:
            query = query.where(per_respondent.c.answered == len(scenario_ids))
        decoded = {}
        for pattern, count in self.session.execute(query):
            value, digits = int(pattern), []
            for cats in categories:
                value, digit = divmod(value, len(cats) + 1)
                digits.append(digit)
            picked = tuple(cats[d - 1] if d else None
                           for cats, d in zip(categories, digits, strict=True))
            if (None not in picked) if complete else any(p is not None for p in picked):
                decoded[picked] = decoded.get(picked, 0) + int(count)
        return decoded

    def _joined_patterns(self, scenarios: dict[str, Scenario], grain: Grain,
                         complete: bool) -> dict[Pattern, int]:
        """``patterns`` for a study too large for one integer code (many generated dilemmas):
        each respondent's choices joined into one string in SQL, the strings counted."""
        allowed = [set(choices(s, grain)) for s in scenarios.values()]
        pairs = Answer.scenario_id + literal_column(f"'{PAIR_SEPARATOR}'") + _choice_column(grain)
        per_respondent = (select(func.aggregate_strings(pairs, LIST_SEPARATOR).label("pattern"))
                          .where(*self._filter(), Answer.scenario_id.in_(list(scenarios)))
                          .group_by(Answer.respondent_id).subquery())
        decoded: dict[Pattern, int] = {}
        for joined, count in self.session.execute(
                select(per_respondent.c.pattern, func.count())
                .group_by(per_respondent.c.pattern)):
            by_scenario = dict(p.split(PAIR_SEPARATOR, 1) for p in joined.split(LIST_SEPARATOR))
            picked = tuple(choice if (choice := by_scenario.get(s)) in ok else None
                           for s, ok in zip(scenarios, allowed, strict=True))
            if (None not in picked) if complete else any(p is not None for p in picked):
                decoded[picked] = decoded.get(picked, 0) + int(count)
        return decoded

    def group_counts(self, column: str, grain: Grain) -> dict[str, ChoiceCounts]:
        group = getattr(Respondent, column)
        choice = _choice_column(grain)
        out: dict[str, ChoiceCounts] = {}
        for value, sid, chosen, count in self.session.execute(
                select(group, Answer.scenario_id, choice, func.count())
                .join(Respondent, Respondent.id == Answer.respondent_id)
                .where(*self._filter(), group.is_not(None))
                .group_by(group, Answer.scenario_id, choice)):
            out.setdefault(rollups.group_value(value), {}).setdefault(sid, {})[chosen] = \
                int(count)
        return out

    def group_respondents(self, column: str) -> dict[str, int]:
        group = getattr(Respondent, column)
        return {rollups.group_value(g): int(n) for g, n in self.session.execute(
            select(group, func.count(distinct(Answer.respondent_id)))
            .join(Respondent, Respondent.id == Answer.respondent_id)
            .where(*self._filter(), group.is_not(None)).group_by(group))}


def eligible_respondents(ex: Exclusions):
    conditions = []
    if ex.require_complete:
        conditions.append(Respondent.completed_at.is_not(None))
    if ex.require_attention:
        conditions.append(Respondent.attention_passed.is_(True))
    return select(Respondent.id).where(and_(True, *conditions))


def _choice_column(grain: Grain):
    """The answer's column at ``grain``: the option chosen, or the kind of object it hits."""
    return Answer.option_id if grain == OPTION else Answer.outcome
