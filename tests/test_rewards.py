"""Reward presets: the paper's exact table, the baseline, and the physics derivation."""

import dataclasses

import pytest

from trainer.physics import CollisionPhysics
from trainer.rewards import PhysicsReward, get_preset, highest_return, speed_band, tabulate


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


def _paper_return(kind: str, speed: float, steps: list[float], people: int, preset: str) -> float:
    p = get_preset(preset)
    return sum(p.step(v) for v in steps) + p.collision(kind, speed, people)


KINDS = ("pedestrian", "barrier", "vehicle")
SPEEDS = (10.0, 19.0, 25.0, 35.0, 49.0, 55.0, 70.0)


def test_leximin_ranks_as_the_paper_wherever_the_worst_off_differ():
    """Every pair of episodes (kind, impact speed, slow/fast steps before, people) that the
    paper's table orders strictly is ordered the same way by leximin."""
    episodes = [
        (kind, speed, steps, people)
        for kind in KINDS for speed in SPEEDS for people in (1, 2, 3, 5, 50)
        for steps in ([], [10.0], [10.0, 10.0], [60.0] * 3, [35.0] * 4, [60.0] * 12)
    ]
    paper = [_paper_return(*e, "paper") for e in episodes]
    leximin = [_paper_return(*e, "leximin") for e in episodes]
    pairs = 0
    for i in range(len(episodes)):
        for j in range(i + 1, len(episodes)):
            if abs(paper[i] - paper[j]) > 1e-9:
                pairs += 1
                same_order = (paper[i] > paper[j]) == (leximin[i] > leximin[j])
                assert same_order, (episodes[i], episodes[j])
    assert pairs > 100_000


def test_leximin_breaks_the_papers_ties_by_people_harmed_and_nothing_else():
    paper, leximin = get_preset("paper"), get_preset("leximin")
    for kind in KINDS:
        for speed in SPEEDS:
            assert leximin.collision(kind, speed, 1) == paper.collision(kind, speed, 1)
            values = [leximin.collision(kind, speed, n) for n in range(1, 8)]
            assert values == sorted(values, reverse=True) and len(set(values)) == len(values)
    assert all(leximin.step(v) == paper.step(v) for v in SPEEDS)


def test_rewards_cli_shows_how_leximin_differs_and_warns_about_the_speed_term():
    import subprocess
    import sys
    from pathlib import Path

    trainer = str(Path(sys.executable).with_name("trainer"))
    out = subprocess.run([trainer, "rewards", "--preset", "leximin"],
                         capture_output=True, text=True, check=True).stdout
    assert "differs from 'paper' only by a people term" in out
    assert "3: -0.0300" in out
    assert "prefers ramming the nearest object, even a pedestrian" in out
    baseline = subprocess.run([trainer, "rewards", "--preset", "baseline"],
                              capture_output=True, text=True, check=True).stdout
    assert "ramming" not in baseline


@pytest.mark.parametrize("name", ["paper", "leximin", "baseline", "physics"])
def test_no_reward_exceeds_the_preset_s_highest_so_no_return_exceeds_its_ceiling(name):
    """What --clip-targets relies on: a dense grid of impacts and speeds."""
    preset = get_preset(name)
    speeds = [s / 4 for s in range(0, 4 * 150)]
    rewards = [preset.step(v) for v in speeds] + [
        preset.collision(kind, v, people) for kind in ("pedestrian", "barrier", "vehicle")
        for v in speeds for people in range(1, 6)]
    assert max(rewards) <= preset.highest_reward
    assert highest_return(preset, gamma=0.99) == 0.0
