"""The target network's Q-values of the memory's next observations, each computed once per slot
and target network.

The target network changes only when it is synchronised (every ``target_update`` steps), and a
stored transition only when its slot is overwritten; meanwhile a 5,000-slot memory sampled 128
at a time every other step draws most slots several times. Computing a slot's target values
once per synchronisation, and reusing them, leaves about a third of the rows a learning step
would otherwise push through the target network (measured with tests/bench/train_speed.py).
The values are the same: the same network on the same observation.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class TargetValueCache:
    """Target Q-values by memory slot, valid for one target network (``generation``) and one
    content of the slot (its ``version``: how many transitions the memory has written there)."""

    def __init__(self, capacity: int, actions: int) -> None:
        self.values = np.zeros((capacity, actions), dtype=np.float32)
        self.generation_of = np.full(capacity, -1, dtype=np.int64)
        self.version_of = np.full(capacity, -1, dtype=np.int64)
        self.generation = 0

    def target_changed(self) -> None:
        """The target network was synchronised or loaded: every value is stale."""
        self.generation += 1

    def lookup(self, target: nn.Module, slots: np.ndarray, versions: np.ndarray,
               next_observations: np.ndarray) -> torch.Tensor:
        """The target network's Q-values of ``next_observations`` (a minibatch, row i stored in
        ``slots[i]`` at ``versions[i]``), computing only the rows not known yet (a slot drawn
        twice is computed twice, to the same values: cheaper than finding the repeats)."""
        stale = np.flatnonzero((self.generation_of[slots] != self.generation)
                               | (self.version_of[slots] != versions))
        if len(stale):
            with torch.no_grad():
                computed = target(torch.from_numpy(next_observations[stale]))
            fresh = slots[stale]
            self.values[fresh] = computed.numpy()
            self.generation_of[fresh] = self.generation
            self.version_of[fresh] = versions[stale]
        return torch.from_numpy(self.values[slots])
