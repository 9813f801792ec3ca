"""``GET /api/vocabulary``: the words, categories and colours both sides share (public)."""

from __future__ import annotations

from fastapi import APIRouter

from backend.schemas import VocabularyOut
from backend.vocabulary import vocabulary

router = APIRouter(prefix="/api", tags=["catalog"])


@router.get("/vocabulary", response_model=VocabularyOut)
async def get_vocabulary() -> VocabularyOut:
    """Languages, object kinds, outcomes, the ``unlisted``/``none`` categories, the algorithms
    with their names in every language and their colours, and the whole palette."""
    return vocabulary()
