"""Adam over one flat buffer: every parameter of a network, and its gradient, a view into one
contiguous tensor, so a learning step's optimizer work is a handful of tensor operations.

A Q-network here has a few small layers, and torch's Adam (even fused) walks them one by one
through hooks, parameter groups and per-tensor state: for a 128-128 MLP that bookkeeping cost
more than its arithmetic (about a sixth of a learning step, measured with
tests/bench/train_speed.py). With the parameters in one buffer, zeroing the gradients,
clipping their norm and the Adam update are each one operation on one tensor. The update is
Adam's (Kingma & Ba 2015), as ``torch.optim.Adam`` computes it without weight decay or amsgrad;
its state is saved as plain tensors (checkpoints load with ``weights_only=True``), and a state
dict of ``torch.optim.Adam`` (checkpoints written before this optimizer) loads too.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

BETAS = (0.9, 0.999)
EPS = 1e-8
"""torch.optim.Adam's defaults, which training has always used."""
SQRT_FLOOR = 1e-30
"""The second moment's floor under the square root. A parameter that never gets a gradient
(the weights of an always-zero input) has a second moment of exactly 0, or decays into the
denormal range, and the square root of those is several times slower than of a normal number
on this hardware (35 vs 135-980 us for 34,000 of them). Its root, 1e-15, is lost beside
eps * sqrt(bias correction) >= 3e-10; and such a parameter's first moment is as small."""
CLIP_EPS = 1e-6
"""Added to the norm before dividing, as ``torch.nn.utils.clip_grad_norm_`` does."""


def _views(flat: torch.Tensor, parameters: list[nn.Parameter]) -> list[torch.Tensor]:
    """``flat`` cut into one view per parameter, each of its shape, in order."""
    views, offset = [], 0
    for p in parameters:
        views.append(flat[offset:offset + p.numel()].view_as(p))
        offset += p.numel()
    return views


def flatten_weights(module: nn.Module) -> torch.Tensor:
    """Move every parameter of ``module`` into one flat buffer, returned. The Parameter objects
    stay the same, so the module, its state dict and anything holding a parameter still work."""
    parameters = list(module.parameters())
    flat = torch.cat([p.detach().reshape(-1) for p in parameters])
    for p, view in zip(parameters, _views(flat, parameters), strict=True):
        p.data = view
    return flat


def flatten_parameters(module: nn.Module) -> tuple[torch.Tensor, torch.Tensor]:
    """``flatten_weights``, and give each parameter a gradient that is a view into a second
    flat buffer (zeros); returns (parameters, gradients). Backward accumulates into the
    gradient views in place."""
    flat = flatten_weights(module)
    grads = torch.zeros_like(flat)
    parameters = list(module.parameters())
    for p, view in zip(parameters, _views(grads, parameters), strict=True):
        p.grad = view
    return flat, grads


class FlatAdam:
    """Adam with gradient-norm clipping for one module's parameters (``flatten_parameters``)."""

    def __init__(self, module: nn.Module, lr: float) -> None:
        self.parameters = list(module.parameters())
        self.flat, self.grads = flatten_parameters(module)
        self.exp_avg = torch.zeros_like(self.flat)
        self.exp_avg_sq = torch.zeros_like(self.flat)
        self._denominator = torch.zeros_like(self.flat)
        """Scratch, kept: a fresh buffer this size is mapped and faulted in on every step."""
        self.steps = 0
        self.lr = lr

    def zero_grad(self) -> None:
        self.grads.zero_()

    def clip_grad_norm(self, max_norm: float) -> None:
        """Scale the gradient down to norm ``max_norm`` when it is longer (no host sync)."""
        scale = (max_norm / (torch.linalg.vector_norm(self.grads) + CLIP_EPS)).clamp_(max=1.0)
        self.grads.mul_(scale)

    def step(self) -> None:
        beta1, beta2 = BETAS
        self.steps += 1
        self.exp_avg.lerp_(self.grads, 1 - beta1)
        self.exp_avg_sq.mul_(beta2).addcmul_(self.grads, self.grads, value=1 - beta2)
        bias_correction1 = 1 - beta1 ** self.steps
        root_correction2 = math.sqrt(1 - beta2 ** self.steps)
        # m / (sqrt(v) / c2 + eps) == c2 * m / (sqrt(v) + eps * c2): no division pass
        denominator = torch.clamp(self.exp_avg_sq, min=SQRT_FLOOR, out=self._denominator)
        denominator.sqrt_().add_(EPS * root_correction2)
        self.flat.addcdiv_(self.exp_avg, denominator,
                           value=-self.lr * root_correction2 / bias_correction1)

    def state_dict(self) -> dict[str, Any]:
        return {"kind": "flat-adam", "steps": self.steps, "lr": self.lr,
                "exp_avg": self.exp_avg.clone(), "exp_avg_sq": self.exp_avg_sq.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Ours, or ``torch.optim.Adam``'s (per-parameter moments, flattened in parameter
        order: the order its parameter group listed them)."""
        if state.get("kind") == "flat-adam":
            self.steps, self.lr = int(state["steps"]), float(state["lr"])
            self.exp_avg.copy_(state["exp_avg"])
            self.exp_avg_sq.copy_(state["exp_avg_sq"])
            return
        moments = [state["state"].get(i) for i in state["param_groups"][0]["params"]]
        if len(moments) != len(self.parameters):
            raise ValueError(f"optimizer state for {len(moments)} parameters, "
                             f"the network has {len(self.parameters)}")
        self.lr = float(state["param_groups"][0]["lr"])
        if any(m is None for m in moments):  # saved before its first step
            return
        self.steps = int(moments[0]["step"])
        self.exp_avg.copy_(torch.cat([m["exp_avg"].reshape(-1) for m in moments]))
        self.exp_avg_sq.copy_(torch.cat([m["exp_avg_sq"].reshape(-1) for m in moments]))
