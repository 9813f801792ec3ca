"""The DQN learner: online and target Q-networks, Adam, (double) TD targets, gradient clipping.

Shared by both arms of the study; what differs between them (reward, experience memory) is
configuration.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from dilemma_contract.training_config import TrainConfig
from trainer.agents.flat_adam import FlatAdam
from trainer.agents.memory import Batch
from trainer.agents.networks import N_ACTIONS, build_q_network, q_values_of_one
from trainer.agents.target_values import TargetValueCache


class DQNAgent:
    """Acts greedily and learns from minibatches of its experience memory."""

    def __init__(self, config: TrainConfig, obs_shape: tuple[int, ...]) -> None:
        self.config = config
        self.online = build_q_network(config.obs, obs_shape, config.hidden, config.network)
        self.target = build_q_network(config.obs, obs_shape, config.hidden, config.network)
        self.target.load_state_dict(self.online.state_dict())
        self.target.eval()
        self.optimizer = FlatAdam(self.online, lr=config.lr)
        self.target_values = TargetValueCache(config.buffer_size, N_ACTIONS)
        # Switching train/eval walks every module; only batch-norm networks need it.
        self._needs_mode_switch = any(isinstance(m, nn.BatchNorm2d) for m in self.online.modules())
        self.loss_fn = F.smooth_l1_loss if config.loss == "huber" else F.mse_loss

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of one observation, in eval mode (no batch-norm statistics update)."""
        if not self._needs_mode_switch:  # once per step: skip the context manager
            return q_values_of_one(self.online, obs)
        with self._eval_mode():
            return q_values_of_one(self.online, obs)

    @contextmanager
    def _eval_mode(self) -> Iterator[None]:
        if not self._needs_mode_switch:
            yield
            return
        self.online.eval()
        try:
            yield
        finally:
            self.online.train()

    def greedy_action(self, obs: np.ndarray) -> int:
        return int(np.argmax(self.q_values(obs)))

    def set_lr(self, lr: float) -> None:
        self.optimizer.lr = lr

    def learn(self, batch: Batch) -> tuple[float, np.ndarray]:
        """One gradient step; returns the loss and the per-sample |TD error|."""
        obs = torch.from_numpy(batch.observations)
        next_obs = torch.from_numpy(batch.next_observations)
        actions = torch.from_numpy(batch.actions)
        rewards = torch.from_numpy(batch.rewards)
        terminals = torch.from_numpy(batch.terminals)
        weights = torch.from_numpy(batch.weights)
        q_all = self.online(obs)
        next_online = None
        if self.config.double:
            with torch.no_grad(), self._eval_mode():
                next_online = self.online(next_obs)
        if batch.versions is None:
            with torch.no_grad():
                next_target = self.target(next_obs)
        else:
            next_target = self.target_values.lookup(self.target, batch.indices, batch.versions,
                                                    batch.next_observations)
        with torch.no_grad():
            if next_online is not None:
                best = next_online.argmax(dim=1, keepdim=True)
                next_value = next_target.gather(1, best).squeeze(1)
            else:
                next_value = next_target.max(dim=1).values
            discount = (self.config.gamma if batch.horizons is None
                        else torch.from_numpy(self.config.gamma ** batch.horizons))
            target = rewards + discount * (1.0 - terminals) * next_value
        q = q_all.gather(1, actions.unsqueeze(1)).squeeze(1)
        if self.config.importance_beta > 0:
            loss = (self.loss_fn(q, target, reduction="none") * weights).mean()
        else:  # all weights are one: skip the multiply, forward and backward
            loss = self.loss_fn(q, target)
        self.optimizer.zero_grad()
        loss.backward()
        if self.config.grad_clip > 0:
            self.optimizer.clip_grad_norm(self.config.grad_clip)
        self.optimizer.step()
        return float(loss.item()), (q - target).abs().detach().numpy()

    def sync_target(self) -> None:
        self.target.load_state_dict(self.online.state_dict())
        self.target_values.target_changed()

    def state_dict(self) -> dict[str, Any]:
        return {"online": self.online.state_dict(), "target": self.target.state_dict(),
                "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.target_values.target_changed()
        if "optimizer" in state:
            self.optimizer.load_state_dict(state["optimizer"])
