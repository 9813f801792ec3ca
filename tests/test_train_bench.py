"""The training bench's floor argument: the matrix products it calls unavoidable are the ones it
counts (torch's own FLOP counter agrees), so its "out of reach" verdict rests on real arithmetic."""

from __future__ import annotations

import pytest
import torch
from torch.utils.flop_counter import FlopCounterMode

from tests.bench.train_speed import unavoidable_products


@pytest.mark.parametrize("double", [True, False])
def test_the_unavoidable_products_are_the_flops_counted(double: bool) -> None:
    layers = [torch.nn.Linear(135, 128), torch.nn.Linear(128, 128), torch.nn.Linear(128, 3)]
    products, flops = unavoidable_products(layers, batch=128, double=double)
    with FlopCounterMode(display=False) as counter:
        products()
    assert counter.get_total_flops() == flops
    one_forward = 2 * 128 * (135 * 128 + 128 * 128 + 128 * 3)
    hidden_input_gradients = 2 * 128 * (128 * 128 + 128 * 3)
    assert flops == (3 if double else 2) * one_forward + hidden_input_gradients
