"""An exponential moving average of the online network's weights: the policy a run reports.

A DQN's greedy decision can relapse late in a run, between two probes, when its memory holds
few transitions of the actions it stopped taking; the online network's last weights are one
noisy sample of where learning has wandered. The average over its last ~1/(1 - decay)
learning steps (Polyak averaging, as SWA and EMA weights do for supervised networks) moves
slowly, so a brief relapse of the online network barely reaches it. Acting during training
stays with the online network (the average never chooses an exploration step or a TD target);
probes, checkpoints' policies and every evaluation use the average.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from trainer.agents.flat_adam import flatten_weights
from trainer.agents.networks import q_values_of_one

WARMUP = 10
"""The decay of update n is min(decay, (1 + n) / (WARMUP + n)): the first updates weigh the new
weights heavily, so the average does not start as the untrained network's weights, slowly
forgotten (TensorFlow's ExponentialMovingAverage with num_updates does the same)."""


class WeightAverage:
    """The averaged copy of a network whose parameters lie in one flat tensor (``FlatAdam``)."""

    def __init__(self, network: nn.Module, online: nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"weight average decay {decay}: not in (0, 1)")
        network.load_state_dict(online.state_dict())
        network.eval()
        self.network = network
        self.decay = decay
        self.updates = 0
        self._flat = flatten_weights(network)
        self._buffers = list(zip(network.buffers(), online.buffers(), strict=True))
        """Batch-norm statistics are not learned: the average takes the online network's."""

    def update(self, online_flat: torch.Tensor) -> None:
        """Fold in the online weights after a learning step (one operation on one tensor)."""
        self.updates += 1
        decay = min(self.decay, (1 + self.updates) / (WARMUP + self.updates))
        with torch.no_grad():
            self._flat.lerp_(online_flat, 1.0 - decay)
            for mine, theirs in self._buffers:
                mine.copy_(theirs)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return q_values_of_one(self.network, obs)

    def state_dict(self) -> dict[str, Any]:
        return self.network.state_dict()

    def load_state_dict(self, state: dict[str, Any], updates: int) -> None:
        self.network.load_state_dict(state)
        self.updates = updates
