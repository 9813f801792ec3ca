"""Every display string, in every language, in one store (``i18n/<language>.json``): the survey
pages, the replay and results pages and the 3D replays' labels read the same files."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from dilemma_contract.vocabulary import LANGUAGES

I18N_DIR = Path(__file__).with_name("i18n")


@cache
def strings(language: str) -> dict[str, str]:
    """key -> text in ``language`` (one of ``LANGUAGES``)."""
    if language not in LANGUAGES:
        raise ValueError(f"language: {language!r} is not one of {', '.join(LANGUAGES)}")
    return json.loads((I18N_DIR / f"{language}.json").read_text(encoding="utf-8"))
