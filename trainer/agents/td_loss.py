"""The TD loss of a minibatch and its gradient with respect to the chosen actions' Q-values,
in closed form: what ``F.smooth_l1_loss`` / ``F.mse_loss`` (mean over the batch, optionally
importance-weighted) and their backward compute, for a learner that back-propagates by hand
(``MLPQNetwork.backward_into``)."""

from __future__ import annotations

from typing import Literal

import torch

LossKind = Literal["huber", "mse"]
HUBER_BETA = 1.0
"""``smooth_l1_loss``'s default: quadratic inside |error| < 1, linear outside."""


def td_loss_and_gradient(q: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None,
                         kind: LossKind) -> tuple[float, torch.Tensor]:
    """The mean loss of ``q`` against ``target`` (each row weighted when ``weights`` is given)
    and d(loss)/d(q)."""
    error = q - target
    if kind == "huber":
        size = error.abs()
        per_row = torch.where(size < HUBER_BETA, 0.5 * error * error / HUBER_BETA,
                              size - 0.5 * HUBER_BETA)
        gradient = error.clamp(-HUBER_BETA, HUBER_BETA).div_(HUBER_BETA)
    else:
        per_row = error * error
        gradient = error * 2.0
    if weights is not None:
        per_row = per_row * weights
        gradient.mul_(weights)
    return float(per_row.mean()), gradient.div_(len(q))
