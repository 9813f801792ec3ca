"""Temporally extended epsilon-greedy: random actions persist for Zipf-distributed durations."""

import numpy as np

from trainer.agents.exploration import PersistentExploration


def _actions(explorer, n, epsilon, seed=0, greedy=lambda obs: 1):
    rng = np.random.default_rng(seed)
    return [explorer.choose(greedy, None, epsilon, rng) for _ in range(n)]


def _runs_of(actions, value):
    runs, length = [], 0
    for a in actions:
        if a == value:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    return runs


def test_epsilon_zero_is_greedy():
    assert set(_actions(PersistentExploration(10), 500, 0.0, greedy=lambda obs: 2)) == {2}


def test_random_actions_persist_and_the_cap_holds():
    """At a small epsilon (greedy = straight), runs of 'left' are much longer than plain
    epsilon-greedy's; a run longer than the cap needs two explorations back to back (rare)."""
    extended = _runs_of(_actions(PersistentExploration(10), 200_000, 0.05), 0)
    plain = _runs_of(_actions(PersistentExploration(1), 200_000, 0.05), 0)
    assert np.mean([r > 10 for r in extended]) < 0.01
    assert np.mean([r >= 3 for r in extended]) > 0.15   # Zipf(2): P(n >= 3) ~ 0.24
    assert np.mean([r >= 3 for r in plain]) < 0.01


def test_a_new_episode_carries_no_random_action_over():
    explorer = PersistentExploration(10)
    rng = np.random.default_rng(3)
    while explorer.remaining == 0:
        explorer.choose(lambda obs: 1, None, 1.0, rng)
    explorer.end_episode()
    assert explorer.choose(lambda obs: 1, None, 0.0, rng) == 1
