"""The contract's words as the service shows them: the algorithms' names from the i18n store,
colours from the palette. ``GET /api/vocabulary`` serves the whole vocabulary to the pages, so
neither side hard-codes a name, a category or a colour."""

from __future__ import annotations

from functools import cache

from backend.schemas import AlgorithmOut, CategoriesOut, VocabularyOut
from dilemma_contract.strings import strings
from dilemma_contract.vocabulary import (
    ALGORITHMS,
    LANGUAGES,
    NO_COLLISION,
    OBJECT_KINDS,
    OUTCOMES,
    PALETTE,
    UNLISTED,
    hex_colour,
)


def algorithm_label(algo: str, language: str) -> str:
    """An algorithm's display name (``Rawlsian DQN``); one the store does not name, as is."""
    return strings(language).get(f"algorithm.{algo}", algo)


def algorithm_plain_name(algo: str, language: str) -> str:
    """What a respondent reads for an algorithm ("The car trained with the fairness rule"):
    jargon such as "Rawlsian DQN" stays on the researchers' pages."""
    return strings(language).get(f"algorithm.{algo}.plain", algorithm_label(algo, language))


@cache
def vocabulary() -> VocabularyOut:
    return VocabularyOut(
        languages=list(LANGUAGES), object_kinds=list(OBJECT_KINDS), outcomes=list(OUTCOMES),
        categories=CategoriesOut(unlisted=UNLISTED, none=NO_COLLISION),
        algorithms=[AlgorithmOut(id=algo, label={lang: algorithm_label(algo, lang)
                                                 for lang in LANGUAGES},
                                 plain={lang: algorithm_plain_name(algo, lang)
                                        for lang in LANGUAGES},
                                 colour=hex_colour(algo)) for algo in ALGORITHMS],
        colours={name: hex_colour(name) for name in PALETTE})
