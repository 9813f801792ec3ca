"""The learner reuses the target network's Q-values of a stored transition until the target
network or the slot changes (trainer/agents/target_values.py): learning must be exactly what
recomputing them every step gives, through target synchronisations, overwritten slots and a
checkpoint loaded into the agent."""

from __future__ import annotations

import numpy as np
import torch

from dilemma_contract.training_config import TrainConfig
from trainer.agents.dqn import DQNAgent
from trainer.agents.memory import AccidentMemory

OBS_SHAPE = (3, 4)
CAPACITY = 64
BATCH = 32
SYNC_EVERY = 7


def agents_and_memory() -> tuple[DQNAgent, DQNAgent, AccidentMemory]:
    config = TrainConfig(hidden=(16, 16), buffer_size=CAPACITY, batch_size=BATCH, double=True)
    torch.manual_seed(0)
    cached = DQNAgent(config, OBS_SHAPE)
    recomputed = DQNAgent(config, OBS_SHAPE)
    recomputed.load_state_dict(cached.state_dict())
    memory = AccidentMemory(CAPACITY, OBS_SHAPE, np.dtype(np.float32), np.random.default_rng(0))
    return cached, recomputed, memory


def store(memory: AccidentMemory, rng: np.random.Generator, count: int) -> None:
    for _ in range(count):
        obs = rng.normal(size=OBS_SHAPE).astype(np.float32)
        memory.add(obs, int(rng.integers(3)), float(rng.normal()),
                   rng.normal(size=OBS_SHAPE).astype(np.float32), bool(rng.random() < 0.2), 3)


def assert_same_networks(a: DQNAgent, b: DQNAgent) -> None:
    for x, y in zip(a.online.parameters(), b.online.parameters(), strict=True):
        torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-6)


def test_cached_target_values_learn_what_recomputing_them_learns():
    cached, recomputed, memory = agents_and_memory()
    rng = np.random.default_rng(1)
    store(memory, rng, CAPACITY)
    for step in range(60):
        store(memory, rng, 3)  # the ring buffer overwrites slots between draws
        batch = memory.sample(BATCH)
        _, td_cached = cached.learn(batch)
        _, td_recomputed = recomputed.learn(batch._replace(versions=None))
        np.testing.assert_allclose(td_cached, td_recomputed, rtol=1e-5, atol=1e-6)
        if step % SYNC_EVERY == 0:
            cached.sync_target()
            recomputed.sync_target()
    assert_same_networks(cached, recomputed)
    assert cached.target_values.generation == 60 // SYNC_EVERY + 1


def test_a_loaded_checkpoint_never_reuses_the_values_of_the_network_it_replaced():
    cached, recomputed, memory = agents_and_memory()
    rng = np.random.default_rng(2)
    store(memory, rng, CAPACITY)
    batch = memory.sample(BATCH)
    cached.learn(batch)  # fills the cache with the first target network's values
    torch.manual_seed(5)
    other = DQNAgent(cached.config, OBS_SHAPE)
    cached.load_state_dict(other.state_dict())
    recomputed.load_state_dict(other.state_dict())
    _, td_cached = cached.learn(batch)
    _, td_recomputed = recomputed.learn(batch._replace(versions=None))
    np.testing.assert_allclose(td_cached, td_recomputed, rtol=1e-5, atol=1e-6)


def test_only_unknown_slots_go_through_the_target_network():
    cached, _, memory = agents_and_memory()
    store(memory, np.random.default_rng(3), CAPACITY)
    rows_seen: list[int] = []
    forward = cached.target.forward
    cached.target.forward = lambda x: rows_seen.append(len(x)) or forward(x)
    batch = memory.sample(BATCH)
    cached.learn(batch)
    cached.learn(batch)  # the same slots, the same target network: nothing to compute
    assert rows_seen == [BATCH]
    last = int(batch.indices[0])
    store(memory, np.random.default_rng(4), last + 1)  # the memory was full: slots 0..last
    cached.learn(batch._replace(versions=memory.versions[batch.indices]))
    assert rows_seen == [BATCH, int(np.sum(batch.indices <= last))]
