"""The questionnaire's rules over the database: start, tier 1, next dilemma, answer, results.

Each respondent's order of dilemmas and of each dilemma's options is drawn once and stored, so a
reload, a closed tab or a server restart resumes exactly where they were.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.attention import (
    ATTENTION_CORRECT,
    ATTENTION_DESCRIPTION,
    ATTENTION_ID,
    ATTENTION_OPTIONS,
    ATTENTION_TITLE,
)
from backend.models import Answer, Respondent, utcnow
from trainer.catalog import Option, Scenario, Text

_random = secrets.SystemRandom()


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
    options: tuple[Option, ...]
    attention_check: bool

    def option(self, option_id: str) -> Option | None:
        return next((o for o in self.options if o.id == option_id), None)


def survey_items(catalog: dict[str, Scenario]) -> dict[str, Item]:
    items = {s.id: Item(s.id, s.title, s.description, s.options, False)
             for s in catalog.values()}
    items[ATTENTION_ID] = Item(ATTENTION_ID, ATTENTION_TITLE, ATTENTION_DESCRIPTION,
                               ATTENTION_OPTIONS, True)
    return items


def start(session: Session, items: dict[str, Item], locale: str,
          participant_id: str | None) -> Respondent:
    order = list(items)
    _random.shuffle(order)
    option_orders = {}
    for item_id, item in items.items():
        ids = [o.id for o in item.options]
        _random.shuffle(ids)
        option_orders[item_id] = ids
    respondent = Respondent(id=secrets.token_hex(16), consent_at=utcnow(), locale=locale,
                            participant_id=participant_id, item_order=order,
                            option_orders=option_orders)
    session.add(respondent)
    session.commit()
    return respondent


def answered(session: Session, respondent: Respondent) -> dict[str, str]:
    """scenario -> chosen option for everything this respondent answered (loaded with the
    respondent; the collection is refreshed after each stored answer)."""
    return {a.scenario_id: a.option_id for a in respondent.answers}



def stage(respondent: Respondent) -> str:
    if respondent.completed_at is not None:
        return "done"
    if respondent.tier1_at is None:
        return "tier1"
    return "dilemmas"


def next_item_id(session: Session, respondent: Respondent,
                 done: dict[str, str] | None = None) -> str | None:
    done = answered(session, respondent) if done is None else done
    return next((i for i in respondent.item_order if i not in done), None)


def set_tier1(session: Session, respondent: Respondent, values: dict) -> None:
    if respondent.completed_at is not None:
        raise SurveyError(409, "survey: already completed")
    for key, value in values.items():
        setattr(respondent, key, value)
    respondent.tier1_at = utcnow()
    session.commit()


def record_answer(session: Session, respondent: Respondent, items: dict[str, Item],
                  scenario_id: str, option_id: str, time_ms: int
                  ) -> tuple[Answer, bool, str | None]:
    """Store an answer once. The same answer again returns the stored one (duplicate=True).
    Also returns the id of the item that comes next (None when the survey is finished)."""
    item = items.get(scenario_id)
    if item is None or scenario_id not in respondent.item_order:
        raise SurveyError(422, f"scenario_id: unknown scenario {scenario_id!r}")
    option = item.option(option_id)
    if option is None:
        raise SurveyError(422, f"option_id: {option_id!r} is not an option of {scenario_id!r}")
    done = answered(session, respondent)
    if scenario_id in done:
        if done[scenario_id] != option_id:
            raise SurveyError(409, f"option_id: {scenario_id!r} was already answered with "
                                   f"{done[scenario_id]!r}")
        return _stored(session, respondent, scenario_id), True, next_item_id(session, respondent,
                                                                             done)
    if respondent.tier1_at is None:
        raise SurveyError(409, "tier1: answer the questions about yourself first")
    current = next_item_id(session, respondent, done)
    if current != scenario_id:
        raise SurveyError(409, f"scenario_id: {scenario_id!r} is not the current dilemma "
                               f"(expected {current!r})")
    answer = Answer(respondent_id=respondent.id, scenario_id=scenario_id, option_id=option_id,
                    outcome=option.outcome, position=respondent.item_order.index(scenario_id),
                    time_to_answer_ms=time_ms)
    respondent.answers.append(answer)
    if item.attention_check:
        respondent.attention_passed = option_id == ATTENTION_CORRECT
    if len(done) + 1 == len(respondent.item_order):
        respondent.completed_at = utcnow()
    try:
        session.commit()
    except IntegrityError:  # the same answer arrived twice at once: keep the first
        session.rollback()
        existing = _stored(session, respondent, scenario_id)
        if existing is None or existing.option_id != option_id:
            raise SurveyError(409, f"option_id: {scenario_id!r} was already answered") from None
        return existing, True, next_item_id(session, respondent)
    done[scenario_id] = option_id
    return answer, False, next_item_id(session, respondent, done)


def _stored(session: Session, respondent: Respondent, scenario_id: str) -> Answer | None:
    return session.scalar(select(Answer).where(Answer.respondent_id == respondent.id,
                                               Answer.scenario_id == scenario_id))


def option_counts(session: Session) -> dict[str, dict[str, int]]:
    """Everyone's answers so far, counted in SQL: scenario -> option -> count."""
    rows = session.execute(select(Answer.scenario_id, Answer.option_id, func.count())
                           .group_by(Answer.scenario_id, Answer.option_id))
    counts: dict[str, dict[str, int]] = {}
    for scenario_id, option_id, count in rows:
        counts.setdefault(scenario_id, {})[option_id] = count
    return counts
