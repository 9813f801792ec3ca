"""Replay memories: sum-tree sampling matches priorities; terminals and truncations are stored
as the MDP says."""

import numpy as np
import pytest

from trainer.agents.replay import AccidentReplay, SumTree, UniformReplay


def test_sum_tree_total_and_lookup():
    tree = SumTree(5)
    tree.update(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 0.0]))
    assert tree.total == 10.0
    assert tree.find(np.array([0.5, 1.5, 3.5, 9.9])).tolist() == [0, 1, 2, 3]
    tree.update(np.array([1]), np.array([0.0]))
    assert tree.total == 8.0


def test_accident_replay_samples_in_proportion_to_severity():
    rng = np.random.default_rng(1234)
    replay = AccidentReplay(8, (1,), np.float32, rng, alpha=1.0, eps=0.0)
    rewards = [-1.0, -0.5, -0.2, -0.3, 0.0, -1.0, -0.05, -0.1]
    for i, r in enumerate(rewards):
        replay.add(np.array([i], np.float32), 0, r, np.array([i], np.float32), False)
    counts = np.zeros(8)
    draws = 4000
    for _ in range(draws // 100):
        batch = replay.sample(100)
        np.add.at(counts, batch.indices, 1)
    expected = np.abs(rewards) / np.abs(rewards).sum()
    observed = counts / counts.sum()
    # chi-square goodness of fit over the slots with non-zero priority
    mask = expected > 0
    chi2 = ((observed[mask] - expected[mask]) ** 2 / expected[mask] * draws).sum()
    assert chi2 < 24.3, f"chi2 {chi2:.1f} (7 dof, p=0.001 critical value 24.3)"
    assert counts[4] == 0, "a zero-priority transition is never replayed"


def test_alpha_flattens_priorities():
    rng = np.random.default_rng(0)
    replay = AccidentReplay(2, (1,), np.float32, rng, alpha=0.5, eps=0.0)
    replay.add(np.zeros(1), 0, -1.0, np.zeros(1), True)
    replay.add(np.zeros(1), 0, -0.25, np.zeros(1), False)
    assert replay.tree.get(np.array([0, 1])).tolist() == pytest.approx([1.0, 0.5])


def test_td_blend_updates_priorities():
    rng = np.random.default_rng(0)
    replay = AccidentReplay(2, (1,), np.float32, rng, alpha=1.0, eps=0.0, td_blend=0.5)
    replay.add(np.zeros(1), 0, 0.0, np.zeros(1), False)
    replay.add(np.zeros(1), 0, 0.0, np.zeros(1), False)
    replay.update_priorities(np.array([0]), np.array([2.0]))
    assert replay.tree.get(np.array([0, 1])).tolist() == pytest.approx([1.0, 0.0])


def test_importance_weights_are_normalised_and_off_by_default():
    rng = np.random.default_rng(0)
    off = AccidentReplay(4, (1,), np.float32, rng)
    on = AccidentReplay(4, (1,), np.float32, rng, beta=0.4)
    for r in (-1.0, -0.1, -0.5, -0.05):
        for replay in (off, on):
            replay.add(np.zeros(1), 0, r, np.zeros(1), False)
    assert np.all(off.sample(16).weights == 1.0)
    weights = on.sample(64).weights
    assert weights.max() == pytest.approx(1.0) and weights.min() < 1.0


def test_truncation_is_not_terminal():
    rng = np.random.default_rng(0)
    replay = UniformReplay(4, (1,), np.float32, rng)
    replay.add(np.zeros(1), 1, -1.0, np.ones(1), terminated=True)  # collision: absorbing
    replay.add(np.zeros(1), 1, 0.0, np.ones(1), terminated=False)  # 10 s time limit reached
    assert replay.terminals[:2].tolist() == [1.0, 0.0]


def test_ring_buffer_overwrites_oldest():
    rng = np.random.default_rng(0)
    replay = UniformReplay(3, (1,), np.float32, rng)
    for i in range(5):
        replay.add(np.array([i]), 0, float(i), np.array([i]), False)
    assert len(replay) == 3 and sorted(replay.rewards.tolist()) == [2.0, 3.0, 4.0]


def test_state_round_trip():
    rng = np.random.default_rng(0)
    replay = AccidentReplay(4, (2,), np.float32, rng)
    replay.add(np.ones(2), 2, -0.5, np.ones(2), True)
    copy = AccidentReplay(4, (2,), np.float32, np.random.default_rng(0))
    copy.load_state(replay.state())
    assert len(copy) == 1 and copy.tree.total == replay.tree.total
