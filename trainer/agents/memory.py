"""Experience memories the learner samples its minibatches from: uniform (the study's control)
and the accident memory, which is the paper's *prioritized accident replay*.

Prioritized accident replay (Qian et al. 2023) samples the low-reward, accident transitions more
often so the agent learns what the worst outcomes are. Unlike conventional prioritized experience
replay the priority comes from the accident's severity, (|reward| + eps)^alpha, optionally
blended with the |TD error|. Sampling is proportional on a sum tree (``SumTree``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Batch(NamedTuple):
    """A minibatch. ``weights`` are importance weights (ones when off); ``indices`` are the
    slots sampled, for updating their priorities."""

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminals: np.ndarray
    weights: np.ndarray
    indices: np.ndarray
    horizons: np.ndarray | None = None
    """Decisions each reward spans (n-step returns): the next state's value is discounted by
    gamma ** horizon. None: one step each."""
    versions: np.ndarray | None = None
    """How many transitions the memory had written to each sampled slot (a slot's content is
    the same while its version is): the learner reuses what it computed of it. None: unknown."""


BLOCK = 64
"""Leaves per block of the sum tree: a block's sum is 64 additions, a draw's descent two
vectorised steps whatever the capacity."""


class SumTree:
    """Priorities over ``capacity`` leaves, summed by blocks of ``BLOCK``: a sum tree of depth
    two and fan-out ``BLOCK`` (Schaul et al. 2016 use a binary one).

    A binary tree of a 5,000-slot memory is 13 levels deep, and descending it for a minibatch
    is 13 rounds of numpy calls on 128 values, which cost more than the arithmetic; here a
    draw finds its block in the running sum of the block sums and its leaf in the running sum
    of that block, two vectorised steps. Capacity rounds up to a power of two (the leaves past
    it hold nothing and are never found).
    """

    def __init__(self, capacity: int) -> None:
        self.leaves = 1 << max(0, (capacity - 1).bit_length())
        self.block = min(BLOCK, self.leaves)
        self.priorities = np.zeros(self.leaves, dtype=np.float64)
        self.block_sums = np.zeros(self.leaves // self.block, dtype=np.float64)

    @property
    def total(self) -> float:
        return float(self.block_sums.sum())

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set leaf priorities (where a leaf is named twice, the last value wins) and re-add
        the blocks they are in."""
        indices, priorities = np.asarray(indices), np.asarray(priorities, dtype=np.float64)
        if len(indices) == 1:  # one new transition: the common case, kept cheap
            leaf = int(indices[0])
            self.priorities[leaf] = priorities[0]
            first = leaf - leaf % self.block
            self.block_sums[leaf // self.block] = self.priorities[first:first + self.block].sum()
            return
        reversed_first = np.unique(indices[::-1], return_index=True)[1]
        last = len(indices) - 1 - reversed_first
        self.priorities[indices[last]] = priorities[last]
        blocks = np.unique(indices // self.block)
        self.block_sums[blocks] = self.priorities.reshape(-1, self.block)[blocks].sum(axis=1)

    def get(self, indices: np.ndarray) -> np.ndarray:
        return self.priorities[np.asarray(indices)]

    def find(self, values: np.ndarray) -> np.ndarray:
        """Leaf index of each prefix-sum value: the leaf whose running sum first reaches it
        (a value equal to a running sum belongs to the leaf it closes)."""
        values = np.asarray(values, dtype=np.float64)
        running = np.cumsum(self.block_sums)
        block = np.minimum(np.searchsorted(running, values, side="left"), len(running) - 1)
        within = values - (running[block] - self.block_sums[block])
        block_running = np.cumsum(self.priorities.reshape(-1, self.block)[block], axis=1)
        leaf = np.minimum((block_running < within[:, None]).sum(axis=1), self.block - 1)
        return block * self.block + leaf

    def state(self) -> np.ndarray:
        return self.priorities

    def load(self, saved: np.ndarray) -> None:
        """Leaf priorities as ``state`` gives them, or the node array of the binary tree
        memories were saved with before (its leaves are its last ``leaves`` entries)."""
        self.priorities[:] = saved[len(saved) - self.leaves:]
        self.block_sums[:] = self.priorities.reshape(-1, self.block).sum(axis=1)


class UniformMemory:
    """A ring buffer sampled uniformly: the study's control group."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], obs_dtype: np.dtype,
                 rng: np.random.Generator) -> None:
        self.capacity = capacity
        self.rng = rng
        self.observations = np.zeros((capacity, *obs_shape), dtype=obs_dtype)
        self.next_observations = np.zeros((capacity, *obs_shape), dtype=obs_dtype)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminals = np.zeros(capacity, dtype=np.float32)
        self.horizons = np.ones(capacity, dtype=np.float32)
        self.versions = np.zeros(capacity, dtype=np.int64)
        self.position = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray,
            terminated: bool, horizon: int = 1) -> int:
        """Store one transition. ``terminated`` is the MDP's absorbing state only: a time-limit
        truncation is not terminal, its next state still has a value to bootstrap from.
        ``horizon``: how many decisions ``reward`` spans (n-step returns)."""
        slot = self.position
        self.observations[slot] = obs
        self.next_observations[slot] = next_obs
        self.actions[slot] = action
        self.rewards[slot] = reward
        self.terminals[slot] = float(terminated)
        self.horizons[slot] = horizon
        self.versions[slot] += 1
        self.position = (slot + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return slot

    def _batch(self, indices: np.ndarray, weights: np.ndarray) -> Batch:
        return Batch(self.observations[indices], self.actions[indices], self.rewards[indices],
                     self.next_observations[indices], self.terminals[indices],
                     weights.astype(np.float32), indices, self.horizons[indices],
                     self.versions[indices])

    def sample(self, batch_size: int, progress: float = 0.0) -> Batch:
        indices = self.rng.integers(0, self.size, size=batch_size)
        return self._batch(indices, np.ones(batch_size))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """A uniform memory has no priorities."""

    def state(self) -> dict[str, np.ndarray]:
        """Arrays to save for resuming (numpy only: loaded without pickle)."""
        return {
            "observations": self.observations[: self.size],
            "next_observations": self.next_observations[: self.size],
            "actions": self.actions[: self.size], "rewards": self.rewards[: self.size],
            "terminals": self.terminals[: self.size], "horizons": self.horizons[: self.size],
            "versions": self.versions[: self.size],
            "position": np.array(self.position), "size": np.array(self.size),
        }

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        size = int(state["size"])
        for name in ("observations", "next_observations", "actions", "rewards", "terminals"):
            getattr(self, name)[:size] = state[name]
        self.horizons[:size] = state.get("horizons", 1.0)  # saved before n-step returns: 1
        if "versions" in state:
            self.versions[:size] = state["versions"]
        else:  # saved before versions were kept: count every slot as rewritten
            self.versions += 1
        self.size, self.position = size, int(state["position"])


class AccidentMemory(UniformMemory):
    """The paper's prioritized accident replay, on a sum tree.

    priority = ((1 - blend) * |reward| + blend * |TD error| + eps) ** alpha. With ``beta`` > 0
    importance weights (N * P(i)) ** -beta, normalised by their maximum, undo the sampling bias,
    and beta is annealed to 1 over training; they are off by default because undoing the bias
    towards accidents is undoing the method.
    """

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], obs_dtype: np.dtype,
                 rng: np.random.Generator, alpha: float = 0.6, eps: float = 0.01,
                 td_blend: float = 0.0, beta: float = 0.0) -> None:
        super().__init__(capacity, obs_shape, obs_dtype, rng)
        self.tree = SumTree(capacity)
        self.alpha, self.eps, self.td_blend, self.beta = alpha, eps, td_blend, beta

    def _priority(self, severity: np.ndarray, td_error: np.ndarray) -> np.ndarray:
        mixed = (1 - self.td_blend) * np.abs(severity) + self.td_blend * np.abs(td_error)
        return (mixed + self.eps) ** self.alpha

    def add(self, obs, action, reward, next_obs, terminated, horizon: int = 1) -> int:
        slot = super().add(obs, action, reward, next_obs, terminated, horizon)
        self.tree.update(np.array([slot]), self._priority(np.array([reward]), np.zeros(1)))
        return slot

    def sample(self, batch_size: int, progress: float = 0.0) -> Batch:
        total = self.tree.total
        # Stratified: one draw per equal segment of the total, as in Schaul et al. (2016).
        bounds = np.linspace(0.0, total, batch_size + 1)
        values = self.rng.uniform(bounds[:-1], bounds[1:])
        indices = np.minimum(self.tree.find(values), self.size - 1)
        if self.beta > 0:
            beta = self.beta + (1.0 - self.beta) * min(1.0, progress)
            probabilities = self.tree.get(indices) / total
            weights = (self.size * probabilities) ** (-beta)
            weights /= weights.max()
        else:
            weights = np.ones(batch_size)
        return self._batch(indices, weights)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        if self.td_blend > 0:
            self.tree.update(indices, self._priority(self.rewards[indices], td_errors))

    def state(self) -> dict[str, np.ndarray]:
        return {**super().state(), "tree": self.tree.state()}

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        super().load_state(state)
        self.tree.load(state["tree"])
