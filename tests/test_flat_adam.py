"""The learner's optimizer (one flat buffer, trainer/agents/flat_adam.py) and its numpy forward
pass for acting: both must compute what torch's Adam, gradient clipping and forward pass
compute, through training, checkpoints and resumption."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from trainer.agents.flat_adam import FlatAdam
from trainer.agents.networks import MLPQNetwork, ObjectSetQNetwork, q_values_of_one

OBS_SHAPE = (9, 15)
HIDDEN = (32, 32)
CLIP = 0.5
"""Small enough that random batches are clipped on most steps: the clipping is exercised."""


def twin_networks(network: type[nn.Module] = MLPQNetwork) -> tuple[nn.Module, nn.Module]:
    torch.manual_seed(0)
    first = network(OBS_SHAPE, HIDDEN)
    second = network(OBS_SHAPE, HIDDEN)
    second.load_state_dict(first.state_dict())
    return first, second


def loss_of(network: nn.Module, step: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(step)
    obs = torch.randn(16, *OBS_SHAPE, generator=generator)
    target = torch.randn(16, 3, generator=generator) * 10
    return ((network(obs) - target) ** 2).mean()


def torch_adam_steps(network: nn.Module, optimizer: torch.optim.Adam, steps: range) -> None:
    for step in steps:
        optimizer.zero_grad(set_to_none=True)
        loss_of(network, step).backward()
        nn.utils.clip_grad_norm_(network.parameters(), CLIP)
        optimizer.step()


def flat_adam_steps(network: nn.Module, optimizer: FlatAdam, steps: range) -> None:
    for step in steps:
        optimizer.zero_grad()
        loss_of(network, step).backward()
        optimizer.clip_grad_norm(CLIP)
        optimizer.step()


def assert_same_parameters(a: nn.Module, b: nn.Module) -> None:
    for (name, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-6, msg=name)


@pytest.mark.parametrize("network", [MLPQNetwork, ObjectSetQNetwork])
def test_flat_adam_trains_as_torch_adam_with_clipping(network):
    reference, ours = twin_networks(network)
    initial = [p.detach().clone() for p in ours.parameters()]
    torch_adam_steps(reference, torch.optim.Adam(reference.parameters(), lr=1e-3), range(50))
    flat_adam_steps(ours, FlatAdam(ours, lr=1e-3), range(50))
    assert_same_parameters(reference, ours)
    moved = [(p - q).abs().max().item()
             for p, q in zip(ours.parameters(), initial, strict=True)]
    assert min(moved) > 0, "some parameter never moved: its gradient missed the flat buffer"


def test_backward_writes_into_the_flat_gradient_buffer():
    network, _ = twin_networks()
    optimizer = FlatAdam(network, lr=1e-3)
    loss_of(network, 0).backward()
    assert optimizer.grads.abs().sum() > 0
    for p in network.parameters():
        assert p.grad.untyped_storage().data_ptr() == optimizer.grads.untyped_storage().data_ptr()
        assert p.untyped_storage().data_ptr() == optimizer.flat.untyped_storage().data_ptr()


def test_a_torch_adam_state_continues_in_flat_adam():
    """A checkpoint written before the flat optimizer: its moments and step count carry on."""
    reference, ours = twin_networks()
    adam = torch.optim.Adam(reference.parameters(), lr=1e-3)
    torch_adam_steps(reference, adam, range(20))
    ours.load_state_dict(reference.state_dict())
    flat = FlatAdam(ours, lr=0.5)
    flat.load_state_dict(adam.state_dict())
    assert flat.steps == 20 and flat.lr == pytest.approx(1e-3)
    torch_adam_steps(reference, adam, range(20, 40))
    flat_adam_steps(ours, flat, range(20, 40))
    assert_same_parameters(reference, ours)


def test_flat_adam_state_round_trips_through_a_weights_only_checkpoint(tmp_path):
    first, second = twin_networks()
    optimizer = FlatAdam(first, lr=1e-3)
    flat_adam_steps(first, optimizer, range(10))
    torch.save({"net": first.state_dict(), "opt": optimizer.state_dict()}, tmp_path / "c.pt")
    saved = torch.load(tmp_path / "c.pt", weights_only=True)
    second.load_state_dict(saved["net"])
    restored = FlatAdam(second, lr=0.1)
    restored.load_state_dict(saved["opt"])
    flat_adam_steps(first, optimizer, range(10, 20))
    flat_adam_steps(second, restored, range(10, 20))
    assert_same_parameters(first, second)


def test_numpy_forward_follows_training_and_loading():
    """Acting reads the parameters through numpy views: they must see every in-place update
    (a learning step, a loaded checkpoint), and the flattening that moved them."""
    network, other = twin_networks()
    obs = np.random.default_rng(0).normal(size=OBS_SHAPE).astype(np.float32)

    def torch_forward(net: nn.Module) -> np.ndarray:
        with torch.no_grad():
            return net(torch.from_numpy(obs).unsqueeze(0))[0].numpy()

    np.testing.assert_allclose(q_values_of_one(network, obs), torch_forward(network), rtol=1e-5)
    optimizer = FlatAdam(network, lr=1e-2)  # moves the parameters into its buffer
    flat_adam_steps(network, optimizer, range(5))
    np.testing.assert_allclose(q_values_of_one(network, obs), torch_forward(network), rtol=1e-5,
                               atol=1e-6)
    network.load_state_dict(other.state_dict())
    np.testing.assert_allclose(q_values_of_one(network, obs), torch_forward(other), rtol=1e-5,
                               atol=1e-6)
