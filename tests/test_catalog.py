"""The scenario catalog loads, covers the study's variations, and refuses malformed files."""

from pathlib import Path

import pytest

from trainer.catalog import CatalogError, default_catalog, get_scenario, load_catalog

JUNCTION = Path(__file__).parents[1] / "trainer" / "scenarios" / "junction.toml"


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
    broken = JUNCTION.read_text(encoding="utf-8").replace('target = "parked-car"',
                                                          'target = "bus"')
    with pytest.raises(CatalogError, match=r"options.*no object with id 'bus'"):
        load_catalog(_write(tmp_path, broken))


def test_option_outcome_must_match_its_target(tmp_path):
    broken = JUNCTION.read_text(encoding="utf-8").replace(
        'outcome = "vehicle"\ntarget = "parked-car"', 'outcome = "barrier"\ntarget = "parked-car"')
    with pytest.raises(CatalogError, match="is a vehicle"):
        load_catalog(_write(tmp_path, broken))


def test_not_toml_is_refused(tmp_path):
    with pytest.raises(CatalogError, match="not valid TOML"):
        load_catalog(_write(tmp_path, "id = [unclosed"))


def test_id_must_match_file_name(tmp_path):
    with pytest.raises(CatalogError, match="must match the file name"):
        load_catalog(_write(tmp_path, JUNCTION.read_text(encoding="utf-8"), "other.toml"))


def test_unknown_scenario_lists_known_ids():
    with pytest.raises(CatalogError, match=r"known: .*junction"):
        get_scenario("nowhere")
