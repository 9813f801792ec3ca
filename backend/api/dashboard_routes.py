"""The researchers' side: login/logout, the agreement API, exports. Everything here refuses
anyone without a researcher session (respondents included).

Every route that reads the database or checks a password is a plain ``def``: FastAPI runs it in
its thread pool, so a report that takes a second on a large study, or an argon2 check, never
holds up the survey's event loop (tests/backend/test_event_loop.py). The reports themselves are
computed in a process beside the worker (backend.report_process): their CPU would otherwise hold
the interpreter the event loop needs; their routes only await it.
"""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.responses import StreamingResponse

from backend import auth
from backend import dashboard_queries as q
from backend.api.deps import SessionDep, SettingsDep
from backend.dashboard_schemas import (
    ActivityReport,
    AgreementReport,
    GroupReport,
    LoginIn,
    LoginOut,
    LogoutOut,
    TrainingReport,
)
from backend.exports import csv_rows, study_bundle
from backend.models import Researcher
from backend.report_process import report_json
from backend.schemas import ErrorOut, refusals
from backend.study_catalog import study
from backend.survey import SurveyError

router = APIRouter(prefix="/api", tags=["dashboard"], responses=refusals(401))


def optional_researcher(request: Request, session: SessionDep,
                        settings: SettingsDep) -> Researcher | None:
    return auth.researcher_from_cookie(session, request.cookies.get(auth.RESEARCHER_COOKIE),
                                       settings.secret_key)


def current_researcher(researcher: Annotated[Researcher | None,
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
CSV_RESPONSE = {200: {"content": {"text/csv": {"schema": {"type": "string"}}},
                      "description": "One row per stored answer, no exclusions (columns: the "
                                     "bundle's codebook.md)"}}
ZIP_RESPONSE = {200: {"content": {"application/zip": {"schema": {"type": "string",
                                                                 "format": "binary"}}},
                      "description": "answers.csv, respondents.csv, catalog.json, "
                                     "policies.json, agreement.json, manifest.json, "
                                     "codebook.md"}}


@router.post("/auth/login", response_model=LoginOut,
             responses={429: {"model": ErrorOut,
                              "description": "too many failed logins in 15 minutes from this "
                                             "address or for this e-mail (settings)"}})
def login(body: LoginIn, request: Request, response: Response, session: SessionDep,
          settings: SettingsDep) -> LoginOut:
    address = request.client.host if request.client else "unknown"
    if not auth.attempt_allowed(session, body.email, address, settings):
        raise SurveyError(429, "login: too many failed attempts; try again in 15 minutes")
    researcher = auth.check_login(session, body.email, body.password, address,
                                  settings.secret_key)
    if researcher is None:
        raise SurveyError(401, "login: wrong e-mail or password")
    response.set_cookie(auth.RESEARCHER_COOKIE, auth.start_session(session, researcher, settings),
                        max_age=auth.SESSION_SECONDS, httponly=True, samesite="strict",
                        secure=settings.https, path="/")
    return LoginOut(email=researcher.email)


@router.post("/auth/logout", response_model=LogoutOut)
def logout(request: Request, response: Response, session: SessionDep,
           settings: SettingsDep) -> LogoutOut:
    """End this session on the server: the cookie, or any copy of it, is refused from now on."""
    auth.end_session(session, request.cookies.get(auth.RESEARCHER_COOKIE), settings.secret_key)
    response.delete_cookie(auth.RESEARCHER_COOKIE, path="/")
    return LogoutOut(logged_out=True)


def _json(body: bytes) -> Response:
    return Response(body, media_type="application/json")


@router.get("/agreement", response_model=AgreementReport)
async def agreement(session: SessionDep, _: ResearcherDep, ex: ExclusionsDep,
                    settings: SettingsDep, grain: GrainQuery = "option") -> Response:
    """Per scenario: choices with intervals, each policy's decision and agreement; across
    scenarios: Cohen's kappa per policy, majority matches, and the consensus among people
    (Fleiss' kappa, or Krippendorff's alpha where respondents answered different subsets)."""
    return _json(await report_json(session, settings, "agreement", {"ex": ex, "grain": grain}))


@router.get("/agreement/groups", response_model=GroupReport)
async def agreement_groups(session: SessionDep, _: ResearcherDep, ex: ExclusionsDep,
                           settings: SettingsDep, grain: GrainQuery = "option") -> Response:
    """Agreement with each policy by tier-1 group, with a chi-square test per policy and a
    `warning` where the samples are too small for it."""
    return _json(await report_json(session, settings, "groups", {"ex": ex, "grain": grain}))


@router.get("/agreement/activity", response_model=ActivityReport)
async def agreement_activity(session: SessionDep, _: ResearcherDep,
                             settings: SettingsDep) -> Response:
    """Completions per hour and the completion funnel."""
    return _json(await report_json(session, settings, "activity", {}))


@router.get("/agreement/training", response_model=TrainingReport)
async def agreement_training(session: SessionDep, _: ResearcherDep,
                             settings: SettingsDep) -> Response:
    """The study's Table 6 and the reward curves, per algorithm and training scenario."""
    return _json(await report_json(session, settings, "training", {}))


@router.get("/agreement/export.csv", response_class=StreamingResponse, response_model=None,
            responses=CSV_RESPONSE)
def export_csv(session: SessionDep, _: ResearcherDep,
               settings: SettingsDep) -> StreamingResponse:
    """Raw responses: every stored answer, one row each, no exclusions (the study bundle's
    answers.csv has the same columns, filtered by its exclusions), with tier-1 fields, the
    options in the order shown, the language answered in and every policy's decision (an
    option id)."""
    policies = q.policy_decisions(session, settings.data_dir)
    return StreamingResponse(csv_rows(session, policies), media_type="text/csv",
                             headers={"Content-Disposition": "attachment; filename=answers.csv"})


@router.get("/agreement/bundle.zip", response_class=Response, response_model=None,
            responses=ZIP_RESPONSE)
def export_bundle(session: SessionDep, _: ResearcherDep, ex: ExclusionsDep,
                  settings: SettingsDep) -> Response:
    """The study bundle: answers.csv and respondents.csv filtered by the exclusions given
    (the same as its agreement tables), catalog, policies and decisions, agreement tables, a
    manifest of the exclusions and what they kept and dropped, and a codebook of every file;
    all at option grain."""
    return Response(study_bundle(session, ex, settings.data_dir, study(settings)),
                    media_type="application/zip",
                    headers={"Content-Disposition": "attachment; filename=study-bundle.zip"})
