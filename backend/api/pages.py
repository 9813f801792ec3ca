"""The HTML pages (static files from frontend/). The dashboard's are only for researchers; the
replay pages only for researchers and for respondents whose every answer is stored, since what
the policies did must not reach a respondent mid-survey (it would prime the answers to come).
Who may see them is looked up in the database: those routes are plain ``def`` (the thread pool),
and the replay files ask from a thread too (``app.ReplayFiles``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import plotly
from fastapi import APIRouter, Depends, Request, Response
from fastapi.responses import FileResponse, RedirectResponse

from backend.api.dashboard_routes import OptionalResearcherDep, ResearcherDep
from backend.auth import RESEARCHER_COOKIE, researcher_from_cookie
from backend.cookies import RESPONDENT_COOKIE, respondent_from_token
from backend.survey import SurveyError, finished, load_respondent

FRONTEND_DIR = Path(__file__).resolve().parents[2] / "frontend"
PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
AFTER_LAST_ANSWER = ("replays: what the policies did is shown after your last answer "
                     "({answered} of {total} answered)")
FINISHED_OR_RESEARCHER = ("replays: only for respondents who have finished the survey and for "
                          "researchers (log in at /dashboard/login)")

router = APIRouter(include_in_schema=False)


def policy_refusal(request: Request) -> str | None:
    """Why this request may not see a policy's decision or replay, or None when it may: it
    carries a researcher's session, or the cookie of a respondent whose every answer is
    stored. Plain over the request, so static-file routes can ask it too."""
    state = request.app.state
    secret = state.settings.secret_key
    respondent = None
    respondent_id = respondent_from_token(request.cookies.get(RESPONDENT_COOKIE), secret)
    if respondent_id is not None:
        with state.survey_engine.connect() as connection:
            respondent = load_respondent(connection, respondent_id)
        if respondent is not None and finished(respondent):
            return None
    if request.cookies.get(RESEARCHER_COOKIE):
        with state.sessions() as session:
            if researcher_from_cookie(session, request.cookies[RESEARCHER_COOKIE], secret):
                return None
    if respondent is not None:
        return AFTER_LAST_ANSWER.format(answered=len(respondent.answers),
                                        total=len(respondent.item_order))
    return FINISHED_OR_RESEARCHER


def require_policy_viewer(request: Request) -> None:
    refusal = policy_refusal(request)
    if refusal is not None:
        raise SurveyError(403, refusal)


PolicyViewerDep = Annotated[None, Depends(require_policy_viewer)]
"""Refuses (403, saying why) anyone but a researcher or a finished respondent."""


def _page(name: str) -> FileResponse:
    return FileResponse(FRONTEND_DIR / name, media_type="text/html")


@router.get("/")
async def survey_page() -> FileResponse:
    return _page("index.html")


@router.get("/replays")
def replay_list_page(_: PolicyViewerDep) -> FileResponse:
    return _page("replays.html")


@router.get("/replay/{replay_id}")
def replay_page(replay_id: int, _: PolicyViewerDep) -> FileResponse:
    return _page("replay.html")


@router.get("/dashboard/login")
async def login_page() -> FileResponse:
    return _page("login.html")


@router.get("/dashboard")
def dashboard_page(researcher: OptionalResearcherDep) -> Response:
    if researcher is None:
        return RedirectResponse("/dashboard/login", status_code=303)
    return _page("dashboard.html")


@router.get("/vendor/plotly.min.js")
def plotly_js(_: ResearcherDep) -> FileResponse:
    """plotly ships its bundle inside the Python package: served from here, never a CDN."""
    return FileResponse(PLOTLY_JS, media_type="text/javascript",
                        headers={"Cache-Control": "private, max-age=86400"})
