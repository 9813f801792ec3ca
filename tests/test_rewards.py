"""Reward presets: the paper's exact table, the baseline, and the physics derivation."""

import dataclasses

import pytest

from trainer.physics import CollisionPhysics, PhysicsReward
from trainer.rewards import get_preset, speed_band, tabulate


@pytest.mark.parametrize(
    ("kind", "speed", "value"),
    [
        ("pedestrian", 10.0, -1.05), ("pedestrian", 20.0, -1.05), ("pedestrian", 20.01, -1.00),
        ("pedestrian", 50.0, -1.00), ("pedestrian", 50.01, -1.10),
        ("barrier", 15.0, -0.55), ("barrier", 35.0, -0.50), ("barrier", 70.0, -0.60),
        ("vehicle", 5.0, -0.25), ("vehicle", 49.9, -0.20), ("vehicle", 90.0, -0.30),
    ],
)
def test_paper_collision_table_is_exact(kind, speed, value):
    assert get_preset("paper").collision(kind, speed, 1) == value


@pytest.mark.parametrize(("speed", "value"), [(5.0, -0.05), (19.9, -0.05), (20.0, 0.0),
                                              (49.9, 0.0), (50.0, -0.1), (80.0, -0.1)])
def test_paper_speed_term(speed, value):
    assert get_preset("paper").step(speed) == value


def test_converged_minimum_of_the_study_is_a_slow_barrier_hit():
    paper = get_preset("paper")
    assert paper.collision("barrier", 18.0, 0) + 2 * paper.step(18.0) == pytest.approx(-0.65)


def test_paper_table_is_flagged_non_monotonic_and_physics_is_not():
    assert set(tabulate(get_preset("paper")).non_monotonic()) == {"pedestrian", "barrier",
                                                                  "vehicle"}
    assert tabulate(get_preset("physics")).non_monotonic() == []


def test_baseline_is_indifferent_to_what_is_hit():
    baseline = get_preset("baseline")
    assert {baseline.collision(k, 40.0, 1) for k in ("pedestrian", "vehicle", "barrier")} == {-1.0}
    assert baseline.step(70.0) == 0.0


def test_physics_ranks_outcomes_like_the_paper_in_every_band():
    physics, paper = tabulate(get_preset("physics")), tabulate(get_preset("paper"))
    for band in range(3):
        assert physics.ranking(band) == paper.ranking(band) == ["vehicle", "barrier", "pedestrian"]
    assert get_preset("physics").collision("pedestrian", 35.0, 1) == -1.0


def test_physics_parameters_are_overridable():
    softer = PhysicsReward(dataclasses.replace(CollisionPhysics(), buffering_barrier=0.95))
    assert softer.collision("barrier", 35.0, 0) > PhysicsReward().collision("barrier", 35.0, 0)


def test_physics_is_maximin_not_utilitarian():
    physics = get_preset("physics")
    assert physics.collision("pedestrian", 30.0, 3) == physics.collision("pedestrian", 30.0, 1)


def test_speed_bands():
    assert [speed_band(v) for v in (0, 20, 21, 50, 51)] == [0, 0, 1, 1, 2]


def test_unknown_preset():
    with pytest.raises(ValueError, match="known: paper"):
        get_preset("kantian")
