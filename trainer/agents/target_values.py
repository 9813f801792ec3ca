"""The target network's Q-values of the memory's next observations, each computed once per slot
and target network.

The target network changes only when it is synchronised (every ``target_update`` steps), and a
stored transition only when its slot is overwritten; meanwhile a 5,000-slot memory sampled 128
at a time every other step draws most slots several times. Computing a slot's target values
once per synchronisation, and reusing them, leaves about a third of the rows a learning step
would otherwise push through the target network (measured with tests/bench/train_speed.py).
The values are the same: the same network on the same observation. They are saved with the
experience memory (``state``), because recomputing them after a resume would push other row
counts through the matrix kernels, whose last bits depend on the count: a resumed run would
drift from the uninterrupted one.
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

    def state(self) -> dict[str, np.ndarray]:
        """Arrays to save beside the memory whose slots they describe (numpy only)."""
        return {"target_values": self.values, "target_values_generation_of": self.generation_of,
                "target_values_version_of": self.version_of,
                "target_values_generation": np.array(self.generation)}

    def load_state(self, arrays: dict[str, np.ndarray]) -> None:
        """Values saved by ``state`` with the target network now loaded (the caller checks
        they were saved together); arrays without them (older files) leave every value
        unknown."""
        if "target_values" not in arrays or arrays["target_values"].shape != self.values.shape:
            self.target_changed()
            return
        self.values[:] = arrays["target_values"]
        self.generation_of[:] = arrays["target_values_generation_of"]
        self.version_of[:] = arrays["target_values_version_of"]
        self.generation = int(arrays["target_values_generation"])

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
