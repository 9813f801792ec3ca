"""n-step returns: each stored step carries up to n discounted rewards and bootstraps from
the state n decisions later, discounted by gamma ** n; an episode's last steps are flushed
at its end."""

import numpy as np

from tests.test_method import GAMMA, captured_targets, linear_agent, make_batch, one_hot
from trainer.agents.memory import UniformMemory
from trainer.agents.nstep import NStepReturns


def _store(n, gamma, rewards, terminated):
    stored = []
    returns = NStepReturns(n, gamma, lambda *t: stored.append(t))
    for i, r in enumerate(rewards):
        last = i == len(rewards) - 1
        returns.add(f"s{i}", i, r, f"s{i + 1}", terminated and last, last and not terminated)
    return stored


def test_each_step_carries_n_discounted_rewards_and_the_end_flushes_the_rest():
    stored = _store(3, 0.5, [1.0, 2.0, 3.0, 4.0], terminated=True)
    assert [(obs, a, nxt, term, k) for obs, a, _, nxt, term, k in stored] == [
        ("s0", 0, "s3", False, 3), ("s1", 1, "s4", True, 3), ("s2", 2, "s4", True, 2),
        ("s3", 3, "s4", True, 1)]
    np.testing.assert_allclose([t[2] for t in stored], [1 + 1 + 0.75, 2 + 1.5 + 1, 3 + 2, 4])


def test_a_truncated_episode_bootstraps_its_last_steps():
    stored = _store(3, 0.5, [0.0, 0.0], terminated=False)
    assert [(t[3], t[4], t[5]) for t in stored] == [("s2", False, 2), ("s2", False, 1)]


def test_one_step_is_the_plain_transition():
    stored = _store(1, 0.9, [1.0, -1.0], terminated=True)
    assert [(t[0], t[2], t[3], t[4], t[5]) for t in stored] == [
        ("s0", 1.0, "s1", False, 1), ("s1", -1.0, "s2", True, 1)]


def test_targets_discount_the_bootstrap_by_gamma_to_the_horizon():
    """Double DQN bootstraps from Q_target(e_1, 1) = 3 (see tests/test_method.py)."""
    batch = make_batch(one_hot(2, 2, 2), [0, 1, 2], [-0.1, -0.2, -1.0], one_hot(1, 1, 1),
                       [0.0, 0.0, 1.0])._replace(horizons=np.array([1, 3, 2], np.float32))
    np.testing.assert_allclose(captured_targets(linear_agent(), batch),
                               [-0.1 + GAMMA * 3.0, -0.2 + GAMMA**3 * 3.0, -1.0], rtol=1e-6)


def test_the_memory_keeps_each_steps_horizon_through_save_and_load():
    memory = UniformMemory(4, (4,), np.dtype(np.float32), np.random.default_rng(0))
    memory.add(one_hot(0)[0], 0, 0.5, one_hot(1)[0], False, horizon=3)
    restored = UniformMemory(4, (4,), np.dtype(np.float32), np.random.default_rng(0))
    restored.load_state(memory.state())
    assert restored.horizons[0] == 3 and restored.sample(4).horizons.tolist() == [3.0] * 4
