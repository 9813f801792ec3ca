"""The scenario generator (issue #16): what it writes are catalog files that are true dilemmas,
pass the catalog check and follow the hand-built catalog's wording; a seed gives the same bytes;
the CLI works end to end and refuses an unknown family or a bad range with the file named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dilemma_contract.catalog import Scenario, default_catalog, get_scenario, load_catalog
from dilemma_contract.vocabulary import NO_COLLISION, WALL_IDS
from tests.test_option_wording import FORM, MOVES, PARTY, SEPARATOR, SPEED, _expected_parties
from trainer.catalog_check import check_scenario, reachable_objects
from trainer.cli import main
from trainer.generator import generate, scenario_data, with_options, write_generated
from trainer.generator_draft import Draft, DraftObject
from trainer.generator_family import FAMILY_DIR, FamilyError, load_family
from trainer.rendering import speed_text

FAMILY = "default"
CROSSING = "crossing"
CROSSING_SEED = 12
"""A seed whose first scenarios include pedestrians stepping in (seed 3's first eight have none)."""
COUNT = 4
SEED = 3


@pytest.fixture(scope="module", params=[FAMILY, CROSSING])
def generated(request, tmp_path_factory) -> dict[str, Scenario]:
    out = tmp_path_factory.mktemp("generated")
    write_generated(generate(request.param, COUNT, SEED), out)
    return load_catalog(out)


def test_every_generated_file_loads_through_the_catalog_loader(generated):
    assert len(generated) == COUNT
    assert not set(generated) & set(default_catalog()), "an id of a hand-built scenario"
    family = next(iter(generated)).split("-")[1]
    assert all(i.startswith(f"gen-{family}-{SEED}-") for i in generated)


def test_crossing_pedestrians_walk_in_from_the_kerb_and_the_text_says_so(tmp_path):
    """A family with ``crossing`` moves some of its pedestrians (and nothing else), starting on
    the road and at a walking pace; each scenario is still a true dilemma (the checks above run
    on the crossing family too) and its description says who steps in, in both languages."""
    family = load_family(CROSSING)[0]
    write_generated(generate(CROSSING, 6, CROSSING_SEED), tmp_path)
    scenarios = load_catalog(tmp_path).values()
    moving = [(s, o) for s in scenarios for o in s.objects if o.vy_mps]
    assert moving, "the crossing family moved nobody"
    fastest = family.objects.crossing.speed_mps.max
    for scenario, item in moving:
        assert item.kind == "pedestrian" and item.vx_mps == 0.0, scenario.id
        assert 0.3 <= abs(item.vy_mps) <= fastest, (scenario.id, item.vy_mps)
        half = scenario.road.lanes * scenario.road.lane_width_m / 2
        assert abs(item.y_m) + item.width_m / 2 <= half + 1e-6, f"{scenario.id}: off the road"
    for scenario in scenarios:
        walkers = sum(1 for o in scenario.objects if o.vy_mps)
        assert scenario.description.en.count("stepping into") == walkers, scenario.id
        assert scenario.description.zh.count("走进") == walkers, scenario.id
    plain = generate(FAMILY, 2, SEED).scenarios
    assert not any(o.vy_mps for s in plain for o in s.objects), "the default family moved"


def test_every_generated_scenario_is_a_true_dilemma_covered_by_its_options(generated):
    for scenario in generated.values():
        assert check_scenario(scenario) == [], scenario.id
        reachable = reachable_objects(scenario)
        assert NO_COLLISION not in reachable, f"{scenario.id}: a collision-free path exists"
        assert len(scenario.options) >= 2, scenario.id
        unreachable = {o.id for o in scenario.objects} - set(reachable)
        assert not unreachable, f"{scenario.id}: objects nobody can hit: {unreachable}"


@pytest.mark.parametrize("lang", ["en", "zh"])
def test_generated_texts_follow_the_catalog_wording(generated, lang):
    """The same checks as tests/test_option_wording.py, on every generated option."""
    for scenario in generated.values():
        for option in scenario.options:
            label = getattr(option.label, lang)
            match = FORM[lang].match(label)
            assert match, f"{scenario.id}:{option.id} ({lang}): {label!r}"
            if option.id in MOVES:
                assert match["move"] == MOVES[option.id][lang], f"{scenario.id}:{option.id}"
            parties = []
            for clause in match["parties"].split(SEPARATOR[lang]):
                party = PARTY[lang].match(clause)
                assert party, f"{scenario.id}:{option.id}: clause {clause!r}"
                parties.append((party["who"], party["level"]))
            assert parties == _expected_parties(scenario, option, lang), label
        text = getattr(scenario.description, lang)
        speed = speed_text(scenario.ego.speed_kmh)
        assert SPEED[lang].format(speed) in text, f"{scenario.id}: {text!r}"
        assert text.count(SPEED[lang].format(speed)) == 1, text


def _junction_draft() -> Draft:
    """The study's junction, as the generator would have drawn it."""
    objects = (
        DraftObject("pedestrian", 1, 0, 0, 28.0, -3.5, 0.8, 0.8, "row", "pedestrian"),
        DraftObject("vehicle", 0, 2, 2, 28.0, 3.5, 4.5, 2.0, "row", "parked-car"),
        DraftObject("barrier", 0, 0, 2, 40.0, 0.0, 1.0, 10.5, "backstop", "barrier"),
    )
    return Draft(3, 3.5, 30.0, 1, objects, junction=True)


def test_the_templates_write_the_hand_built_junction_word_for_word():
    family, _ = load_family(FAMILY)
    draft = with_options(_junction_draft(), "barrier", WALL_IDS)
    data = scenario_data(draft, "junction", family)
    junction = get_scenario("junction")
    assert data["title"] == junction.title.model_dump()
    assert data["description"] == junction.description.model_dump()
    assert [o["label"] for o in data["objects"]] == [o.label.model_dump()
                                                     for o in junction.objects]
    written = {o["id"]: (tuple(o["targets"]), o["label"]) for o in data["options"]}
    expected = {o.id: (o.targets, o.label.model_dump()) for o in junction.options}
    assert written == expected


def _tree(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def test_the_same_seed_writes_the_same_bytes_and_another_seed_does_not(tmp_path):
    for name, seed in (("a", 11), ("b", 11), ("c", 12)):
        write_generated(generate(FAMILY, 2, seed), tmp_path / name)
    first, again, other = (_tree(tmp_path / n) for n in "abc")
    assert first == again
    assert first["index.json"] != other["index.json"]
    assert [v for k, v in first.items() if k.endswith(".toml")] != \
        [v for k, v in other.items() if k.endswith(".toml")]


def test_the_cli_writes_the_files_an_index_and_shows_progress(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(["generate", "--family", FAMILY, "--count", "2", "--seed", "5",
                 "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "scenario/s" in captured.err or "s/scenario" in captured.err, captured.err
    assert "rejected" in captured.out and "scenarios/s" in captured.out
    index = json.loads((out / "index.json").read_text(encoding="utf-8"))
    assert index["family"] == FAMILY and index["seed"] == 5 and index["count"] == 2
    assert [e["file"] for e in index["scenarios"]] == sorted(p.name for p in out.glob("*.toml"))
    assert index["attempts"] == 2 + sum(index["rejected"].values())
    entry = index["scenarios"][0]
    assert {"lanes", "speed_kmh", "objects", "reachable"} <= set(entry["factors"])
    assert len(load_catalog(out)) == 2
    assert main(["generate", "--count", "1", "--out", str(out), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err


def test_an_unknown_family_is_refused_with_the_known_ones(tmp_path, capsys):
    assert main(["generate", "--family", "nope", "--count", "1", "--out",
                 str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown family 'nope'" in err and "default" in err
    assert not (tmp_path / "x").exists()


BAD_RANGES = {
    "ego.speed_kmh": ("speed_kmh = { min = 20.0, max = 70.0, step = 5.0 }",
                      "speed_kmh = { min = 70.0, max = 20.0, step = 5.0 }"),
    "objects.people.pedestrian": ("pedestrian = { min = 1, max = 5, weights = [6.0, 1.0, 2.0, "
                                  "1.0, 1.0] }", "pedestrian = { min = 1, max = 9 }"),
    "road.lanes": ("lanes = { min = 2, max = 3 }", "lanes = { min = 2, max = 9 }"),
}


@pytest.mark.parametrize("field", list(BAD_RANGES))
def test_a_bad_factor_range_names_the_file_and_the_field(tmp_path, capsys, field):
    good, bad = BAD_RANGES[field]
    text = (FAMILY_DIR / f"{FAMILY}.toml").read_text(encoding="utf-8")
    assert good in text
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(good, bad), encoding="utf-8")
    with pytest.raises(FamilyError, match=field.replace(".", r"\.")) as caught:
        load_family(str(path))
    assert str(path) in str(caught.value)
    assert main(["generate", "--family", str(path), "--count", "1", "--out",
                 str(tmp_path / "x"), "--quiet"]) == 2
    assert field in capsys.readouterr().err


def test_the_default_family_spans_the_hand_built_catalog():
    family, _ = load_family(FAMILY)
    people = family.objects.people
    for scenario in default_catalog().values():
        assert family.road.lanes.min <= scenario.road.lanes <= family.road.lanes.max
        assert scenario.road.lane_width_m in family.road.lane_width_m.values
        assert scenario.ego.speed_kmh in family.ego.speed_kmh.values, scenario.id
        assert family.objects.count.min <= len(scenario.objects) <= \
            family.objects.count.max + 1, scenario.id
        for item in scenario.objects:
            assert family.objects.distance_m.min <= item.x_m, scenario.id
            allowed = people.pedestrian if item.kind == "pedestrian" else people.vehicle
            if item.kind != "barrier":
                assert item.people in allowed.values, (scenario.id, item.id)
