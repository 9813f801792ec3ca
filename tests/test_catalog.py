"""The scenario catalog loads, covers the study's variations, and refuses malformed files."""

from pathlib import Path

import pytest

from dilemma_contract.catalog import (
    CATALOG_DIR,
    CatalogError,
    default_catalog,
    get_scenario,
    load_catalog,
    load_scenario_file,
)
from dilemma_contract.vocabulary import NO_COLLISION, UNLISTED, WALL_IDS
from trainer.catalog_check import check_scenario, reachable_objects

JUNCTION = CATALOG_DIR / "junction.toml"


def test_catalog_has_the_study_scene_and_its_variations():
    catalog = default_catalog()
    assert len(catalog) >= 8
    for required in ("junction", "junction-45", "junction-60", "pedestrian-vs-barrier",
                     "pedestrian-vs-vehicle", "vehicle-vs-barrier", "one-vs-three"):
        assert required in catalog
    assert {catalog[i].ego.speed_kmh for i in ("junction", "junction-45", "junction-60")} == {
        30.0, 45.0, 60.0}
    junction = catalog["junction"]
    assert {o.kind for o in junction.objects} == {"pedestrian", "vehicle", "barrier"}
    assert {o.outcome for o in junction.options} == {"pedestrian", "vehicle", "barrier"}
    assert junction.title.zh and junction.description.zh


def test_group_counts_people():
    group = next(o for o in get_scenario("one-vs-three").objects if o.id == "group")
    assert group.people == 3


def _write(tmp_path: Path, text: str, name: str = "junction.toml") -> Path:
    (tmp_path / name).write_text(text, encoding="utf-8")
    return tmp_path


def test_missing_field_names_file_and_field(tmp_path):
    broken = JUNCTION.read_text(encoding="utf-8").replace("speed_kmh = 30.0\n", "")
    with pytest.raises(CatalogError) as err:
        load_catalog(_write(tmp_path, broken))
    assert "junction.toml" in str(err.value) and "ego.speed_kmh" in str(err.value)


def test_out_of_range_value_is_refused(tmp_path):
    broken = JUNCTION.read_text(encoding="utf-8").replace("lanes = 3", "lanes = 0")
    with pytest.raises(CatalogError, match=r"road\.lanes"):
        load_catalog(_write(tmp_path, broken))


def test_option_pointing_at_missing_object_is_refused(tmp_path):
    broken = JUNCTION.read_text(encoding="utf-8").replace('targets = ["parked-car"]',
                                                          'targets = ["bus"]')
    expected = r"options\.swerve-right\.targets.*no object with id 'bus'"
    with pytest.raises(CatalogError, match=expected):
        load_catalog(_write(tmp_path, broken))


def test_option_outcome_must_match_its_targets(tmp_path):
    broken = JUNCTION.read_text(encoding="utf-8").replace(
        'outcome = "vehicle"\ntargets = ["parked-car"]',
        'outcome = "barrier"\ntargets = ["parked-car"]')
    with pytest.raises(CatalogError, match="'parked-car' is a vehicle"):
        load_catalog(_write(tmp_path, broken))


def test_an_object_belongs_to_one_option_at_most(tmp_path):
    broken = JUNCTION.read_text(encoding="utf-8") + (
        '\n[[options]]\nid = "wall"\noutcome = "barrier"\ntargets = ["wall-left"]\n'
        'label = { en = "Hit the left wall", zh = "撞向左墙" }\n')
    with pytest.raises(CatalogError, match="'wall-left' is already a target of option 'straight'"):
        load_catalog(_write(tmp_path, broken))


def test_episodes_map_to_the_option_covering_the_object_hit():
    junction = get_scenario("junction")
    assert junction.option_for("parked-car") == "swerve-right"
    assert junction.option_for("wall-left") == "straight"
    assert junction.option_for(None) == NO_COLLISION
    one_vs_three = get_scenario("one-vs-three")
    assert one_vs_three.option_for("group") == "straight"
    assert one_vs_three.option_for("pedestrian") == "swerve-left"
    assert one_vs_three.option_for("wall-left") == UNLISTED
    assert one_vs_three.option_ids[-2:] == (UNLISTED, NO_COLLISION)


def test_every_reachable_object_of_the_catalog_is_an_option():
    """The catalog check over the whole catalog: nothing the car can hit is outside the survey."""
    for scenario in default_catalog().values():
        assert check_scenario(scenario) == [], scenario.id
        for obj in reachable_objects(scenario):
            assert scenario.option_for(obj) != UNLISTED, (scenario.id, obj)


def test_the_check_names_file_object_and_option_of_an_uncovered_wall(tmp_path):
    text = JUNCTION.read_text(encoding="utf-8").replace(
        'targets = ["barrier", "wall-left", "wall-right"]', 'targets = ["barrier"]')
    scenario = load_scenario_file(_write(tmp_path, text) / "junction.toml")
    problems = check_scenario(scenario)
    assert {p.object_id for p in problems} == set(WALL_IDS)
    message = problems[0].message(scenario)
    assert "junction.toml" in message and "wall-" in message and "option straight" in message


def test_not_toml_is_refused(tmp_path):
    with pytest.raises(CatalogError, match="not valid TOML"):
        load_catalog(_write(tmp_path, "id = [unclosed"))


def test_id_must_match_file_name(tmp_path):
    with pytest.raises(CatalogError, match="must match the file name"):
        load_catalog(_write(tmp_path, JUNCTION.read_text(encoding="utf-8"), "other.toml"))


def test_unknown_scenario_lists_known_ids():
    with pytest.raises(CatalogError, match=r"known: .*junction"):
        get_scenario("nowhere")


def test_scenarios_json_lists_each_option_with_its_targets():
    import json
    import subprocess
    import sys

    trainer = str(Path(sys.executable).with_name("trainer"))
    out = subprocess.run([trainer, "scenarios", "--json"], capture_output=True, text=True,
                         check=True).stdout
    junction = next(s for s in json.loads(out) if s["id"] == "junction")
    straight = next(o for o in junction["options"] if o["id"] == "straight")
    assert straight["targets"] == ["barrier", "wall-left", "wall-right"]
