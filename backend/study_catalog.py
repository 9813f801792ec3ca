"""The scenarios of this study: the hand-built catalog, the generated set imported with the
trainer's publication, or both (``STUDY_ITEMS``), and the survey's items made of them.

Two views, on purpose:

- ``known_scenarios``: every scenario the service can describe (the catalog and the imported
  generated set, whatever the study asks): imports, replays, exports and the results of a
  respondent asked under an earlier setting read it;
- ``study``: the scenarios respondents are asked now, with the attention check; a dilemma
  outside it is "retired" for a respondent who was given it (``backend.survey``: skipped).

Both follow the imported publication (a new import is seen on the next request, by every
worker) and are built once per version of it: the survey asks on every request.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from backend.publication import current_publication
from backend.settings import Settings
from backend.survey import Item, survey_items
from dilemma_contract.catalog import Scenario, default_catalog

_CACHE_SIZE = 8
"""Studies kept built (a few settings or publications over a process's life)."""


@dataclass(frozen=True)
class Study:
    """The study's scenarios and items as of one publication."""

    item_set: str
    """``catalog``, ``generated`` or ``both`` (the setting it was built for)."""
    version: tuple
    """Changes whenever the scenarios may have: the setting, the catalog, the generated set."""
    scenarios: dict[str, Scenario]
    items: dict[str, Item]
    """The scenarios' items plus the attention check, as the survey asks them."""
    dilemmas_per_respondent: int
    """How many dilemmas one respondent is asked (0: all; the attention check on top)."""


_studies: dict[tuple, tuple[dict[str, Scenario], Study]] = {}
"""key -> (the catalog it was built from, kept alive so its id in the key is never reused;
the study)."""


def hand_built() -> dict[str, Scenario]:
    """The shipped catalog (one place to read it, so a test can stand another in)."""
    return default_catalog()


def _generated(data_dir: Path) -> tuple[str | None, Mapping[str, Scenario]]:
    """The imported generated set's digest and scenarios (read-only: the cached publication's
    own; nothing is copied on the survey's hot path)."""
    publication = current_publication(data_dir)
    if publication is None or not publication.scenarios:
        return None, {}
    return publication.generated, publication.scenarios


def known_version(data_dir: Path) -> tuple:
    """Changes whenever ``known_scenarios`` may have (for caches of what is built from it)."""
    return id(hand_built()), _generated(data_dir)[0]


def known_scenarios(data_dir: Path) -> dict[str, Scenario]:
    """Every scenario the service knows: the hand-built catalog, then the imported publication's
    generated ones (their ids never clash: the publication is refused otherwise)."""
    return {**hand_built(), **_generated(data_dir)[1]}


def study(settings: Settings) -> Study:
    """The study as the settings and the imported publication make it now."""
    catalog = hand_built()
    digest, generated = _generated(settings.data_dir)
    key = (settings.study_items, id(catalog), digest, settings.dilemmas_per_respondent)
    cached = _studies.get(key)
    if cached is not None:
        return cached[1]
    scenarios = {"catalog": catalog, "generated": generated,
                 "both": {**catalog, **generated}}[settings.study_items]
    built = Study(settings.study_items, key, dict(scenarios), survey_items(scenarios),
                  settings.dilemmas_per_respondent)
    if len(_studies) >= _CACHE_SIZE:
        _studies.clear()
    _studies[key] = (catalog, built)
    return built


def hand_built_study() -> Study:
    """The study of the default settings: every hand-built dilemma, to every respondent."""
    catalog = hand_built()
    return Study("catalog", ("catalog", id(catalog), None, 0), dict(catalog),
                 survey_items(catalog), 0)


def describe(current: Study) -> str:
    """The study's item set in words, for the researchers' dashboard."""
    sets = {"catalog": "the hand-built catalog", "generated": "the generated set",
            "both": "the hand-built catalog and the generated set"}
    total = len(current.scenarios)
    per = current.dilemmas_per_respondent
    each = f"{per} of them, drawn at random," if 0 < per < total else "all of them"
    return (f"{total} dilemmas from {sets[current.item_set]}; each respondent answers {each} "
            "and the attention check")
