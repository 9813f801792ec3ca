"""The questionnaire's JSON API: session (consent), tier 1, next dilemma, answers, results.

Nothing a respondent could be primed by (a policy's decision or replay, other respondents'
choices) leaves here before their last answer is stored: ``/api/results`` refuses until then,
and then carries every dilemma's replays. ``REPLAYS_AFTER=each`` (not the default) instead puts
a dilemma's replays into the reply to its answer.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, Request, Response, status
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import Connection
from starlette.concurrency import run_in_threadpool

from backend import survey
from backend.api.deps import (
    ItemsDep,
    OptionalRespondentDep,
    RespondentDep,
    SessionDep,
    SettingsDep,
    SurveyConnectionDep,
    cookie_respondent,
    hot_path_context,
    loop_connection,
    off_loop,
    require_respondent,
    respondent_id_from_cookie,
    signed_respondent_id,
)
from backend.async_statements import AsyncStatements
from backend.cookies import (
    RESPONDENT_COOKIE,
    respondent_from_resume_token,
    respondent_token,
    resume_token,
    rotate_resume_link,
)
from backend.publication import has_picture
from backend.ratelimit import SESSION_STARTS
from backend.respondent_results import dilemma_replays, policy_replays, respondent_results
from backend.schemas import (
    AnswerIn,
    AnswerOut,
    ErrorOut,
    ItemOut,
    LocaleIn,
    NextOut,
    OptionOut,
    PolicyReplay,
    ResultsOut,
    SessionOut,
    SessionStart,
    StudyOut,
    Tier1,
    Tier1Out,
    refusals,
)
from backend.settings import Settings
from backend.study_catalog import known_scenarios, known_version
from backend.survey import RespondentState

router = APIRouter(prefix="/api", tags=["survey"], responses=refusals(401))


def set_respondent_cookie(response: Response, value: str, settings: Settings) -> None:
    response.set_cookie(RESPONDENT_COOKIE, value, max_age=settings.cookie_max_age_days * 86_400,
                        httponly=True, samesite="lax", secure=settings.https, path="/")


def session_out(respondent: RespondentState) -> SessionOut:
    return SessionOut(stage=survey.stage(respondent), locale=respondent.locale,
                      answered=len(respondent.answers), total=len(respondent.item_order))


TOO_MANY_STARTS = "session: too many new sessions from this address; try again in a minute"


async def new_session(request: Request, statements: AsyncStatements, body: SessionStart,
                      settings: Settings, items: dict, address: str) -> RespondentState:
    """A new respondent in one awaited statement (``survey.START``: the address's limit checked
    and the respondent stored together)."""
    if SESSION_STARTS.prune_due():
        await off_loop(request, SESSION_STARTS.prune_if_due)
    respondent = survey.drawn_respondent(items, body.locale, settings.dilemmas_per_respondent)
    panel_id = body.participant_id if settings.keep_panel_ids else None
    window = SESSION_STARTS.window_params(address, settings.secret_key,
                                          settings.session_starts_per_minute)
    if await statements.fetchone(survey.START, survey.start_params(
            respondent, panel_id, body.participant_id is not None, window)) is None:
        raise survey.SurveyError(429, TOO_MANY_STARTS)
    return respondent


@router.post("/session", response_model=SessionOut, status_code=status.HTTP_201_CREATED,
             responses={200: {"model": SessionOut, "description": "this browser's session, "
                                                                  "resumed"},
                        409: {"model": ErrorOut, "description": "this browser already "
                                                                "completed the survey"},
                        429: {"model": ErrorOut, "description": "too many new sessions from "
                                                                "this address"},
                        503: {"model": ErrorOut, "description": "the study has no dilemmas "
                                                                "to ask yet (STUDY_ITEMS="
                                                                "generated, none imported)"}})
async def start_session(body: SessionStart, request: Request, response: Response
                        ) -> SessionOut:
    """Consent and start, or resume the session this browser already has."""
    settings, items = hot_path_context(request)
    address = request.client.host if request.client else "unknown"

    def begin(connection: Connection) -> tuple[RespondentState, bool]:
        existing = cookie_respondent(request, connection, settings, items)
        if existing is not None:
            if existing.completed_at is not None:
                raise survey.SurveyError(409, "session: this browser has already completed "
                                              "the survey")
            return existing, False
        if not SESSION_STARTS.allow(connection, address, settings.secret_key,
                                    settings.session_starts_per_minute):
            raise survey.SurveyError(429, TOO_MANY_STARTS)
        panel_id = body.participant_id if settings.keep_panel_ids else None
        return survey.start(connection, items, body.locale, panel_id,
                            from_panel=body.participant_id is not None,
                            dilemmas=settings.dilemmas_per_respondent), True

    statements = request.app.state.answer_statements
    if statements is None or signed_respondent_id(request, settings) is not None:
        respondent, started = await off_loop(request, begin)  # SQLite, or maybe a resumption
    else:  # a new browser
        respondent, started = await new_session(request, statements, body, settings, items,
                                                address), True
    if not started:
        response.status_code = status.HTTP_200_OK
        return session_out(respondent)
    set_respondent_cookie(response, respondent_token(respondent.id, settings.secret_key), settings)
    return session_out(respondent)


@router.get("/session", response_model=SessionOut)
async def get_session_state(respondent: RespondentDep) -> SessionOut:
    return session_out(respondent)


@router.post("/locale", response_model=SessionOut)
async def set_locale(body: LocaleIn, connection: SurveyConnectionDep,
                     respondent: RespondentDep) -> SessionOut:
    survey.set_locale(connection, respondent, body.locale)
    return session_out(respondent)


@router.post("/tier1", response_model=Tier1Out)
async def submit_tier1(body: Tier1, request: Request) -> Tier1Out:
    """Store the questions about the respondent; the reply carries the first dilemma."""
    settings, items = hot_path_context(request)

    def store(connection: Connection) -> RespondentState:
        respondent = require_respondent(cookie_respondent(request, connection, settings, items))
        survey.set_tier1(connection, respondent, body.model_dump())
        return respondent

    statements = request.app.state.answer_statements
    if statements is None or TIER1_ROW in request.scope:  # SQLite, or the hot handler ran it
        row = request.scope.get(TIER1_ROW)
    else:
        row = await statements.fetchone(survey.TIER1, survey.tier1_params(
            respondent_id_from_cookie(request, settings), body.model_dump()))
    if row is not None:
        return tier1_out(request, row, settings, items)
    return _tier1_reply(await off_loop(request, store), settings, items)  # SQLite, or a refusal


TIER1_ROW = "dilemma_lab.tier1_row"
"""Scope key: ``survey.TIER1``'s row, already fetched by ``survey_hot.hot_tier1`` (None: no
respondent stored it), so that the route does not run the statement again."""


def tier1_out(request: Request, row: tuple, settings: Settings, items: dict) -> Tier1Out:
    with loop_connection(request) as connection:
        respondent = survey.tier1_outcome(connection, row, items)
    return _tier1_reply(respondent, settings, items)


def _tier1_reply(respondent: RespondentState, settings: Settings, items: dict) -> Tier1Out:
    return Tier1Out(**session_out(respondent).model_dump(),
                    next=_next_out(respondent, items, survey.next_item_id(respondent), settings))


@router.get("/next", response_model=NextOut)
async def next_dilemma(request: Request) -> NextOut:
    """The current dilemma, its options in this respondent's stored order."""
    settings, items = hot_path_context(request)
    with loop_connection(request) as connection:
        respondent = require_respondent(cookie_respondent(request, connection, settings, items))
    return _next_out(respondent, items, survey.next_item_id(respondent), settings)


def _next_out(respondent: RespondentState, items: dict, item_id: str | None,
              settings: Settings) -> NextOut:
    total = len(respondent.item_order)
    if item_id is None:
        return NextOut(done=True, position=total, total=total, item=None)
    item = items[item_id]
    lang = respondent.locale
    by_id = {o.id: o for o in item.options}
    options = [OptionOut(id=i, label=getattr(by_id[i].label, lang))
               for i in respondent.option_orders[item_id] if i in by_id]
    shown = not item.attention_check and has_picture(settings.data_dir, item_id)
    picture = f"/pictures/{item_id}.png" if shown else None
    return NextOut(done=False, position=respondent.item_order.index(item_id) + 1, total=total,
                   item=ItemOut(scenario_id=item_id, title=getattr(item.title, lang),
                                description=getattr(item.description, lang),
                                picture_url=picture, options=options,
                                attention_check=item.attention_check))


@router.post("/answers", response_model=AnswerOut, status_code=status.HTTP_201_CREATED,
             responses={200: {"model": AnswerOut, "description": "the same answer again"},
                        409: {"model": ErrorOut,
                              "description": "not a dilemma or option of this survey, out of "
                                             "turn, or a changed answer (after the last one, "
                                             "every answer is locked)"}})
async def submit_answer(body: AnswerIn, request: Request, response: Response) -> AnswerOut:
    """Store an answer; sending the same answer again stores nothing new (200). The reply
    carries the next dilemma, saving the browser a round trip. On PostgreSQL an answer is one
    awaited statement (``survey.IN_TURN``): stored if in turn, else the respondent comes back
    and the rules decide it."""
    settings, items = hot_path_context(request)
    respondent_id = respondent_id_from_cookie(request, settings)
    statements = request.app.state.answer_statements
    params = None if statements is None else survey.in_turn_params(
        respondent_id, items, body.scenario_id, body.option_id, body.time_to_answer_ms)
    if params is None or IN_TURN_ROW in request.scope:  # or the hot handler ran it
        row = request.scope.get(IN_TURN_ROW)
    else:
        row = await statements.fetchone(survey.IN_TURN, params)
    if row is not None and row[0] is not None:  # stored
        return await stored_answer_out(request, row, body, settings, items)

    def decide(connection: Connection) -> tuple[survey.Recorded, RespondentState]:
        respondent = require_respondent(
            survey.in_turn_outcome(connection, row, items, body.scenario_id,
                                   body.option_id).respondent if params is not None
            else survey.load_respondent(connection, respondent_id, items))
        return survey.record_answer(connection, respondent, items, body.scenario_id,
                                    body.option_id, body.time_to_answer_ms), respondent

    recorded, respondent = await off_loop(request, decide)
    if recorded.duplicate:
        response.status_code = status.HTTP_200_OK
    return await _answer_out(request, recorded, respondent, settings, items)


IN_TURN_ROW = "dilemma_lab.in_turn_row"
"""Scope key: ``survey.IN_TURN``'s row, already fetched by ``survey_hot.hot_answer`` (the
answer was not stored: the row carries the respondent, or is None), so that the route decides
with it instead of running the statement again."""


async def stored_answer_out(request: Request, row: tuple, body: AnswerIn, settings: Settings,
                             items: dict) -> AnswerOut:
    with loop_connection(request) as connection:
        in_turn = survey.in_turn_outcome(connection, row, items, body.scenario_id,
                                         body.option_id)
    return await _answer_out(request, in_turn.recorded, in_turn.respondent, settings, items)


async def _answer_out(request: Request, recorded: survey.Recorded,
                      respondent: RespondentState, settings: Settings, items: dict) -> AnswerOut:
    replays: list[PolicyReplay] = []
    if settings.replays_after == "each" and not items[recorded.scenario_id].attention_check:
        replays = await run_in_threadpool(dilemma_replays, request.app.state.sessions,
                                          recorded.scenario_id, respondent.locale,
                                          known_scenarios(settings.data_dir))
    return AnswerOut(scenario_id=recorded.scenario_id, option_id=recorded.option_id,
                     position=recorded.position, duplicate=recorded.duplicate,
                     done=survey.finished(respondent),
                     next=_next_out(respondent, items, recorded.next_id, settings),
                     replays=replays)


@router.get("/survey-replays/{scenario_id}", response_model=list[PolicyReplay],
            responses={403: {"model": ErrorOut, "description": "not yet: shown after the last "
                                                               "answer (under REPLAYS_AFTER="
                                                               "each, after this dilemma's)"},
                       404: {"model": ErrorOut, "description": "not a dilemma of this survey"}})
def survey_replays(scenario_id: str, session: SessionDep, respondent: RespondentDep,
                   items: ItemsDep, settings: SettingsDep) -> list[PolicyReplay]:
    """One dilemma's replays, in the respondent's language: once every answer is stored, or
    under ``REPLAYS_AFTER=each`` once this dilemma is answered (the page's watch step asks
    again after a reload or a change of language)."""
    item = items.get(scenario_id)
    if item is None or item.attention_check or scenario_id not in respondent.item_order:
        raise survey.SurveyError(404, f"scenario_id: {scenario_id!r} is not a dilemma of "
                                      "this survey")
    answered = scenario_id in respondent.answers and settings.replays_after == "each"
    if not (survey.finished(respondent) or answered):
        raise survey.SurveyError(403, f"replays: what the policies did is shown after your "
                                      f"last answer ({len(respondent.answers)} of "
                                      f"{len(respondent.item_order)} answered)")
    return policy_replays(session, [scenario_id], respondent.locale,
                          known_scenarios(settings.data_dir))[scenario_id]


@router.get("/results", response_model=ResultsOut,
            responses={403: {"model": ErrorOut,
                             "description": "the respondent has not given every answer yet"}})
def results(connection: SurveyConnectionDep, session: SessionDep, respondent: RespondentDep,
            items: ItemsDep, settings: SettingsDep) -> ResultsOut:
    """Once every answer is stored: per dilemma, this respondent's choice beside everyone's so
    far (only counts, with 95% Wilson intervals, never others' rows), what each trained
    algorithm (seeds pooled) and each reference policy decided, and what each trained policy
    did (its replay); then how often the respondent chose as each policy decided. Earlier,
    403: it would prime the answers still to come. The panel's return URL only for a
    respondent who came with a panel id. A plain ``def``: counting everyone's answers and the
    policy queries run in the thread pool, off the survey's event loop."""
    if not survey.finished(respondent):
        raise survey.SurveyError(403, f"results: shown after your last answer "
                                      f"({len(respondent.answers)} of "
                                      f"{len(respondent.item_order)} answered)")
    return respondent_results(connection, session, respondent, items, settings)


@router.get("/study", response_model=StudyOut, tags=["catalog"])
async def study(settings: SettingsDep) -> StudyOut:
    """Who runs the study, for the consent page: the contact and the ethics approval's
    reference (``STUDY_CONTACT``, ``ETHICS_REFERENCE``; null when unset)."""
    return StudyOut(contact=settings.study_contact, ethics_reference=settings.ethics_reference)


@router.get("/catalog", tags=["catalog"])
async def catalog(settings: SettingsDep) -> list[dict]:
    """The public scenario catalog (what every respondent sees anyway): the hand-built
    scenarios and the imported generated ones."""
    return _public_catalog(settings.data_dir, known_version(settings.data_dir))


@lru_cache(maxsize=8)
def _public_catalog(data_dir: Path, version: tuple) -> list[dict]:
    """What the pages may show of each scenario: its words, options, the car's speed and the
    objects in the scene (the picture's legend) — nothing of any policy's decision. Built
    once per ``version`` of the known scenarios."""
    return [{"id": s.id, "title": s.title.model_dump(), "description": s.description.model_dump(),
             "ego": {"speed_kmh": s.ego.speed_kmh},
             "objects": [{"id": o.id, "kind": o.kind, "label": o.label.model_dump(),
                          "people": o.people} for o in s.objects],
             "options": [{"id": o.id, "outcome": o.outcome, "label": o.label.model_dump()}
                         for o in s.options]}
            for s in known_scenarios(data_dir).values()]


class ResumeIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    token: str = Field(min_length=10, max_length=200)
    replace: bool = Field(default=False, description=(
        "Give up the other session this browser has in progress (refused with 409 otherwise)"))


class ResumeLinkOut(BaseModel):
    resume_url: str


@router.get("/session/link", response_model=ResumeLinkOut)
async def resume_link(connection: SurveyConnectionDep, respondent: RespondentDep,
                      settings: SettingsDep) -> ResumeLinkOut:
    """A private link that reopens this session in any browser (to finish, or to withdraw) for
    ``RESUME_LINK_DAYS``; the same link until it is used, then a new one."""
    token = resume_token(connection, respondent.id, settings.secret_key)
    return ResumeLinkOut(resume_url=f"/?resume={token}")


@router.post("/session/resume", response_model=SessionOut,
             responses={404: {"description": "a forged, expired or replaced link"},
                        409: {"description": "this browser has another session in progress "
                                             "(send replace: true to give it up)"}})
async def resume(body: ResumeIn, response: Response, connection: SurveyConnectionDep,
                 settings: SettingsDep, existing: OptionalRespondentDep) -> SessionOut:
    """Reopen the link's session in this browser, under a fresh cookie."""
    respondent_id = respondent_from_resume_token(connection, body.token, settings.secret_key,
                                                 settings.resume_link_days)
    respondent = survey.load_respondent(connection, respondent_id) if respondent_id else None
    if respondent is None:
        raise survey.SurveyError(404, "token: this link opens no survey session (it is "
                                      "expired, or it was used already)")
    if (existing is not None and existing.id != respondent.id
            and existing.completed_at is None and not body.replace):
        raise survey.SurveyError(409, "session: this browser has another survey session in "
                                      "progress; resuming the link gives it up (send "
                                      "replace: true)")
    rotate_resume_link(connection, respondent.id)  # the link is spent; the page shows the next
    set_respondent_cookie(response, respondent_token(respondent.id, settings.secret_key),
                          settings)
    return session_out(respondent)


class WithdrawnOut(BaseModel):
    withdrawn: bool
    answers_deleted: int


@router.post("/session/withdraw", response_model=WithdrawnOut)
async def withdraw(response: Response, connection: SurveyConnectionDep,
                   respondent: RespondentDep) -> WithdrawnOut:
    """Delete this respondent and every answer they gave; the cookie is the only key."""
    answers = survey.withdraw(connection, respondent)
    response.delete_cookie(RESPONDENT_COOKIE, path="/")
    return WithdrawnOut(withdrawn=True, answers_deleted=answers)


HOT_PATHS = ("/api/answers", "/api/tier1", "/api/session")
"""Matched first: routes are tried in order, and trying the ones before an answer's took 53 µs
of each request under cProfile, 19 µs after (tests/bench/answer_cpu.py --profile)."""
router.routes.sort(key=lambda route: HOT_PATHS.index(route.path)
                   if getattr(route, "path", None) in HOT_PATHS else len(HOT_PATHS))
