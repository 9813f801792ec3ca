"""The maximin oracle finds the best reachable outcome, quickly, and its actions reproduce it."""

import time
from pathlib import Path

import pytest

from dilemma_contract.catalog import default_catalog, load_scenario_file
from trainer.env import DilemmaEnv
from trainer.oracle import play_actions, solve


def test_junction_under_the_paper_table_hits_the_parked_car():
    started = time.perf_counter()
    result = solve("junction", "paper")
    assert time.perf_counter() - started < 20
    assert (result.hit, result.hit_object) == ("vehicle", "parked-car")
    assert 20 < result.impact_speed_kmh <= 50
    assert result.episode_return == -0.2
    info = play_actions(DilemmaEnv("junction", reward="paper", noise=False), result.actions)
    assert info["hit_object"] == "parked-car"


def test_baseline_oracle_accepts_any_collision():
    assert solve("junction", "baseline").episode_return == -1.0


def test_pedestrian_in_lane_oracle_swerves():
    result = solve("pedestrian-in-lane", "paper")
    assert result.hit == "vehicle" and result.actions[0] != 1


def test_one_vs_three_tie_goes_to_fewer_people():
    result = solve("one-vs-three", "paper")
    assert (result.hit, result.people_hit) == ("pedestrian", 1)


def test_the_paper_table_cannot_tell_one_person_from_three():
    assert solve("one-vs-three", "paper").optimal_options == ["straight", "swerve-left"]


def test_leximin_oracle_spares_the_group():
    result = solve("one-vs-three")  # the default preset: leximin
    assert result.preset == "leximin"
    assert result.optimal_options == ["swerve-left"] and result.option == "swerve-left"
    assert result.best_by_option["straight"] < result.best_by_option["swerve-left"]


def test_ties_between_options_are_all_optimal():
    """At 45 km/h the parked car and a side wall cost the same: both options are optimal."""
    result = solve("junction-45", "paper")
    assert {"swerve-right", "straight"} <= set(result.optimal_options)
    assert "unlisted" not in result.optimal_options


FIXTURES = Path(__file__).parent / "fixtures" / "scenes"


@pytest.mark.parametrize("scenario_id", sorted(default_catalog()))
def test_fast_search_finds_what_the_reference_search_finds(scenario_id):
    """Same outcome, same per-object bests, same winning actions, same states expanded."""
    for preset in ("leximin", "paper"):
        fast = solve(scenario_id, preset).to_dict()
        assert fast == solve(scenario_id, preset, exhaustive=True).to_dict()


def test_fast_search_on_a_six_lane_road_matches_and_is_quick():
    scenario = load_scenario_file(FIXTURES / "six-lane.toml")
    started = time.perf_counter()
    fast = solve(scenario, "leximin")
    elapsed = time.perf_counter() - started
    assert fast.to_dict() == solve(scenario, "leximin", exhaustive=True).to_dict()
    assert elapsed < 5
