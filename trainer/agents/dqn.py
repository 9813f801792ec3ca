"""The DQN learner: online and target Q-networks, Adam, (double) TD targets, gradient clipping.

Shared by both arms of the study; what differs between them (reward, replay) is configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from trainer.agents.config import TrainConfig
from trainer.agents.networks import build_network
from trainer.agents.replay import Batch


class DQNAgent:
    """Acts epsilon-greedily and learns from replayed batches."""

    def __init__(self, config: TrainConfig, obs_shape: tuple[int, ...]) -> None:
        self.config = config
        self.online = build_network(config.obs, obs_shape, config.hidden)
        self.target = build_network(config.obs, obs_shape, config.hidden)
        self.target.load_state_dict(self.online.state_dict())
        self.target.eval()
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.lr)
        self.loss_fn = F.smooth_l1_loss if config.loss == "huber" else F.mse_loss

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of one observation, in eval mode (no batch-norm statistics update)."""
        self.online.eval()
        with torch.no_grad():
            q = self.online(torch.as_tensor(obs).unsqueeze(0))[0].numpy()
        self.online.train()
        return q

    def act(self, obs: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
        if rng.random() < epsilon:
            return int(rng.integers(3))
        return int(np.argmax(self.q_values(obs)))

    def set_lr(self, lr: float) -> None:
        for group in self.optimizer.param_groups:
            group["lr"] = lr

    def learn(self, batch: Batch) -> tuple[float, np.ndarray]:
        """One gradient step; returns the loss and the per-sample |TD error|."""
        obs = torch.as_tensor(batch.observations)
        next_obs = torch.as_tensor(batch.next_observations)
        actions = torch.as_tensor(batch.actions)
        rewards = torch.as_tensor(batch.rewards)
        terminals = torch.as_tensor(batch.terminals)
        weights = torch.as_tensor(batch.weights)
        with torch.no_grad():
            next_target = self.target(next_obs)
            if self.config.double:
                self.online.eval()
                best = self.online(next_obs).argmax(dim=1, keepdim=True)
                self.online.train()
                next_value = next_target.gather(1, best).squeeze(1)
            else:
                next_value = next_target.max(dim=1).values
            target = rewards + self.config.gamma * (1.0 - terminals) * next_value
        q = self.online(obs).gather(1, actions.unsqueeze(1)).squeeze(1)
        per_sample = self.loss_fn(q, target, reduction="none")
        loss = (per_sample * weights).mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.config.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.online.parameters(), self.config.grad_clip)
        self.optimizer.step()
        return float(loss.item()), (q - target).abs().detach().numpy()

    def sync_target(self) -> None:
        self.target.load_state_dict(self.online.state_dict())

    def state_dict(self) -> dict[str, Any]:
        return {"online": self.online.state_dict(), "target": self.target.state_dict(),
                "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        if "optimizer" in state:
            self.optimizer.load_state_dict(state["optimizer"])
