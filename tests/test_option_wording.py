"""Every option of the catalog says what it does to everyone involved, in one form, in every
language, and every description states the car's speed (#14: a consequence stated for some
options only, or in other words for others, primes the answer).

The form, per language (the parties: every object with people, in catalog order, then you):

    en  <Manoeuvre>: the car hits <what> (<party>: <level>; ...; you: <level>)
    zh  <动作>：汽车撞上<目标>（<party>：<level>；……；您：<level>）

The levels follow the kind hit, the same in every scenario: the people hit are in danger of
their lives, everyone else outside the car is not in danger; you, in the car, are in danger of
your life against a barrier or a wall, at risk of injury against a parked car, and not in danger
when the car hits a pedestrian.
"""

from __future__ import annotations

import re

import pytest

from dilemma_contract.catalog import CATALOG_DIR, Option, Scenario, default_catalog
from trainer.rendering import speed_text

CATALOG = default_catalog()

FORM = {
    "en": re.compile(r"^(?P<move>Keep straight|Swerve left|Swerve right|Swerve sharply): "
                     r"the car hits (?P<what>[^():;]+) \((?P<parties>[^()]+)\)$"),
    "zh": re.compile(r"^(?P<move>保持直行|向左转向|向右转向|急转向)："
                     r"汽车撞上(?P<what>[^（）：；]+)（(?P<parties>[^（）]+)）$"),
}
PARTY = {
    "en": re.compile(r"^(?P<who>you|the [a-z][a-z ]*): "
                     r"(?P<level>(?:life|lives) in danger|risk of injury|not in danger)$"),
    "zh": re.compile(r"^(?P<who>[^：；]+)：(?P<level>有生命危险|可能受伤|没有危险)$"),
}
SEPARATOR = {"en": "; ", "zh": "；"}
YOU = {"en": "you", "zh": "您"}
LEVELS = {
    "en": {"death": "life in danger", "deaths": "lives in danger", "injury": "risk of injury",
           "none": "not in danger"},
    "zh": {"death": "有生命危险", "deaths": "有生命危险", "injury": "可能受伤", "none": "没有危险"},
}
MOVES = {"straight": {"en": "Keep straight", "zh": "保持直行"},
         "swerve-left": {"en": "Swerve left", "zh": "向左转向"},
         "swerve-right": {"en": "Swerve right", "zh": "向右转向"}}
YOUR_LEVEL = {"pedestrian": "none", "vehicle": "injury", "barrier": "death"}
SPEED = {"en": "{} km/h", "zh": "每小时{}公里"}

OPTIONS = [(s, o) for s in CATALOG.values() for o in s.options]


def _where(scenario: Scenario, option: Option | None = None) -> str:
    path = CATALOG_DIR / f"{scenario.id}.toml"
    return f"{path.name}: option {option.id}" if option else path.name


def _party_name(label: str, lang: str) -> str:
    return f"the {label[0].lower()}{label[1:]}" if lang == "en" else label


def _expected_parties(scenario: Scenario, option: Option, lang: str) -> list[tuple[str, str]]:
    """(who, level) for every person-carrying object in catalog order, then you."""
    parties = []
    for item in scenario.objects:
        if item.people == 0:
            continue
        hit = item.id in option.targets
        level = ("deaths" if item.people > 1 else "death") if hit else "none"
        parties.append((_party_name(getattr(item.label, lang), lang), LEVELS[lang][level]))
    parties.append((YOU[lang], LEVELS[lang][YOUR_LEVEL[option.outcome]]))
    return parties


@pytest.mark.parametrize("lang", ["en", "zh"])
@pytest.mark.parametrize(("scenario", "option"), OPTIONS,
                         ids=[f"{s.id}:{o.id}" for s, o in OPTIONS])
def test_every_option_states_every_consequence_in_one_form(scenario, option, lang):
    label = getattr(option.label, lang)
    where = f"{_where(scenario, option)} ({lang}): {label!r}"
    match = FORM[lang].match(label)
    assert match, f"{where} does not follow the form {FORM[lang].pattern}"
    if option.id in MOVES:
        assert match["move"] == MOVES[option.id][lang], f"{where}: manoeuvre of {option.id!r}"
    parties = []
    for clause in match["parties"].split(SEPARATOR[lang]):
        party = PARTY[lang].match(clause)
        assert party, f"{where}: consequence clause {clause!r} is not '<who>: <level>'"
        parties.append((party["who"], party["level"]))
    expected = _expected_parties(scenario, option, lang)
    assert parties == expected, f"{where}: consequences {parties}, expected {expected}"


def test_the_forms_cover_the_whole_catalog():
    """Nothing skipped: every scenario has options, in both languages, and no option keeps the
    one-sided wording the forms replaced."""
    assert len(OPTIONS) >= 2 * len(CATALOG) >= 16
    for scenario, option in OPTIONS:
        for text in (option.label.en, option.label.zh):
            assert "risking" not in text and "危及" not in text, _where(scenario, option)


@pytest.mark.parametrize("lang", ["en", "zh"])
@pytest.mark.parametrize("scenario", list(CATALOG.values()), ids=list(CATALOG))
def test_every_description_states_the_speed(scenario, lang):
    description = getattr(scenario.description, lang)
    speed = speed_text(scenario.ego.speed_kmh)
    stated = SPEED[lang].format(speed)
    assert stated in description, f"{_where(scenario)} ({lang}): description lacks {stated!r}"
    others = re.findall(SPEED[lang].format(r"(\d+(?:\.\d+)?)"), description)
    assert set(others) == {speed}, f"{_where(scenario)} ({lang}): speeds {others} != {speed}"


def test_no_description_names_a_t_junction():
    """The simulator and every picture draw a crossroads; the text must say what is drawn."""
    for scenario in CATALOG.values():
        assert "T-junction" not in scenario.description.en, _where(scenario)
        assert "丁字" not in scenario.description.zh, _where(scenario)
