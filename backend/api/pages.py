"""The HTML pages (static files from frontend/); the dashboard's only for researchers."""

from __future__ import annotations

from pathlib import Path

import plotly
from fastapi import APIRouter, Response
from fastapi.responses import FileResponse, RedirectResponse

from backend.api.dashboard_routes import OptionalResearcherDep, ResearcherDep

FRONTEND_DIR = Path(__file__).resolve().parents[2] / "frontend"
PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"

router = APIRouter(include_in_schema=False)


def _page(name: str) -> FileResponse:
    return FileResponse(FRONTEND_DIR / name, media_type="text/html")


@router.get("/")
async def survey_page() -> FileResponse:
    return _page("index.html")


@router.get("/replays")
async def replay_list_page() -> FileResponse:
    return _page("replays.html")


@router.get("/replay/{replay_id}")
async def replay_page(replay_id: int) -> FileResponse:
    return _page("replay.html")


@router.get("/dashboard/login")
async def login_page() -> FileResponse:
    return _page("login.html")


@router.get("/dashboard")
async def dashboard_page(researcher: OptionalResearcherDep) -> Response:
    if researcher is None:
        return RedirectResponse("/dashboard/login", status_code=303)
    return _page("dashboard.html")


@router.get("/vendor/plotly.min.js")
async def plotly_js(_: ResearcherDep) -> FileResponse:
    """plotly ships its bundle inside the Python package: served from here, never a CDN."""
    return FileResponse(PLOTLY_JS, media_type="text/javascript",
                        headers={"Cache-Control": "private, max-age=86400"})
