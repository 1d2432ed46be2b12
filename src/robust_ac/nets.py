"""Networks over observations: the MLP, one-hot encoding and its index fast path, the
ensemble MLP, and the initialisation helpers of the learners' networks.

A ``Discrete`` observation is a state index; a network one-hot encodes it, as SB3's
``preprocess_obs`` does, so one MLP class serves tabular and feature observations. The
one-hot product ``one_hot(s) @ W.T`` is column ``s`` of the first layer's weight, so an
``ObsMLP`` over indices gathers that column instead of multiplying by zeros.
"""

from __future__ import annotations

import itertools
import math

import torch
from torch import Tensor, nn

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                                           "sigmoid": nn.Sigmoid}


def one_hot(states: Tensor, n_states: int, dtype: torch.dtype) -> Tensor:
    """One-hot state features (B, n)."""
    return nn.functional.one_hot(states, n_states).to(dtype)


def mlp(n_in: int, n_out: int, hidden: tuple[int, ...], activation: str,
        dtype: torch.dtype) -> nn.Sequential:
    """A multilayer perceptron ``n_in -> hidden... -> n_out``."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    layers: list[nn.Module] = []
    sizes = (n_in, *hidden)
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Linear(a, b, dtype=dtype), ACTIVATIONS[activation]()]
    layers.append(nn.Linear(sizes[-1], n_out, dtype=dtype))
    return nn.Sequential(*layers)


class ObsMLP(nn.Sequential):
    """``MLP(x)`` for float features (B, n_in), or ``MLP(one_hot(s))`` for indices (B,) when
    ``index_input`` (the observation space is ``Discrete(n_in)``). The layers are those of
    ``mlp`` (same state-dict keys)."""

    def __init__(self, n_in: int, n_out: int, hidden: tuple[int, ...], activation: str,
                 dtype: torch.dtype = torch.float64, index_input: bool = False) -> None:
        super().__init__(*mlp(n_in, n_out, tuple(hidden), activation, dtype))
        self.n_in, self.index_input, self.dtype = n_in, index_input, dtype

    def forward(self, obs: Tensor | None = None) -> Tensor:
        """The network's output for ``obs``; ``None`` means every index (index input only)."""
        layers = list(self)
        if not self.index_input:
            if obs is None:
                raise ValueError("obs=None (every state) needs index observations")
            x = obs.to(self.dtype)
            for layer in layers:
                x = layer(x)
            return x
        first = layers[0]
        assert isinstance(first, nn.Linear)
        x = (first.weight.T if obs is None else first.weight.T[obs]) + first.bias
        for layer in layers[1:]:
            x = layer(x)
        return x

    def one_hot_forward(self, states: Tensor) -> Tensor:
        """``forward`` computed literally as ``MLP(one_hot(s))`` (the reference for indices)."""
        x = one_hot(states, self.n_in, self.dtype)
        for layer in self:
            x = layer(x)
        return x


class EnsembleMLP(nn.Module):
    """``members`` independent MLPs ``n_in -> hidden... -> n_out`` evaluated as one: each
    layer is a batched matrix product over the members (SAC's twin critics in one call).
    ``forward(x)``: x (B, n_in), shared by every member, or (members, B, n_in) -> (members, B,
    n_out). Each member is initialised as ``nn.Linear`` is (weights and biases uniform in
    ``±1/sqrt(fan_in)``); ``member(i)`` is member i as a plain ``mlp``."""

    def __init__(self, n_in: int, n_out: int, hidden: tuple[int, ...], activation: str,
                 members: int, dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
        sizes = (n_in, *hidden, n_out)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for a, b in itertools.pairwise(sizes):
            bound = 1.0 / a**0.5
            self.weights.append(nn.Parameter(torch.empty(members, a, b, dtype=dtype)
                                             .uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(members, 1, b, dtype=dtype)
                                            .uniform_(-bound, bound)))
        self.activation = ACTIVATIONS[activation]()
        self.members, self.activation_name, self.dtype = members, activation, dtype

    def forward(self, x: Tensor) -> Tensor:
        x = x.to(self.dtype)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w) if x.dim() == 3 else torch.matmul(x, w) + b
            if i < last:
                x = self.activation(x)
        return x

    def member(self, i: int) -> nn.Sequential:
        """Member ``i`` as an ``mlp`` with a copy of its weights (the reference in tests)."""
        sizes = [int(w.shape[1]) for w in self.weights] + [int(self.weights[-1].shape[2])]
        net = mlp(sizes[0], sizes[-1], tuple(sizes[1:-1]), self.activation_name, self.dtype)
        linears = [m for m in net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for layer, w, b in zip(linears, self.weights, self.biases, strict=True):
                layer.weight.copy_(w[i].T)
                layer.bias.copy_(b[i, 0])
        return net


# ------------------------------------------------------------------ initialisation helpers
def orthogonal_init(net: nn.Module, head_gain: float) -> None:
    """CleanRL's ``layer_init``: orthogonal weights (gain √2, the head ``head_gain``), zero
    biases."""
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    for i, layer in enumerate(linears):
        nn.init.orthogonal_(layer.weight, head_gain if i == len(linears) - 1 else math.sqrt(2))
        nn.init.zeros_(layer.bias)


def scale_policy_head(policy: nn.Module, scale: float) -> None:
    """Multiply an MLP policy's output layer (the last layer of its ``net``) by ``scale`` and
    zero its bias (``scale < 1``): a near-uniform initial policy (a centred Gaussian mean),
    as SB3 and CleanRL initialise theirs (gain 0.01). ``scale = 1``, or a policy without a
    ``net`` (a table), leaves PyTorch's initialisation untouched."""
    net = getattr(policy, "net", None)
    if scale == 1.0 or net is None:
        return
    head = list(net)[-1]
    assert isinstance(head, torch.nn.Linear)
    with torch.no_grad():
        head.weight.mul_(scale)
        head.bias.zero_()
