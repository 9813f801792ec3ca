"""The method, pinned: proportional sampling on the sum tree, accident priorities, importance
weights, the memory's round trip through a resume, and the DQN targets and loss.

Every sampling check compares empirical frequencies with the exact probabilities p_i / sum(p)
through ``assert_proportional`` (a chi-square goodness-of-fit test plus a per-slot deviation
bound, both derived from the number of draws).
"""

import numpy as np
import pytest
import torch
from scipy import stats
from torch.nn import functional as F

from dilemma_contract.training_config import TrainConfig
from trainer.agents.dqn import DQNAgent
from trainer.agents.memory import AccidentMemory, Batch, SumTree, UniformMemory
from trainer.checkpoints import load_arrays, save_arrays
from trainer.training import Trainer

ALPHA, EPS = 0.6, 0.01
OBS_SHAPE = (2,)
CHI2_MIN_P = 1e-6
"""Reject proportional sampling when the chi-square p-value falls below this. The seeds are
fixed, so a pass is deterministic; the margin is there so a harmless change of draw order does
not flip it."""
SIGMAS = 5.0
"""Largest allowed deviation of a slot's frequency from p_i, in binomial standard deviations
sqrt(p_i (1 - p_i) / n)."""


def assert_proportional(counts: np.ndarray, priorities: np.ndarray) -> None:
    """Empirical frequencies match p_i / sum(p): chi-square p-value >= CHI2_MIN_P and, for every
    slot, |f_i - p_i| <= SIGMAS * sqrt(p_i (1 - p_i) / n). Both assume independent draws; the
    stratified sampler's draws vary less than that, so the bounds are conservative for it."""
    counts = np.asarray(counts, dtype=np.float64)
    expected = np.asarray(priorities, dtype=np.float64) / np.sum(priorities)
    n = counts.sum()
    assert counts[expected == 0].sum() == 0, "a zero-priority slot was sampled"
    live = expected > 0
    f_exp = n * expected[live]
    _, p_value = stats.chisquare(counts[live], f_exp * (n / f_exp.sum()))  # sums equal exactly
    deviation = np.abs(counts[live] / n - expected[live])
    bound = SIGMAS * np.sqrt(expected[live] * (1 - expected[live]) / n)
    assert p_value >= CHI2_MIN_P, (p_value, counts / n, expected)
    assert np.all(deviation <= bound), (deviation, bound)


def tree_counts(tree: SumTree, draws: int, slots: int, seed: int = 0) -> np.ndarray:
    values = np.random.default_rng(seed).uniform(0.0, tree.total, size=draws)
    return np.bincount(tree.find(values), minlength=slots)


def sample_counts(memory: UniformMemory, calls: int, batch: int = 100) -> np.ndarray:
    counts = np.zeros(memory.capacity, dtype=np.int64)
    for _ in range(calls):
        counts += np.bincount(memory.sample(batch).indices, minlength=memory.capacity)
    return counts


def severity(reward: float) -> float:
    return (abs(reward) + EPS) ** ALPHA


def accident_memory(capacity: int, seed: int = 0, **kwargs) -> AccidentMemory:
    return AccidentMemory(capacity, OBS_SHAPE, np.dtype(np.float32), np.random.default_rng(seed),
                          alpha=ALPHA, eps=EPS, **kwargs)


def fill(memory: UniformMemory, rewards, terminated=None) -> list[int]:
    """Store one transition per reward; each observation names its transition (obs[0] = i)."""
    slots = []
    for i, reward in enumerate(rewards):
        obs = np.array([i, 0.0], dtype=np.float32)
        done = bool(terminated[i]) if terminated is not None else reward < -0.1
        slots.append(memory.add(obs, i % 3, reward, obs + 1, done))
    return slots


# -- the sum tree ------------------------------------------------------------------------------

def test_sum_tree_samples_in_proportion_to_priorities():
    """200,000 independent uniform prefix sums over 8 leaves of known priority."""
    priorities = np.array([1.0, 2.0, 0.5, 4.0, 0.25, 3.0, 1.5, 0.75])
    tree = SumTree(8)
    tree.update(np.arange(8), priorities)
    assert tree.total == pytest.approx(priorities.sum())
    assert_proportional(tree_counts(tree, 200_000, 8), priorities)


def test_sum_tree_follows_priority_updates():
    """Priorities changed after insertion (one raised tenfold, one dropped to zero, one slot
    updated twice in one call: the last value wins) are what the tree then samples by."""
    priorities = np.array([1.0, 2.0, 0.5, 4.0, 0.25, 3.0, 1.5, 0.75])
    tree = SumTree(8)
    tree.update(np.arange(8), priorities)
    tree.update(np.array([2, 3, 6, 6]), np.array([5.0, 0.0, 9.0, 0.1]))
    priorities[[2, 3, 6]] = [5.0, 0.0, 0.1]
    assert tree.total == pytest.approx(priorities.sum())
    np.testing.assert_allclose(tree.get(np.arange(8)), priorities)
    assert_proportional(tree_counts(tree, 200_000, 8, seed=1), priorities)


def test_sum_tree_with_a_capacity_that_is_not_a_power_of_two():
    """Capacity 5 rounds up to 8 leaves; the 3 padding leaves hold nothing and are never found."""
    priorities = np.array([0.3, 1.0, 0.1, 2.5, 0.7])
    tree = SumTree(5)
    assert tree.leaves == 8
    tree.update(np.arange(5), priorities)
    counts = tree_counts(tree, 200_000, 8, seed=2)
    assert counts[5:].sum() == 0
    assert_proportional(counts[:5], priorities)


def test_sum_tree_finds_the_leaf_of_each_prefix_sum():
    """Boundaries exactly: a value equal to a cumulative sum belongs to the leaf it closes."""
    tree = SumTree(4)
    tree.update(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
    found = tree.find(np.array([0.0, 0.5, 1.0, 1.01, 3.0, 3.5, 6.0, 6.01, 9.99]))
    np.testing.assert_array_equal(found, [0, 0, 0, 1, 1, 2, 2, 3, 3])


# -- prioritized accident replay (the accident memory): sampling -----------------------------

def test_accident_memory_samples_in_proportion_to_accident_severity():
    """The memory's own (stratified) sampler over a part-filled, non-power-of-two memory of
    capacity 7: 2,000 minibatches of 100, frequencies against (|r| + eps)^alpha."""
    rewards = [0.0, -0.05, -1.0, -0.2, -0.55]
    memory = accident_memory(7)
    fill(memory, rewards)
    counts = sample_counts(memory, 2_000)
    assert counts[len(rewards):].sum() == 0, "sampled a slot that holds nothing yet"
    assert_proportional(counts[: len(rewards)], [severity(r) for r in rewards])


def test_accident_memory_ring_buffer_overwrites_slots_and_their_priorities():
    """Capacity 5, 8 transitions: slots 0-2 now hold transitions 5-7, with their priorities;
    the tree holds exactly the current contents and samples by them."""
    rewards = [-1.0, -1.0, -1.0, -0.2, -0.05, 0.0, -0.55, -0.05]
    memory = accident_memory(5, seed=3)
    slots = fill(memory, rewards)
    assert slots == [0, 1, 2, 3, 4, 0, 1, 2]
    assert len(memory) == 5 and memory.position == 3
    current = [rewards[5], rewards[6], rewards[7], rewards[3], rewards[4]]
    np.testing.assert_array_equal(memory.rewards, np.float32(current))
    np.testing.assert_array_equal(memory.observations[:, 0], [5, 6, 7, 3, 4])
    priorities = np.array([severity(r) for r in memory.rewards])
    np.testing.assert_allclose(memory.tree.get(np.arange(5)), priorities, rtol=1e-6)
    assert memory.tree.total == pytest.approx(priorities.sum())
    assert_proportional(sample_counts(memory, 2_000), priorities)


def test_uniform_memory_samples_every_slot_equally():
    memory = UniformMemory(6, OBS_SHAPE, np.dtype(np.float32), np.random.default_rng(4))
    fill(memory, [0.0, -1.0, -0.05, -0.2, -0.55, 0.0])
    assert_proportional(sample_counts(memory, 1_000), np.ones(6))


# -- prioritized accident replay (the accident memory): priorities ---------------------------

def test_new_transition_priority_is_its_severity_fixed_at_insertion():
    """(|r| + eps)^alpha at insertion, not the memory's maximum priority: a mild step stored
    after a pedestrian hit keeps its own small priority. Without a TD blend, TD errors do not
    move it."""
    memory = accident_memory(8)
    rewards = [-1.05, 0.0, -0.05, -0.2, -0.55, -0.1]
    slots = fill(memory, rewards)
    expected = np.array([severity(r) for r in rewards])
    np.testing.assert_allclose(memory.tree.get(slots), expected, rtol=1e-6)
    memory.update_priorities(np.array(slots), np.full(len(slots), 7.0))
    np.testing.assert_allclose(memory.tree.get(slots), expected, rtol=1e-6)


@pytest.mark.parametrize("blend", [0.25, 0.5, 1.0])
def test_td_blend_mixes_the_td_error_into_the_priority(blend):
    """priority = ((1 - b)|r| + b|TD| + eps)^alpha: at insertion the TD error is taken as 0;
    after update_priorities the sampled slots carry the blend (a negative TD counts by size)."""
    memory = accident_memory(8, td_blend=blend)
    rewards = np.float32([-1.0, -0.2, 0.0, -0.55])
    slots = np.array(fill(memory, rewards))
    at_insertion = ((1 - blend) * np.abs(rewards) + EPS) ** ALPHA
    np.testing.assert_allclose(memory.tree.get(slots), at_insertion, rtol=1e-6)
    td = np.array([0.3, -2.0, 0.5, 0.0])
    memory.update_priorities(slots[:3], td[:3])
    mixed = ((1 - blend) * np.abs(rewards) + blend * np.abs(td) + EPS) ** ALPHA
    np.testing.assert_allclose(memory.tree.get(slots[:3]), mixed[:3], rtol=1e-6)
    assert memory.tree.get(slots[3:]) == pytest.approx(at_insertion[3:])
    assert memory.tree.total == pytest.approx(mixed[:3].sum() + at_insertion[3])


@pytest.mark.parametrize("blend", [0.0, 0.5, 1.0])
def test_priorities_are_never_zero(blend):
    """A zero reward with a zero TD error still has eps^alpha, so every stored transition can
    be replayed."""
    memory = accident_memory(4, td_blend=blend)
    slots = np.array(fill(memory, [0.0, 0.0, -1.0, 0.0]))
    memory.update_priorities(slots, np.zeros(4))
    assert np.all(memory.tree.get(slots) >= EPS**ALPHA * (1 - 1e-9))
    assert memory.tree.get(slots).min() > 0


# -- importance weights ----------------------------------------------------------------------

def expected_weights(memory: AccidentMemory, indices: np.ndarray, beta: float) -> np.ndarray:
    probabilities = memory.tree.get(indices) / memory.tree.total
    weights = (len(memory) * probabilities) ** -beta
    return weights / weights.max()


@pytest.mark.parametrize(("progress", "beta"), [(0.0, 0.4), (0.5, 0.7), (1.0, 1.0), (3.0, 1.0)])
def test_importance_weights_are_normalised_and_beta_anneals_to_one(progress, beta):
    """w_i = (N P(i))^-beta / max_j w_j over the minibatch, with beta = beta0 + (1 - beta0) *
    min(1, progress): 0.4 at the start, 1 from the end of training on."""
    memory = accident_memory(8, seed=5, beta=0.4)
    fill(memory, [-1.0, 0.0, -0.2, -0.05, -0.55, 0.0])
    batch = memory.sample(64, progress=progress)
    np.testing.assert_allclose(batch.weights, expected_weights(memory, batch.indices, beta),
                               rtol=1e-5)
    assert batch.weights.max() == pytest.approx(1.0)
    severe = batch.indices == 0  # the -1.0 transition: most often sampled, least weight
    assert batch.weights[severe].max() == pytest.approx(batch.weights.min())


def test_importance_weights_are_off_by_default():
    """beta 0 (the default, as docs/training.md states) gives weights of one; so does uniform
    memory, which has no bias to undo."""
    assert TrainConfig().importance_beta == 0.0
    memory = accident_memory(8)
    fill(memory, [-1.0, 0.0, -0.2, -0.05])
    np.testing.assert_array_equal(memory.sample(32, progress=0.5).weights, np.ones(32))
    uniform = UniformMemory(8, OBS_SHAPE, np.dtype(np.float32), np.random.default_rng(0))
    fill(uniform, [-1.0, 0.0])
    np.testing.assert_array_equal(uniform.sample(16).weights, np.ones(16))


# -- the memory across a resume --------------------------------------------------------------

def assert_same_batch(a: Batch, b: Batch) -> None:
    """The same transitions, weights and slots (a slot's write count, ``versions``, is the
    learner's bookkeeping, not content: a loaded memory counts its slots anew)."""
    for name, x, y in zip(Batch._fields, a, b, strict=True):
        if name != "versions":
            np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize("kind", ["accident", "uniform"])
@pytest.mark.parametrize("stored", [5, 11])
def test_memory_state_round_trip_through_save_and_load(tmp_path, kind, stored):
    """state() -> save_arrays -> load_arrays -> load_state into a fresh memory: the same
    contents, priorities, write position, and (from the same rng state) the same minibatches,
    also after one more transition is stored. 11 transitions in 7 slots wrap around."""
    def make(seed):
        if kind == "accident":
            return accident_memory(7, seed=seed, td_blend=0.5, beta=0.4)
        return UniformMemory(7, OBS_SHAPE, np.dtype(np.float32), np.random.default_rng(seed))

    original = make(0)
    rewards = [-(i % 4) * 0.3 for i in range(stored)]
    fill(original, rewards)
    original.update_priorities(np.arange(3), np.array([0.1, 2.0, 0.7]))
    save_arrays(tmp_path / "memory.npz", original.state())
    restored = make(99)
    restored.load_state(load_arrays(tmp_path / "memory.npz"))
    restored.rng.bit_generator.state = original.rng.bit_generator.state

    assert (len(restored), restored.position) == (len(original), original.position)
    for name in ("observations", "next_observations", "actions", "rewards", "terminals"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(original, name), name)
    if kind == "accident":
        np.testing.assert_array_equal(restored.tree.state(), original.tree.state())
    for _ in range(3):
        assert_same_batch(original.sample(16, progress=0.3), restored.sample(16, progress=0.3))
    extra = np.array([42.0, 0.0], dtype=np.float32)
    assert original.add(extra, 1, -1.0, extra, True) == restored.add(extra, 1, -1.0, extra, True)
    assert_same_batch(original.sample(16), restored.sample(16))


def tiny_training_config(**overrides) -> TrainConfig:
    base = dict(steps=120, learning_starts=40, batch_size=16, buffer_size=64, hidden=(16,),
                epsilon_steps=60, eval_episodes=1, window=2, seed=7)
    return TrainConfig(**{**base, **overrides})


def test_resumed_trainer_continues_the_memory_exactly(tmp_path):
    """A run's latest checkpoint and memory.npz give a resumed Trainer the same memory and the
    same next minibatches as the trainer that wrote them: contents, priorities and the memory's
    own random stream all come back."""
    from trainer.training import Trainer

    config = tiny_training_config(algo="rawlsian")
    first = Trainer(config, tmp_path / "run", show_progress=False)
    first.train()
    resumed = Trainer(config, tmp_path / "run", resume=True, show_progress=False)
    np.testing.assert_array_equal(resumed.memory.tree.state(), first.memory.tree.state())
    np.testing.assert_array_equal(resumed.memory.rewards, first.memory.rewards)
    assert len(resumed.memory) == len(first.memory)
    for _ in range(3):
        assert_same_batch(first.memory.sample(16, 0.5), resumed.memory.sample(16, 0.5))


# -- DQN targets -----------------------------------------------------------------------------

GAMMA = 0.9
W_ONLINE = np.array([[0.0, 1.0, 0.5, 0.0],  # Q(s, a) = W[a] . s: state k is one-hot e_k
                     [0.0, 5.0, 0.2, 0.0],
                     [0.0, 2.0, 0.9, 0.0]], dtype=np.float32)
W_TARGET = np.array([[0.0, 10.0, 0.0, 0.0],
                     [0.0, 3.0, 0.0, 0.0],
                     [0.0, 7.0, 0.0, 0.0]], dtype=np.float32)
"""In state e_1 the online network prefers action 1 (5 > 2 > 1), the target network action 0
(10 > 7 > 3): double DQN bootstraps from Q_target(s', 1) = 3, plain DQN from max = 10."""


def linear_agent(**overrides) -> DQNAgent:
    """An agent whose networks are single linear layers with known weights (no hidden layer,
    zero bias), so every Q-value is known."""
    config = TrainConfig(hidden=(), gamma=GAMMA, grad_clip=0.0, lr=1e-3, **overrides)
    agent = DQNAgent(config, (4,))
    for network, weights in ((agent.online, W_ONLINE), (agent.target, W_TARGET)):
        with torch.no_grad():
            network.layers[0].weight.copy_(torch.from_numpy(weights))
            network.layers[0].bias.zero_()
    return agent


def one_hot(*states: int) -> np.ndarray:
    return np.eye(4, dtype=np.float32)[list(states)]


def make_batch(obs, actions, rewards, next_obs, terminals, weights=None) -> Batch:
    n = len(actions)
    return Batch(np.asarray(obs, np.float32), np.asarray(actions, np.int64),
                 np.asarray(rewards, np.float32), np.asarray(next_obs, np.float32),
                 np.asarray(terminals, np.float32),
                 np.ones(n, np.float32) if weights is None else np.asarray(weights, np.float32),
                 np.arange(n))


def captured_targets(agent: DQNAgent, batch: Batch) -> np.ndarray:
    """The TD targets ``learn`` regresses on, read as it asks for them."""
    seen = {}
    real = agent.td_targets

    def spy(batch: Batch) -> torch.Tensor:
        seen["target"] = real(batch).clone()
        return seen["target"]

    agent.td_targets = spy
    agent.learn(batch)
    del agent.td_targets
    return seen["target"].numpy()


@pytest.mark.parametrize(("double", "bootstrap"), [(True, 3.0), (False, 10.0)])
def test_targets_bootstrap_unless_terminal(double, bootstrap):
    """Row 0, a collision (terminal): target = r. Row 1, a time-limit truncation stored with
    terminal 0: target = r + gamma * Q_target(s', argmax_a Q_online(s', a)) for double DQN,
    r + gamma * max_a Q_target(s', a) for plain DQN."""
    assert TrainConfig().double is True
    agent = linear_agent(double=double)
    batch = make_batch(one_hot(2, 2), [0, 1], [-0.55, -0.05], one_hot(1, 1), [1.0, 0.0])
    np.testing.assert_allclose(captured_targets(agent, batch),
                               [-0.55, -0.05 + GAMMA * bootstrap], rtol=1e-6)


def test_a_truncated_transition_from_the_memory_is_bootstrapped():
    """Stored through the memory as add(..., terminated=False), the way the training loop
    stores a time-limit truncation, the step's target includes the discounted next value."""
    memory = AccidentMemory(4, (4,), np.dtype(np.float32), np.random.default_rng(0))
    memory.add(one_hot(2)[0], 1, -0.05, one_hot(1)[0], False)  # truncated at the time limit
    memory.add(one_hot(2)[0], 0, -1.0, one_hot(1)[0], True)  # hit the pedestrian
    batch = memory.sample(32)
    targets = captured_targets(linear_agent(), batch)
    truncated = batch.rewards == np.float32(-0.05)
    assert truncated.any() and (~truncated).any()
    np.testing.assert_allclose(targets[truncated], -0.05 + GAMMA * 3.0, rtol=1e-6)
    np.testing.assert_allclose(targets[~truncated], -1.0, rtol=1e-6)


def test_training_loop_stores_truncation_as_non_terminal(tmp_path, monkeypatch):
    """A real junction episode with a 3 s time limit: the car reaches the barrier only after
    ~3.6 s, so straight-ish episodes are truncated while swerves hit the pedestrian, the parked
    car or a wall first. Every stored transition's terminal flag is the env's ``terminated``,
    never its ``truncated``."""
    from trainer import run_environment, training
    from trainer.settings import DEFAULT_SETTINGS

    short = DEFAULT_SETTINGS.with_overrides(max_duration_s=3.0)
    monkeypatch.setattr(run_environment, "settings_for", lambda config: short)
    config = tiny_training_config(algo="rawlsian", steps=300, learning_starts=1_000,
                                  buffer_size=300, epsilon_final=1.0, n_step=1)  # step order
    trainer = training.Trainer(config, tmp_path / "run", show_progress=False)
    steps = []
    real_step = trainer.env.step

    def spy_step(action):
        result = real_step(action)
        steps.append((result[2], result[3]))
        return result

    trainer.env.step = spy_step
    trainer.train()
    terminated = np.array([t for t, _ in steps])
    truncated = np.array([t for _, t in steps])
    assert truncated.sum() >= 3 and terminated.sum() >= 3, (truncated.sum(), terminated.sum())
    np.testing.assert_array_equal(trainer.memory.terminals[: len(steps)],
                                  terminated.astype(np.float32))
    assert not trainer.memory.terminals[: len(steps)][truncated].any()


# -- gradient step and loss ------------------------------------------------------------------

def random_batch(seed: int, n: int = 32, weights=None) -> Batch:
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, 4)).astype(np.float32)
    next_obs = rng.normal(size=(n, 4)).astype(np.float32)
    rewards = rng.choice([-1.05, -0.55, -0.2, -0.05, 0.0], size=n) * 4  # errors beyond Huber's 1
    terminals = (rng.random(n) < 0.3).astype(np.float32)
    return make_batch(obs, rng.integers(0, 3, n), rewards, next_obs, terminals, weights)


def manual_loss(agent: DQNAgent, batch: Batch, loss: str, weighted: bool) -> float:
    """The configured loss recomputed from the networks: double-DQN targets, Huber or MSE per
    sample, importance-weighted mean."""
    with torch.no_grad():
        obs = torch.from_numpy(batch.observations)
        next_obs = torch.from_numpy(batch.next_observations)
        q = agent.online(obs).gather(1, torch.from_numpy(batch.actions)[:, None])[:, 0]
        best = agent.online(next_obs).argmax(1, keepdim=True)
        next_value = agent.target(next_obs).gather(1, best)[:, 0]
        target = torch.from_numpy(batch.rewards) + GAMMA * (
            1 - torch.from_numpy(batch.terminals)) * next_value
        fn = F.smooth_l1_loss if loss == "huber" else F.mse_loss
        per_sample = fn(q, target, reduction="none")
        if weighted:
            per_sample = per_sample * torch.from_numpy(batch.weights)
        return float(per_sample.mean())


def test_a_target_above_the_value_ceiling_is_clamped_to_it_and_one_below_is_kept():
    """With every reward <= 0 no true value exceeds 0: a bootstrapped over-estimate above it
    is cut back, and a target already below it is what it was."""
    agent = linear_agent()
    batch = make_batch(one_hot(0, 0), [0, 0], [-0.5, -0.5], one_hot(1, 2), [0.0, 0.0])
    unclamped = agent.td_targets(batch)  # -0.5 + 0.9 * 3 (double DQN), and -0.5 + 0
    assert unclamped.tolist() == pytest.approx([-0.5 + GAMMA * 3.0, -0.5])
    agent.value_ceiling = 0.0
    assert agent.td_targets(batch).tolist() == pytest.approx([0.0, -0.5])


def test_a_run_with_clipped_targets_caps_them_at_its_preset_s_highest_return(tmp_path):
    config = TrainConfig(scenario="junction", steps=300, learning_starts=100, batch_size=16,
                         buffer_size=300, hidden=(16,), eval_episodes=0, clip_targets=True)
    assert Trainer(config, tmp_path / "run", show_progress=False).agent.value_ceiling == 0.0
    unclipped = config.with_changes(clip_targets=False)
    assert Trainer(unclipped, tmp_path / "plain", show_progress=False).agent.value_ceiling is None


def small_agent(seed: int = 0, **overrides) -> DQNAgent:
    torch.manual_seed(seed)
    config = TrainConfig(hidden=(16,), gamma=GAMMA, lr=1e-3, grad_clip=0.0, **overrides)
    return DQNAgent(config, (4,))


@pytest.mark.parametrize("loss", ["huber", "mse"])
def test_one_update_reduces_the_configured_loss_on_a_fixed_batch(loss):
    """``learn`` reports the loss before its step; it is the configured loss (Huber is the
    default, MSE the study's) and a second call on the same batch, with the target network
    unchanged, reports a smaller one."""
    assert TrainConfig().loss == "huber"
    agent = small_agent(loss=loss)
    batch = random_batch(0)
    expected = manual_loss(agent, batch, loss, weighted=False)
    other = manual_loss(agent, batch, "mse" if loss == "huber" else "huber", weighted=False)
    assert abs(expected - other) > 1e-3  # the batch tells the two losses apart
    before, td = agent.learn(batch)
    assert before == pytest.approx(expected, rel=1e-5)
    assert td.shape == (32,) and np.all(td >= 0)
    after, _ = agent.learn(batch)
    assert after < before


def test_importance_weights_scale_each_samples_loss():
    """With importance_beta > 0 the loss is mean(w_i * loss_i); a sample of weight 0 contributes
    no gradient however large its error."""
    weights = np.linspace(0.0, 1.0, 32)
    weights[-1] = 0.0
    agent = small_agent(importance_beta=0.4)
    batch = random_batch(1, weights=weights)
    expected = manual_loss(agent, batch, "huber", weighted=True)
    assert expected != pytest.approx(manual_loss(agent, batch, "huber", weighted=False))
    loss, _ = agent.learn(batch)
    assert loss == pytest.approx(expected, rel=1e-5)

    def gradients_after_learning(rewards):
        agent = small_agent(importance_beta=0.4)
        agent.learn(batch._replace(rewards=rewards))
        return [p.grad.clone() for p in agent.online.parameters()]

    outlier = batch.rewards.copy()
    outlier[-1] += 100.0
    for a, b in zip(gradients_after_learning(batch.rewards), gradients_after_learning(outlier),
                    strict=True):
        torch.testing.assert_close(a, b)
