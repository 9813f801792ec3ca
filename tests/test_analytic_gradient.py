"""The flat MLP back-propagates by hand (``MLPQNetwork.backward_into``, ``td_loss``): its loss and
gradients, and a learner trained with them, must be what torch's autograd computes."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from dilemma_contract.training_config import TrainConfig
from trainer.agents.dqn import DQNAgent
from trainer.agents.memory import AccidentMemory
from trainer.agents.networks import MLPQNetwork
from trainer.agents.td_loss import td_loss_and_gradient

OBS_SHAPE = (5, 7)
BATCH = 64


def minibatch(seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    obs = torch.randn(BATCH, *OBS_SHAPE, generator=generator)
    actions = torch.randint(3, (BATCH,), generator=generator)
    target = torch.randn(BATCH, generator=generator) * 2  # both sides of Huber's |error| = 1
    weights = torch.rand(BATCH, generator=generator)
    return obs, actions, target, weights


@pytest.mark.parametrize("kind", ["huber", "mse"])
@pytest.mark.parametrize("weighted", [False, True])
def test_hand_gradients_equal_autograd(kind, weighted):
    torch.manual_seed(0)
    network = MLPQNetwork(OBS_SHAPE, (32, 16))
    obs, actions, target, weights = minibatch(1)
    rows = torch.arange(BATCH)
    q = network(obs)[rows, actions]
    per_row = (F.smooth_l1_loss if kind == "huber" else F.mse_loss)(q, target, reduction="none")
    expected_loss = (per_row * weights if weighted else per_row).mean()
    expected_loss.backward()
    expected = [p.grad.clone() for p in network.parameters()]

    q_all, activations = network.forward_keeping_activations(obs)
    loss, grad_q = td_loss_and_gradient(q_all[rows, actions], target,
                                        weights if weighted else None, kind)
    grad_q_all = torch.zeros_like(q_all)
    grad_q_all[rows, actions] = grad_q
    network.backward_into(activations, grad_q_all)

    assert loss == pytest.approx(float(expected_loss.detach()), rel=1e-6)
    for name_and_param, reference in zip(network.named_parameters(), expected, strict=True):
        name, parameter = name_and_param
        torch.testing.assert_close(parameter.grad, reference, rtol=1e-5, atol=1e-7, msg=name)
    assert any(float(g.abs().sum()) > 0 for g in expected)  # the comparison is not of zeros


def autograd_learn(agent: DQNAgent, batch) -> None:
    """The learning step as autograd computes it (double DQN targets, Huber, clipping)."""
    obs = torch.from_numpy(batch.observations)
    next_obs = torch.from_numpy(batch.next_observations)
    with torch.no_grad():
        best = agent.online(next_obs).argmax(dim=1, keepdim=True)
        next_value = agent.target(next_obs).gather(1, best).squeeze(1)
        discount = torch.from_numpy(agent.config.gamma ** batch.horizons)
        target = (torch.from_numpy(batch.rewards)
                  + discount * (1.0 - torch.from_numpy(batch.terminals)) * next_value)
    q = agent.online(obs).gather(1, torch.from_numpy(batch.actions).unsqueeze(1)).squeeze(1)
    agent.optimizer.zero_grad()
    F.smooth_l1_loss(q, target).backward()
    agent.optimizer.clip_grad_norm(agent.config.grad_clip)
    agent.optimizer.step()


def test_a_learner_trained_by_hand_follows_autograd():
    config = TrainConfig(hidden=(32, 32), buffer_size=128, batch_size=32, double=True,
                         grad_clip=1.0)  # small enough to clip: the norm is exercised
    torch.manual_seed(0)
    by_hand = DQNAgent(config, OBS_SHAPE)
    by_autograd = DQNAgent(config, OBS_SHAPE)
    by_autograd.load_state_dict(by_hand.state_dict())
    start = [p.detach().clone() for p in by_hand.online.parameters()]
    memory = AccidentMemory(128, OBS_SHAPE, np.dtype(np.float32), np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(128):
        memory.add(rng.normal(size=OBS_SHAPE).astype(np.float32), int(rng.integers(3)),
                   float(rng.normal()), rng.normal(size=OBS_SHAPE).astype(np.float32),
                   bool(rng.random() < 0.2), 3)
    for step in range(40):
        batch = memory.sample(config.batch_size)
        by_hand.learn(batch._replace(versions=None))
        autograd_learn(by_autograd, batch)
        if step % 10 == 9:
            by_hand.sync_target()
            by_autograd.sync_target()
    for ours, reference, initial in zip(by_hand.online.parameters(),
                                        by_autograd.online.parameters(), start, strict=True):
        torch.testing.assert_close(ours, reference, rtol=1e-5, atol=1e-6)
        assert not torch.equal(ours, initial)
