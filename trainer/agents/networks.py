"""Q-networks: an MLP or an object-set network for the kinematics table, an Xception-style CNN
for top-down frames."""

from __future__ import annotations

import itertools

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

N_ACTIONS = 3


class MLPQNetwork(nn.Module):
    """Flattened object table -> hidden ReLU layers -> 3 Q-values.

    The forward pass calls the linear kernels directly instead of going through one module call
    per layer: at these sizes the per-call Python overhead is a large share of a training step.
    """

    def __init__(self, obs_shape: tuple[int, ...], hidden: tuple[int, ...]) -> None:
        super().__init__()
        width = int(torch.tensor(obs_shape).prod())
        layers = []
        for size in (*hidden, N_ACTIONS):
            layers.append(nn.Linear(width, size))
            width = size
        self.layers = nn.ModuleList(layers)
        self._params = [(layer.weight, layer.bias) for layer in layers]
        self._arrays: list[tuple[np.ndarray, np.ndarray]] = []
        self._arrays_of: list[int] = []

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.reshape(obs.shape[0], -1)
        last = len(self._params) - 1
        for i, (weight, bias) in enumerate(self._params):
            x = F.linear(x, weight, bias)
            if i < last:
                x = torch.relu(x)
        return x

    @torch.no_grad()
    def forward_keeping_activations(self, obs: torch.Tensor
                                    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """The Q-values and every layer's input, for ``backward_into`` (no autograd graph)."""
        x = obs.reshape(obs.shape[0], -1)
        inputs = []
        last = len(self._params) - 1
        for i, (weight, bias) in enumerate(self._params):
            inputs.append(x)
            x = torch.addmm(bias, x, weight.t())
            if i < last:
                x.clamp_(min=0.0)  # ReLU in place: the next layer's input keeps it
        return x, inputs

    @torch.no_grad()
    def backward_into(self, inputs: list[torch.Tensor], grad_q: torch.Tensor) -> None:
        """Back-propagate d(loss)/d(Q-values) through the layers by hand, writing (not adding)
        every parameter's ``.grad``: at a minibatch of 128 through three small layers,
        autograd's per-operation bookkeeping is a large share of a learning step (about a
        sixth, measured against the autograd version)."""
        grad = grad_q
        for i in range(len(self._params) - 1, -1, -1):
            weight, bias = self._params[i]
            x = inputs[i]
            if weight.grad is None or bias.grad is None:  # not flattened by an optimizer
                weight.grad, bias.grad = torch.empty_like(weight), torch.empty_like(bias)
            torch.mm(grad.t(), x, out=weight.grad)
            torch.sum(grad, dim=0, out=bias.grad)
            if i > 0:  # the input of layer i is the ReLU output of layer i - 1, >= 0: its
                # sign is ReLU's derivative (a float mask: bool masks are several times slower)
                grad = torch.mm(grad, weight).mul_(x.sign())

    def q_values_of_one(self, obs: np.ndarray) -> np.ndarray:
        """The forward pass of one observation in numpy, on views of the parameters (which
        training updates in place): torch's dispatch costs several times this small product,
        and the agent acts once per step."""
        pointers = [weight.data_ptr() for weight, _ in self._params]
        if pointers != self._arrays_of:  # new parameter storage (flattened, or loaded anew)
            self._arrays = [(w.detach().numpy().T, b.detach().numpy()) for w, b in self._params]
            self._arrays_of = pointers
        x = np.asarray(obs, dtype=np.float32).reshape(-1)
        last = len(self._arrays) - 1
        for i, (weight_t, bias) in enumerate(self._arrays):
            x = x @ weight_t + bias
            if i < last:
                x = np.maximum(x, 0.0)
        return x


class SeparableConv(nn.Module):
    """Depthwise then pointwise convolution: Xception's building block."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.depthwise = nn.Conv2d(in_channels, in_channels, 3, padding=1, groups=in_channels,
                                   bias=False)
        self.pointwise = nn.Conv2d(in_channels, out_channels, 1, bias=False)
        self.norm = nn.BatchNorm2d(out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(self.pointwise(self.depthwise(x)))


class XceptionBlock(nn.Module):
    """Two separable convolutions and a max-pool, with a strided 1x1 residual shortcut."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.ReLU(), SeparableConv(in_channels, out_channels),
            nn.ReLU(), SeparableConv(out_channels, out_channels),
            nn.MaxPool2d(3, stride=2, padding=1),
        )
        self.shortcut = nn.Sequential(
            nn.Conv2d(in_channels, out_channels, 1, stride=2, bias=False),
            nn.BatchNorm2d(out_channels),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.shortcut(x)


class XceptionQNetwork(nn.Module):
    """A small Xception (Chollet 2017) sized for a 128x64 frame, trained from scratch as the
    study did: entry flow (two plain convs, separable residual blocks), global average pooling,
    a linear head of 3 Q-values. Input: H x W x 3 uint8."""

    def __init__(self, obs_shape: tuple[int, ...], widths: tuple[int, ...] = (32, 64, 96)) -> None:
        super().__init__()
        self.entry = nn.Sequential(
            nn.Conv2d(3, 16, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(16), nn.ReLU(),
            nn.Conv2d(16, widths[0], 3, padding=1, bias=False), nn.BatchNorm2d(widths[0]),
        )
        blocks = [XceptionBlock(a, b) for a, b in itertools.pairwise(widths)]
        self.blocks = nn.Sequential(*blocks, nn.ReLU())
        self.head = nn.Linear(widths[-1], N_ACTIONS)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.permute(0, 3, 1, 2).float() / 255.0
        x = self.blocks(self.entry(x))
        return self.head(x.mean(dim=(2, 3)))


class ObjectSetQNetwork(nn.Module):
    """Deep Sets (Zaheer et al. 2017) over the object table: every object row, beside the ego
    row, goes through one shared encoder; the encodings of present rows are summed and
    max-pooled; the ego row and the pooled features go through the head to 3 Q-values.

    The Q-values then do not depend on the order a scenario lists its objects, and an absent
    (padding) row contributes nothing, whatever it holds: a policy over many scenarios need not
    learn every ordering of the same scene, as the flat MLP must. Rows: ego first, then objects,
    column 0 the ``present`` flag (``trainer.observations``)."""

    def __init__(self, obs_shape: tuple[int, ...], hidden: tuple[int, ...]) -> None:
        super().__init__()
        _, features = obs_shape
        width = hidden[0]
        self.encoder = nn.Sequential(nn.Linear(2 * features, width), nn.ReLU(),
                                     nn.Linear(width, width), nn.ReLU())
        layers: list[nn.Module] = []
        size = features + 2 * width
        for out in (*hidden[1:], N_ACTIONS):
            layers += [nn.Linear(size, out), nn.ReLU()]
            size = out
        self.head = nn.Sequential(*layers[:-1])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        ego, objects = obs[:, 0], obs[:, 1:]
        present = objects[..., :1]
        pairs = torch.cat([objects, ego.unsqueeze(1).expand_as(objects)], dim=-1)
        encoded = self.encoder(pairs) * present  # ReLU output >= 0: an absent row is all zero
        pooled = torch.cat([ego, encoded.sum(dim=1), encoded.amax(dim=1)], dim=-1)
        return self.head(pooled)


def q_values_of_one(network: nn.Module, obs: np.ndarray) -> np.ndarray:
    """The Q-values of one observation, without gradients (the flat MLP's numpy pass, else
    torch's)."""
    if isinstance(network, MLPQNetwork):
        return network.q_values_of_one(obs)
    with torch.inference_mode():
        return network(torch.as_tensor(obs).unsqueeze(0))[0].numpy()


def build_q_network(obs_kind: str, obs_shape: tuple[int, ...], hidden: tuple[int, ...],
                    network: str = "flat") -> nn.Module:
    """The Q-network for an observation kind: the Xception CNN for frames; for the object
    table the flat MLP, or (``network="objects"``) the order-free object-set network."""
    if obs_kind == "rgb":
        return XceptionQNetwork(obs_shape)
    if network == "objects":
        return ObjectSetQNetwork(obs_shape, hidden)
    return MLPQNetwork(obs_shape, hidden)
