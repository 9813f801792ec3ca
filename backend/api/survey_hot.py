"""The survey's plain requests answered beneath FastAPI (backend.api.hot_path): a new
browser's consent, tier 1 and an answer in turn, every request of a respondent who goes straight
through. Each does what its route does, with the route's own parts (backend.api.survey_routes),
and hands anything else to the route.
"""

from __future__ import annotations

import json
import logging
from typing import TypeVar

from fastapi import Request, Response, status
from pydantic import BaseModel
from starlette.types import Scope

from backend import survey
from backend.api.deps import hot_path_context, signed_respondent_id
from backend.api.hot_path import HotHandler, HotReply
from backend.api.survey_routes import (
    IN_TURN_ROW,
    TIER1_ROW,
    new_session,
    session_out,
    set_respondent_cookie,
    stored_answer_out,
    tier1_out,
)
from backend.async_statements import CONNECTION_LOST, RETRY_AFTER_S, ConnectionLost
from backend.cookies import respondent_token
from backend.schemas import AnswerIn, SessionStart, Tier1

log = logging.getLogger("backend")
ModelT = TypeVar("ModelT", bound=BaseModel)


def _valid(model: type[ModelT], body: bytes) -> ModelT | None:
    """The body as ``model``, as FastAPI would validate it (JSON, then the model); None for
    anything FastAPI would refuse, which it then refuses with its message."""
    try:
        return model.model_validate(json.loads(body))
    except (ValueError, RecursionError):  # not JSON or UTF-8, nested too deep, not the model
        return None


def _connection_lost() -> HotReply:
    log.warning("database connection lost; request refused for retry")
    return HotReply(status.HTTP_503_SERVICE_UNAVAILABLE,
                    json.dumps({"detail": CONNECTION_LOST}).encode(),
                    ((b"retry-after", str(RETRY_AFTER_S).encode()),))


async def hot_session(scope: Scope, body: bytes) -> HotReply | None:
    """``start_session`` beneath FastAPI (backend.api.hot_path) for a new browser: one without
    a valid cookie, whose consent starts a respondent."""
    request = Request(scope)
    settings, items = hot_path_context(request)
    start = _valid(SessionStart, body)
    if start is None or signed_respondent_id(request, settings) is not None:
        return None
    address = request.client.host if request.client else "unknown"
    try:
        respondent = await new_session(request, request.app.state.answer_statements, start,
                                       settings, items, address)
    except survey.SurveyError as refusal:
        return HotReply(refusal.status, json.dumps({"detail": refusal.message}).encode())
    except ConnectionLost:
        return _connection_lost()
    cookie = Response()
    set_respondent_cookie(cookie, respondent_token(respondent.id, settings.secret_key), settings)
    return HotReply(status.HTTP_201_CREATED, session_out(respondent).model_dump_json().encode(),
                    tuple(h for h in cookie.raw_headers if h[0] == b"set-cookie"))


async def hot_tier1(scope: Scope, body: bytes) -> HotReply | None:
    """``submit_tier1`` beneath FastAPI (backend.api.hot_path) when tier 1 is stored."""
    request = Request(scope)
    settings, items = hot_path_context(request)
    tier1 = _valid(Tier1, body)
    respondent_id = signed_respondent_id(request, settings)
    if tier1 is None or respondent_id is None:
        return None
    try:
        row = await request.app.state.answer_statements.fetchone(
            survey.TIER1, survey.tier1_params(respondent_id, tier1.model_dump()))
    except ConnectionLost:
        return _connection_lost()
    if row is None:
        scope[TIER1_ROW] = row
        return None
    return HotReply(status.HTTP_200_OK,
                    tier1_out(request, row, settings, items).model_dump_json().encode())


async def hot_answer(scope: Scope, body: bytes) -> HotReply | None:
    """``submit_answer`` beneath FastAPI (backend.api.hot_path) when the answer is stored in
    turn: most answers, batched with other respondents' (backend.answer_batches)."""
    request = Request(scope)
    settings, items = hot_path_context(request)
    answer = _valid(AnswerIn, body)
    respondent_id = signed_respondent_id(request, settings)
    params = None if answer is None or respondent_id is None else survey.in_turn_params(
        respondent_id, items, answer.scenario_id, answer.option_id, answer.time_to_answer_ms)
    if params is None:
        return None
    batches = request.app.state.answer_batches
    try:
        row = await batches.store(params) if batches is not None else None
        if row is None:  # not batched, or its batch did not store it: decided alone
            row = await request.app.state.answer_statements.fetchone(survey.IN_TURN, params)
    except ConnectionLost:
        return _connection_lost()
    if row is None or row[0] is None:
        scope[IN_TURN_ROW] = row
        return None
    out = await stored_answer_out(request, row, answer, settings, items)
    return HotReply(status.HTTP_201_CREATED, out.model_dump_json().encode())


HOT_HANDLERS: dict[tuple[str, str], HotHandler] = {
    ("POST", "/api/answers"): hot_answer, ("POST", "/api/tier1"): hot_tier1,
    ("POST", "/api/session"): hot_session}
"""The survey's requests answered beneath FastAPI when they are plain (backend.api.hot_path):
every request of a respondent who goes straight through."""
