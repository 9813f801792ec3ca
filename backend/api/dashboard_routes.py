"""The researchers' side: login/logout, the agreement API, exports. Everything here refuses
anyone without a researcher session (respondents included)."""

from __future__ import annotations

import csv
import io
import json
import zipfile
from collections.abc import Iterator
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import select

from backend import dashboard_queries as q
from backend.api.deps import SessionDep, SettingsDep
from backend.auth import (
    RESEARCHER_COOKIE,
    SESSION_SECONDS,
    check_login,
    researcher_from_cookie,
    session_cookie,
    too_many_attempts,
)
from backend.models import Answer, Researcher, Respondent
from backend.survey import SurveyError
from dilemma_contract.catalog import default_catalog

router = APIRouter(prefix="/api", tags=["dashboard"])


class LoginIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    email: str = Field(min_length=3, max_length=254)
    password: str = Field(min_length=1, max_length=1024)


async def optional_researcher(request: Request, session: SessionDep,
                              settings: SettingsDep) -> Researcher | None:
    return researcher_from_cookie(session, request.cookies.get(RESEARCHER_COOKIE),
                                  settings.secret_key)


async def current_researcher(researcher: Annotated[Researcher | None,
                                                   Depends(optional_researcher)]) -> Researcher:
    if researcher is None:
        raise SurveyError(401, "researcher: log in at /dashboard/login")
    return researcher


ResearcherDep = Annotated[Researcher, Depends(current_researcher)]
OptionalResearcherDep = Annotated[Researcher | None, Depends(optional_researcher)]


def exclusions(require_complete: bool = True, require_attention: bool = True,
               min_answer_ms: int = Query(0, ge=0, le=600_000)) -> q.Exclusions:
    return q.Exclusions(require_complete, require_attention, min_answer_ms)


ExclusionsDep = Annotated[q.Exclusions, Depends(exclusions)]
GrainQuery = Annotated[Literal["option", "kind"], Query(
    description="option (default): compare the options chosen, the decision unit; kind: the "
                "kinds of object they hit, a coarse view blind to two options of one kind")]


@router.post("/auth/login")
async def login(body: LoginIn, response: Response, session: SessionDep,
                settings: SettingsDep) -> dict:
    if too_many_attempts(session, body.email):
        raise SurveyError(429, "login: too many failed attempts; try again in 15 minutes")
    researcher = check_login(session, body.email, body.password)
    if researcher is None:
        raise SurveyError(401, "login: wrong e-mail or password")
    response.set_cookie(RESEARCHER_COOKIE, session_cookie(researcher.id, settings.secret_key),
                        max_age=SESSION_SECONDS, httponly=True, samesite="strict",
                        secure=settings.https, path="/")
    return {"email": researcher.email}


@router.post("/auth/logout")
async def logout(response: Response) -> dict:
    response.delete_cookie(RESEARCHER_COOKIE, path="/")
    return {"logged_out": True}


@router.get("/agreement")
async def agreement(session: SessionDep, _: ResearcherDep, ex: ExclusionsDep,
                    settings: SettingsDep, grain: GrainQuery = "option") -> dict:
    """Per scenario: choices with intervals, each policy's decision and agreement; across
    scenarios: Cohen's kappa per policy, majority matches, and Fleiss' kappa among people."""
    return q.agreement_report(session, ex, settings.data_dir, grain=grain)


@router.get("/agreement/groups")
async def agreement_groups(session: SessionDep, _: ResearcherDep, ex: ExclusionsDep,
                           settings: SettingsDep, grain: GrainQuery = "option") -> dict:
    return q.group_report(session, ex, settings.data_dir, grain=grain)


@router.get("/agreement/activity")
async def agreement_activity(session: SessionDep, _: ResearcherDep) -> dict:
    return q.activity_report(session)


@router.get("/agreement/training")
async def agreement_training(session: SessionDep, _: ResearcherDep) -> dict:
    return q.training_report(session)


CSV_COLUMNS = ("respondent", "participant_id", "locale", "gender", "driving_licence",
               "would_own", "age_band", "country", "attention_passed", "completed",
               "scenario_id", "position", "option_id", "outcome", "time_to_answer_ms",
               "answered_at")
CODEBOOK = {
    "respondent": "Random anonymous id of the respondent (no direct identifier)",
    "participant_id": "Recruiting panel id from the entry URL (?pid=), if any",
    "locale": "Language the survey was answered in (en, zh)",
    "gender": "Tier 1: female, male, other, prefer-not-to-say",
    "driving_licence": "Tier 1: holds a driving licence (true/false)",
    "would_own": "Tier 1: would own a self-driving car (yes, no, unsure)",
    "age_band": "Tier 1 (optional): 18-24 ... 65+",
    "country": "Tier 1 (optional): ISO 3166-1 alpha-2",
    "attention_passed": "Answered the attention check correctly",
    "completed": "Finished the whole survey",
    "scenario_id": "Catalog scenario id (see catalog.json), or `attention-check`",
    "position": "Place of the scenario in this respondent's random order (0-based)",
    "option_id": "Option chosen: an option id of the scenario (see catalog.json: its label and "
                 "the objects it hits, `targets`); the unit every agreement figure compares",
    "outcome": "Coarse view only: the kind of object the chosen option hits (pedestrian, "
               "vehicle, barrier); two options of one scenario can share it",
    "time_to_answer_ms": "Milliseconds from showing the dilemma to the answer",
    "answered_at": "UTC time the answer was stored",
    "decision:<policy>": "The option that policy chooses in this scenario: an option id of the "
                         "scenario (the option covering the object it hit), `unlisted` (it hit "
                         "an object no option covers) or `none` (it hit nothing); it agrees "
                         "with a respondent when equal to `option_id`, and `unlisted`/`none` "
                         "agree with nobody. Pooled policies (`<algo>/pooled`): the most "
                         "frequent option over seeds. Empty for the attention check",
}
AGREEMENT_NOTES = """
## agreement.json

Every figure compares options (`grain: "option"`), never only the kinds of object hit.
Agreement with a policy in a scenario: the share of answers whose `option_id` is the policy's
decision (a pooled policy: over all its seeds' decisions). Cohen's kappa: each respondent with
every scenario answered against a policy, over the scenarios; a category is a scenario's option
(`straight` in one scenario is not `straight` in another), `unlisted` and `none` are categories
no respondent can choose. Fleiss' kappa among respondents: scenarios x every scenario's options.
Agreement by group: answers of each tier-1 group, with a chi-square test of independence.
The dashboard's `?grain=kind` views compare kinds instead (`outcome`): a coarse view only.
"""


def _csv_rows(session, policies: dict) -> Iterator[str]:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    policy_keys = sorted(policies)
    writer.writerow([*CSV_COLUMNS, *(f"decision:{k}" for k in policy_keys)])
    query = (select(Respondent, Answer).join(Answer, Answer.respondent_id == Respondent.id)
             .order_by(Respondent.id, Answer.position).execution_options(yield_per=2000))
    for respondent, answer in session.execute(query):
        writer.writerow([respondent.id, respondent.participant_id or "", respondent.locale,
                         respondent.gender or "", respondent.driving_licence,
                         respondent.would_own or "", respondent.age_band or "",
                         respondent.country or "", respondent.attention_passed,
                         respondent.completed_at is not None, answer.scenario_id,
                         answer.position, answer.option_id, answer.outcome,
                         answer.time_to_answer_ms, answer.created_at.isoformat(),
                         *(policies[k]["decisions"].get(answer.scenario_id, "")
                           for k in policy_keys)])
        if buffer.tell() > 65_536:
            yield buffer.getvalue()
            buffer.seek(0)
            buffer.truncate()
    yield buffer.getvalue()


@router.get("/agreement/export.csv")
async def export_csv(session: SessionDep, _: ResearcherDep,
                     settings: SettingsDep) -> StreamingResponse:
    """Raw responses, one row per answer, with tier-1 fields and every policy's decision (an
    option id)."""
    policies = q.policy_decisions(session, settings.data_dir)
    return StreamingResponse(_csv_rows(session, policies), media_type="text/csv",
                             headers={"Content-Disposition": "attachment; filename=answers.csv"})


@router.get("/agreement/bundle.zip")
async def export_bundle(session: SessionDep, _: ResearcherDep, ex: ExclusionsDep,
                        settings: SettingsDep) -> Response:
    """The study bundle: CSV, codebook, catalog, policies and decisions, agreement tables, all
    at option grain."""
    policies = q.policy_decisions(session, settings.data_dir)
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as bundle:
        bundle.writestr("answers.csv", "".join(_csv_rows(session, policies)))
        bundle.writestr("codebook.md", "# answers.csv codebook\n\n| column | meaning |\n|---|---|\n"
                        + "".join(f"| `{k}` | {v} |\n" for k, v in CODEBOOK.items())
                        + AGREEMENT_NOTES)
        bundle.writestr("catalog.json", json.dumps(
            [s.model_dump(mode="json") for s in default_catalog().values()], indent=2,
            ensure_ascii=False))
        bundle.writestr("policies.json", json.dumps(q.public_policies(policies), indent=2))
        bundle.writestr("agreement.json", json.dumps({
            "agreement": q.agreement_report(session, ex, settings.data_dir, policies=policies),
            "groups": q.group_report(session, ex, settings.data_dir, policies=policies),
            "activity": q.activity_report(session), "training": q.training_report(session)},
            indent=2, default=str))
    return Response(archive.getvalue(), media_type="application/zip",
                    headers={"Content-Disposition": "attachment; filename=study-bundle.zip"})
