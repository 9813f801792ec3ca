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
from trainer.agents.networks import N_ACTIONS, MLPQNetwork, build_q_network, q_values_of_one
from trainer.agents.target_values import TargetValueCache
from trainer.agents.td_loss import td_loss_and_gradient
from trainer.agents.weight_average import WeightAverage


class DQNAgent:
    """Acts greedily and learns from minibatches of its experience memory."""

    def __init__(self, config: TrainConfig, obs_shape: tuple[int, ...],
                 value_ceiling: float | None = None) -> None:
        self.config = config
        self.value_ceiling = value_ceiling
        """TD targets are clamped at this when set: the highest return the reward allows. A
        target above it is an over-estimate only (no true value exceeds it), and without the
        clamp an over-estimate of the next state's value raises this one's, whose raise feeds
        the next target (measured: a generalist's mean loss growing from 0.004 to 22 over its
        last 50,000 steps while its Q-values passed +0.9 under rewards that are all <= 0)."""
        self.online = build_q_network(config.obs, obs_shape, config.hidden, config.network)
        self.target = build_q_network(config.obs, obs_shape, config.hidden, config.network)
        self.target.load_state_dict(self.online.state_dict())
        self.target.eval()
        self.optimizer = FlatAdam(self.online, lr=config.lr)
        self.average = (WeightAverage(build_q_network(config.obs, obs_shape, config.hidden,
                                                      config.network),
                                      self.online, config.weight_average)
                        if config.weight_average > 0 else None)
        self.target_values = TargetValueCache(config.buffer_size, N_ACTIONS)
        # Switching train/eval walks every module; only batch-norm networks need it.
        self._needs_mode_switch = any(isinstance(m, nn.BatchNorm2d) for m in self.online.modules())
        self.loss_fn = F.smooth_l1_loss if config.loss == "huber" else F.mse_loss
        self._by_hand = isinstance(self.online, MLPQNetwork)
        """The flat MLP back-propagates by hand (``MLPQNetwork.backward_into``); the others
        through autograd."""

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

    @property
    def reported_policy(self) -> DQNAgent | WeightAverage:
        """What probes judge and checkpoints' policies act with: the weight average when the
        run keeps one, else the online network (the one that acts while training)."""
        return self.average if self.average is not None else self

    def set_lr(self, lr: float) -> None:
        self.optimizer.lr = lr

    def learn(self, batch: Batch) -> tuple[float, np.ndarray]:
        """One gradient step; returns the loss and the per-sample |TD error|."""
        obs = torch.from_numpy(batch.observations)
        actions = torch.from_numpy(batch.actions)
        if self._by_hand:
            q_all, activations = self.online.forward_keeping_activations(obs)
        else:
            q_all = self.online(obs)
        target = self.td_targets(batch)
        chosen = actions.unsqueeze(1)
        q = q_all.gather(1, chosen).squeeze(1)
        weights = (torch.from_numpy(batch.weights) if self.config.importance_beta > 0
                   else None)  # all weights one: skip the multiply, forward and backward
        if self._by_hand:
            loss, grad_q = td_loss_and_gradient(q, target, weights, self.config.loss)
            grad_q_all = torch.zeros_like(q_all).scatter_(1, chosen, grad_q.unsqueeze(1))
            self.online.backward_into(activations, grad_q_all)
        else:
            loss_tensor = (self.loss_fn(q, target) if weights is None
                           else (self.loss_fn(q, target, reduction="none") * weights).mean())
            self.optimizer.zero_grad()
            loss_tensor.backward()
            loss = float(loss_tensor.item())
        if self.config.grad_clip > 0:
            self.optimizer.clip_grad_norm(self.config.grad_clip)
        self.optimizer.step()
        if self.average is not None:
            self.average.update(self.optimizer.flat)
        return loss, (q - target).abs().detach().numpy()

    @torch.no_grad()
    def td_targets(self, batch: Batch) -> torch.Tensor:
        """What ``learn`` regresses on: reward + discount * value of the next observation
        (the online network's choice valued by the target network, under double DQN; the
        target network's best, else)."""
        next_obs = torch.from_numpy(batch.next_observations)
        if batch.versions is None:
            next_target = self.target(next_obs)
        else:
            next_target = self.target_values.lookup(self.target, batch.indices, batch.versions,
                                                    batch.next_observations)
        if self.config.double:
            with self._eval_mode():
                best = self.online(next_obs).argmax(dim=1, keepdim=True)
            next_value = next_target.gather(1, best).squeeze(1)
        else:
            next_value = next_target.amax(dim=1)
        discount = (self.config.gamma if batch.horizons is None
                    else torch.from_numpy(self.config.gamma ** batch.horizons))
        terminals = torch.from_numpy(batch.terminals)
        target = torch.from_numpy(batch.rewards) + discount * (1.0 - terminals) * next_value
        if self.value_ceiling is not None:
            target.clamp_(max=self.value_ceiling)
        return target

    def sync_target(self) -> None:
        self.target.load_state_dict(self.online.state_dict())
        self.target_values.target_changed()

    def state_dict(self) -> dict[str, Any]:
        state = {"online": self.online.state_dict(), "target": self.target.state_dict(),
                 "optimizer": self.optimizer.state_dict()}
        if self.average is not None:  # the policy a checkpoint's reader acts with
            state["averaged"] = self.average.state_dict()
            state["average_updates"] = self.average.updates
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.target_values.target_changed()
        if "optimizer" in state:
            self.optimizer.load_state_dict(state["optimizer"])
        if self.average is not None:
            self.average.load_state_dict(state["averaged"], int(state["average_updates"]))
