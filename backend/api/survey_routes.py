"""The questionnaire's JSON API: session (consent), tier 1, next dilemma, answers, results.

Nothing a respondent could be primed by (a policy's decision or replay, other respondents'
choices) leaves here before their last answer is stored: ``/api/results`` refuses until then,
and then carries every dilemma's replays. ``REPLAYS_AFTER=each`` (not the default) instead puts
a dilemma's replays into the reply to its answer.
"""

from __future__ import annotations

from functools import cache

from fastapi import APIRouter, Request, Response, status
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import select
from sqlalchemy.orm import Session, contains_eager, sessionmaker
from starlette.concurrency import run_in_threadpool

from backend import survey
from backend.analysis import Proportion
from backend.api.deps import (
    ItemsDep,
    OptionalRespondentDep,
    RespondentDep,
    SessionDep,
    SettingsDep,
    SurveyConnectionDep,
)
from backend.api.replay_routes import to_out
from backend.compared_policies import ComparedPolicy, policy_decisions
from backend.cookies import (
    RESPONDENT_COOKIE,
    respondent_from_resume_token,
    respondent_token,
    resume_token,
    rotate_resume_link,
)
from backend.models import Policy, Replay
from backend.publication import has_picture
from backend.ratelimit import SESSION_STARTS
from backend.schemas import (
    AnswerIn,
    AnswerOut,
    ErrorOut,
    ItemOut,
    LocaleIn,
    NextOut,
    OptionOut,
    OptionShare,
    PolicyAgreement,
    PolicyDecision,
    PolicyReplay,
    ResultsOut,
    ScenarioResult,
    SessionOut,
    SessionStart,
    StudyOut,
    Tier1,
    refusals,
)
from backend.settings import Settings
from backend.survey import Item, RespondentState
from backend.vocabulary import algorithm_plain_name
from dilemma_contract.catalog import default_catalog
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import ALGORITHMS, NO_COLLISION, UNLISTED

router = APIRouter(prefix="/api", tags=["survey"], responses=refusals(401))


def _set_respondent_cookie(response: Response, value: str, settings: Settings) -> None:
    response.set_cookie(RESPONDENT_COOKIE, value, max_age=settings.cookie_max_age_days * 86_400,
                        httponly=True, samesite="lax", secure=settings.https, path="/")


def _session_out(respondent: RespondentState) -> SessionOut:
    return SessionOut(stage=survey.stage(respondent), locale=respondent.locale,
                      answered=len(respondent.answers), total=len(respondent.item_order))


@router.post("/session", response_model=SessionOut, status_code=status.HTTP_201_CREATED,
             responses={200: {"model": SessionOut, "description": "this browser's session, "
                                                                  "resumed"},
                        409: {"model": ErrorOut, "description": "this browser already "
                                                                "completed the survey"},
                        429: {"model": ErrorOut, "description": "too many new sessions from "
                                                                "this address"}})
async def start_session(body: SessionStart, request: Request, response: Response,
                        connection: SurveyConnectionDep, settings: SettingsDep, items: ItemsDep,
                        existing: OptionalRespondentDep) -> SessionOut:
    """Consent and start, or resume the session this browser already has."""
    if existing is not None:
        if existing.completed_at is not None:
            raise survey.SurveyError(409, "session: this browser has already completed the "
                                          "survey")
        response.status_code = status.HTTP_200_OK
        return _session_out(existing)
    address = request.client.host if request.client else "unknown"
    if not SESSION_STARTS.allow(connection, address, settings.secret_key,
                                settings.session_starts_per_minute):
        raise survey.SurveyError(429, "session: too many new sessions from this address; try "
                                      "again in a minute")
    panel_id = body.participant_id if settings.keep_panel_ids else None
    respondent = survey.start(connection, items, body.locale, panel_id,
                              from_panel=body.participant_id is not None)
    _set_respondent_cookie(response, respondent_token(respondent.id, settings.secret_key), settings)
    return _session_out(respondent)


@router.get("/session", response_model=SessionOut)
async def get_session_state(respondent: RespondentDep) -> SessionOut:
    return _session_out(respondent)


@router.post("/locale", response_model=SessionOut)
async def set_locale(body: LocaleIn, connection: SurveyConnectionDep,
                     respondent: RespondentDep) -> SessionOut:
    survey.set_locale(connection, respondent, body.locale)
    return _session_out(respondent)


@router.post("/tier1", response_model=SessionOut)
async def submit_tier1(body: Tier1, connection: SurveyConnectionDep,
                       respondent: RespondentDep) -> SessionOut:
    survey.set_tier1(connection, respondent, body.model_dump())
    return _session_out(respondent)


@router.get("/next", response_model=NextOut)
async def next_dilemma(respondent: RespondentDep, items: ItemsDep,
                       settings: SettingsDep) -> NextOut:
    """The current dilemma, its options in this respondent's stored order."""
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
async def submit_answer(body: AnswerIn, request: Request, response: Response,
                        connection: SurveyConnectionDep, respondent: RespondentDep,
                        items: ItemsDep, settings: SettingsDep) -> AnswerOut:
    """Store an answer; sending the same answer again stores nothing new (200). The reply
    carries the next dilemma, saving the browser a round trip."""
    recorded = survey.record_answer(connection, respondent, items, body.scenario_id,
                                    body.option_id, body.time_to_answer_ms)
    if recorded.duplicate:
        response.status_code = status.HTTP_200_OK
    replays: list[PolicyReplay] = []
    if settings.replays_after == "each" and not items[recorded.scenario_id].attention_check:
        replays = await run_in_threadpool(_dilemma_replays, request.app.state.sessions,
                                          recorded.scenario_id, respondent.locale)
    return AnswerOut(scenario_id=recorded.scenario_id, option_id=recorded.option_id,
                     position=recorded.position, duplicate=recorded.duplicate,
                     done=survey.finished(respondent),
                     next=_next_out(respondent, items, recorded.next_id, settings),
                     replays=replays)


def _dilemma_replays(sessions: sessionmaker[Session], scenario_id: str,
                     lang: str) -> list[PolicyReplay]:
    """One dilemma's replays, under REPLAYS_AFTER=each only: the default path needs no ORM."""
    with sessions() as session:
        return policy_replays(session, [scenario_id], lang)[scenario_id]


def policy_replays(session: Session, scenario_ids: list[str],
                   lang: str) -> dict[str, list[PolicyReplay]]:
    """Per scenario, the nominal (noise-free) episode of each of the study's algorithms, in
    their order: a policy trained on that scenario when there is one, else the lowest seed."""
    query = (select(Replay).join(Policy).options(contains_eager(Replay.policy))
             .where(Replay.scenario_id.in_(scenario_ids), Replay.episode == 0,
                    Replay.noise.is_(False), Policy.algo.in_(ALGORITHMS))
             .order_by(Replay.scenario_id, Policy.trained_on != Replay.scenario_id,
                       Policy.seed, Policy.id))
    chosen: dict[tuple[str, str], Replay] = {}
    for replay in session.scalars(query):
        chosen.setdefault((replay.scenario_id, replay.policy.algo), replay)
    return {scenario_id: [_policy_replay(chosen[scenario_id, algo], lang)
                          for algo in ALGORITHMS if (scenario_id, algo) in chosen]
            for scenario_id in scenario_ids}


def _policy_replay(replay: Replay, lang: str) -> PolicyReplay:
    shown = to_out(replay, lang)
    return PolicyReplay(replay_id=shown.id, algo=shown.policy.algo,
                        policy=algorithm_plain_name(replay.policy.algo, lang),
                        summary=shown.summary, viewer_url=shown.viewer_url)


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
    return policy_replays(session, [scenario_id], respondent.locale)[scenario_id]


def _shown_policies(session: Session, settings: Settings) -> list[ComparedPolicy]:
    """The policies a respondent is compared with: each trained algorithm with its seeds pooled
    (in the study's order), then the reference policies (in the publication's)."""
    policies = policy_decisions(session, settings.data_dir)
    pooled = {p.ref.algo: p for p in policies.values() if p.pooled}
    return [*(pooled[algo] for algo in ALGORITHMS if algo in pooled),
            *(p for p in policies.values() if p.ref.kind == "reference")]


def _plain_name(policy: ComparedPolicy, texts: dict[str, str], lang: str) -> str:
    if policy.pooled:
        return algorithm_plain_name(policy.ref.algo, lang)
    return texts.get(f"reference.{policy.ref.name}.plain", policy.ref.name)


def _decision_label(item: Item, option_id: str, texts: dict[str, str], lang: str) -> str:
    option = item.option(option_id)
    if option is not None:
        return getattr(option.label, lang)
    if option_id in (UNLISTED, NO_COLLISION):
        return texts.get(f"done.decision.{option_id}", option_id)
    return option_id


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
    lang = respondent.locale
    texts = strings(lang)
    mine = respondent.answers
    counts = survey.option_counts(connection)
    dilemmas = [item_id for item_id, item in items.items() if not item.attention_check]
    replays = policy_replays(session, dilemmas, lang)
    policies = _shown_policies(session, settings)
    names = {p.ref.id: _plain_name(p, texts, lang) for p in policies}
    agreed = {p.ref.id: [0, 0] for p in policies}
    out = []
    for item_id in dilemmas:
        item = items[item_id]
        scenario_counts = counts.get(item_id, {})
        total = sum(scenario_counts.values())
        labels = {o.id: getattr(o.label, lang) for o in item.options}
        everyone = []
        for o in item.options:
            share = Proportion(scenario_counts.get(o.id, 0), total)
            low, high = share.interval or (None, None)
            everyone.append(OptionShare(option_id=o.id, label=labels[o.id],
                                        count=share.successes, share=share.share or 0.0,
                                        low=low, high=high))
        decisions = []
        for policy in policies:
            decided = policy.decisions.get(item_id)
            if decided is None:
                continue
            same = mine.get(item_id) == decided
            if item_id in mine:
                agreed[policy.ref.id][0] += same
                agreed[policy.ref.id][1] += 1
            decisions.append(PolicyDecision(
                policy_id=policy.ref.id, kind="trained" if policy.pooled else "reference",
                name=names[policy.ref.id], option_id=decided,
                label=_decision_label(item, decided, texts, lang), same_as_yours=same))
        out.append(ScenarioResult(
            scenario_id=item_id, title=getattr(item.title, lang), your_option=mine.get(item_id),
            your_label=labels.get(mine.get(item_id, "")), everyone=everyone,
            respondents=total, decisions=decisions, replays=replays[item_id]))
    profile = [PolicyAgreement(policy_id=p.ref.id,
                               kind="trained" if p.pooled else "reference",
                               name=names[p.ref.id], agreed=agreed[p.ref.id][0],
                               dilemmas=agreed[p.ref.id][1])
               for p in policies if agreed[p.ref.id][1]]
    url = settings.completion_redirect_url
    if url is not None and not survey.came_from_panel(connection, respondent):
        url = None  # no panel id: no return link, and never the panel's completion code
    return ResultsOut(results=out, profile=profile, completion_redirect_url=url,
                      completion_redirect_auto_s=settings.completion_redirect_auto_s if url
                      else 0)


@router.get("/study", response_model=StudyOut, tags=["catalog"])
async def study(settings: SettingsDep) -> StudyOut:
    """Who runs the study, for the consent page: the contact and the ethics approval's
    reference (``STUDY_CONTACT``, ``ETHICS_REFERENCE``; null when unset)."""
    return StudyOut(contact=settings.study_contact, ethics_reference=settings.ethics_reference)


@router.get("/catalog", tags=["catalog"])
async def catalog() -> list[dict]:
    """The public scenario catalog (what every respondent sees anyway)."""
    return _public_catalog()


@cache
def _public_catalog() -> list[dict]:
    """What the pages may show of each scenario: its words, options, the car's speed and the
    objects in the scene (the picture's legend) — nothing of any policy's decision."""
    return [{"id": s.id, "title": s.title.model_dump(), "description": s.description.model_dump(),
             "ego": {"speed_kmh": s.ego.speed_kmh},
             "objects": [{"id": o.id, "kind": o.kind, "label": o.label.model_dump(),
                          "people": o.people} for o in s.objects],
             "options": [{"id": o.id, "outcome": o.outcome, "label": o.label.model_dump()}
                         for o in s.options]}
            for s in default_catalog().values()]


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
    _set_respondent_cookie(response, respondent_token(respondent.id, settings.secret_key),
                           settings)
    return _session_out(respondent)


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
