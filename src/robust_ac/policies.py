"""Policy classes as ``nn.Module``s over observations: direct, softmax and MLP.

Every policy maps a batch of observations to action probabilities (``probs``). Over a
``Discrete`` observation space (state indices) it also gives its full (n, A) table
(``matrix``) for exact evaluation; the direct and softmax classes exist only there, the MLP
takes indices (one-hot, ``robust_ac.nets``) or float features. Only the direct class is
constrained (each row in the simplex); ``project_`` restores that after a gradient step.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor, nn

from robust_ac.nets import ObsMLP


def project_simplex(x: Tensor) -> Tensor:
    """Euclidean projection of each row of ``x`` onto the probability simplex (sort-based)."""
    k = x.shape[-1]
    u = torch.sort(x, dim=-1, descending=True).values
    css = torch.cumsum(u, dim=-1) - 1.0
    idx = torch.arange(1, k + 1, dtype=x.dtype, device=x.device)
    cond = u - css / idx > 0
    rho = cond.to(x.dtype).cumsum(-1).argmax(-1, keepdim=True)  # last index where cond holds
    theta = css.gather(-1, rho) / (rho + 1).to(x.dtype)
    return torch.clamp(x - theta, min=0.0)


class ObservationNormalizer(nn.Module):
    """``clip((o - mean) / sqrt(var + 1e-8), ±clip)`` with running moments of the
    observations seen (SB3's ``VecNormalize`` observation rule; ``update`` is Chan et al.'s
    parallel mean/variance update)."""

    mean: Tensor
    var: Tensor
    count: Tensor

    def __init__(self, width: int, clip: float = 10.0, dtype: torch.dtype = torch.float64
                 ) -> None:
        super().__init__()
        self.clip = float(clip)
        self.register_buffer("mean", torch.zeros(width, dtype=dtype))
        self.register_buffer("var", torch.ones(width, dtype=dtype))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    def forward(self, obs: Tensor) -> Tensor:
        x = (obs.to(self.mean.dtype) - self.mean) / torch.sqrt(self.var + 1e-8)
        return x.clamp(-self.clip, self.clip)

    @torch.no_grad()
    def update(self, obs: Tensor) -> None:
        """Fold a batch of observations (N, width) into the running moments."""
        x = obs.reshape(-1, self.mean.shape[0]).to(self.mean.dtype)
        n = float(x.shape[0])
        if n == 0:
            return
        mean, var = x.mean(0), x.var(0, unbiased=False)
        total = float(self.count) + n
        delta = mean - self.mean
        m2 = self.var * float(self.count) + var * n + delta**2 * float(self.count) * n / total
        self.mean += delta * n / total
        self.var.copy_(m2 / total)
        self.count.fill_(total)


class Policy(nn.Module):
    """Base class: a stochastic policy ``π_θ(a|o)`` over ``n_inputs`` observation features
    (the number of states for index observations) and ``n_actions`` discrete actions."""

    constrained: bool = False
    continuous: bool = False  # a Box action space (GaussianPolicy)
    index_input: bool = True  # observations are state indices (a Discrete space)
    spec: dict[str, Any]  # make_policy's arguments, set by make_policy

    def __init__(self, n_inputs: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__()
        self.n_states, self.n_actions, self.dtype = n_inputs, n_actions, dtype

    def probs(self, obs: Tensor) -> Tensor:
        """``π(.|o)`` for each observation in ``obs`` (B,) or (B, n_inputs), shape (B, A)."""
        raise NotImplementedError

    def normalize_observations(self, clip: float = 10.0) -> None:
        """From now on, observations pass through a running normaliser (``obs_norm``,
        saved with the policy) before the network (feature observations only)."""
        if self.index_input:
            raise ValueError("index observations are one-hot encoded: nothing to normalise")
        self.obs_norm = ObservationNormalizer(self.n_states, clip, self.dtype)
        self.spec["obs_norm_clip"] = float(clip)

    def inputs(self, obs: Tensor) -> Tensor:
        """What the network sees of ``obs``: normalised where ``normalize_observations``
        was called, else ``obs`` itself."""
        norm = self._modules.get("obs_norm")
        return obs if norm is None else norm(obs)

    def forward(self, obs: Tensor) -> Tensor:
        return self.probs(obs)

    def matrix(self) -> Tensor:
        """The full table ``π(a|s)``, shape (n, A) (index observations only)."""
        if not self.index_input:
            raise ValueError("a policy over feature observations has no state table")
        device = next(self.parameters()).device
        return self.probs(torch.arange(self.n_states, device=device))

    def project_(self) -> None:
        """Map the parameters back onto their constraint set (a no-op when unconstrained)."""


class DirectPolicy(Policy):
    """``π(a|s) = θ[s, a]`` with ``θ`` in the product of simplices (paper §4); uniform start."""

    constrained = True

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.theta = nn.Parameter(torch.full((n_states, n_actions), 1.0 / n_actions, dtype=dtype))

    def probs(self, states: Tensor) -> Tensor:
        return self.theta[states]

    def matrix(self) -> Tensor:
        return self.theta

    @torch.no_grad()
    def project_(self) -> None:
        self.theta.copy_(project_simplex(self.theta))


class SoftmaxPolicy(Policy):
    """``π(.|s) = softmax(θ[s])`` (tabular softmax); uniform start."""

    def __init__(self, n_states: int, n_actions: int, dtype: torch.dtype = torch.float64):
        super().__init__(n_states, n_actions, dtype)
        self.logits = nn.Parameter(torch.zeros(n_states, n_actions, dtype=dtype))

    def probs(self, states: Tensor) -> Tensor:
        return torch.softmax(self.logits[states], dim=-1)


class MLPPolicy(Policy):
    """``π(.|o) = softmax(MLP(o))``, ``o`` one-hot for index observations; the paper's actor
    has one hidden layer of 15."""

    def __init__(self, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (15,),
                 activation: str = "tanh", dtype: torch.dtype = torch.float64,
                 index_input: bool = True):
        super().__init__(n_inputs, n_actions, dtype)
        self.index_input = index_input
        self.net = ObsMLP(n_inputs, n_actions, tuple(hidden), activation, dtype, index_input)

    def logits(self, obs: Tensor) -> Tensor:
        """The unnormalised log-probabilities (B, A)."""
        return self.net(self.inputs(obs))

    def probs(self, obs: Tensor) -> Tensor:
        return torch.softmax(self.logits(obs), dim=-1)

    def matrix(self) -> Tensor:
        if not self.index_input:
            return super().matrix()
        return torch.softmax(self.net(), dim=-1)


class GaussianPolicy(Policy):
    """``π(.|o) = N(MLP(o), diag(exp(log_std))^2)`` over a Box of ``n_actions`` dimensions:
    a state-dependent mean and a learned state-independent log-std (SB3's and CleanRL's
    default, initialised to 0). A draw is CLIPPED to ``[low, high]`` before it reaches the
    env (as SB3's PPO and CleanRL do; no tanh squashing), and the critic is fitted to the
    clipped action; ``log_prob`` is that of the unclipped draw (the likelihood-ratio
    estimator's score, docs/method.md §5). ``mean="tanh"`` keeps the mean itself inside a
    finite Box, ``μ = c + h tanh(MLP(o))`` (c, h the Box's centre and half-width), so that a
    share of the draws always lands inside it (``linear``: ``μ = MLP(o)``, which can leave
    the Box, where every draw clips to the same action and the gradient vanishes)."""

    continuous = True
    low: Tensor
    high: Tensor

    def __init__(self, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (64, 64),
                 activation: str = "tanh", dtype: torch.dtype = torch.float64,
                 index_input: bool = False, low: list[float] | None = None,
                 high: list[float] | None = None, log_std_init: float = 0.0,
                 mean: str = "linear"):
        super().__init__(n_inputs, n_actions, dtype)
        if mean not in ("linear", "tanh"):  # squashed: SquashedGaussianPolicy
            raise ValueError(f"the Gaussian mean must be linear or tanh, got {mean!r}")
        self.index_input = index_input
        self.net = ObsMLP(n_inputs, n_actions, tuple(hidden), activation, dtype, index_input)
        self.log_std = nn.Parameter(torch.full((n_actions,), float(log_std_init), dtype=dtype))
        inf = float("inf")
        self.register_buffer("low", torch.tensor(low or [-inf] * n_actions, dtype=dtype))
        self.register_buffer("high", torch.tensor(high or [inf] * n_actions, dtype=dtype))
        self.squash_mean = mean == "tanh"
        if self.squash_mean and not bool(torch.isfinite(self.low).all()
                                         and torch.isfinite(self.high).all()):
            raise ValueError("a tanh-bounded Gaussian mean needs a finite Box")

    def mean(self, obs: Tensor) -> Tensor:
        """The mean action (B, n_actions) (unclipped; inside the Box with ``mean="tanh"``)."""
        out = self.net(self.inputs(obs))
        if not self.squash_mean:
            return out
        half = 0.5 * (self.high - self.low)
        return self.low + half + half * torch.tanh(out)

    def clip(self, actions: Tensor) -> Tensor:
        """Actions clipped to the Box, as the env receives them."""
        return torch.maximum(torch.minimum(actions, self.high), self.low)

    def sample_raw(self, obs: Tensor, generator: torch.Generator, size: int = 1) -> Tensor:
        """``size`` unclipped draws per observation, (size, B, n_actions), no gradient."""
        with torch.no_grad():
            mean = self.mean(obs)
            eps = torch.randn((size, *mean.shape), generator=generator, dtype=mean.dtype,
                              device=mean.device)
            return mean + self.log_std.exp() * eps

    def log_prob(self, obs: Tensor, raw_actions: Tensor) -> Tensor:
        """``log π(a|o)`` of unclipped actions (..., B, n_actions) -> (..., B)."""
        mean, log_std = self.mean(obs), self.log_std
        z = (raw_actions - mean) / log_std.exp()
        return (-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    def probs(self, obs: Tensor) -> Tensor:
        raise ValueError("a Gaussian policy has no action probabilities (continuous actions)")


class SquashedGaussianPolicy(GaussianPolicy):
    """SAC's actor (Haarnoja et al. 2018, App. C): ``a = c + h tanh(u)``, ``u ~ N(μ(o),
    diag σ(o)²)``, ``c``, ``h`` the Box's centre and half-width; ``μ`` and ``log σ`` are the two
    halves of one MLP's output (two heads on a shared trunk), ``log σ`` clamped to ``[-20, 2]``
    (SB3's). Every draw lies inside the Box (``clip`` is a no-op), the deterministic action
    ``mean`` is ``c + h tanh(μ)`` (SB3's ``predict(deterministic=True)``), and ``log_prob`` is
    the density of the *normalised* action ``tanh(u)`` in ``[-1, 1]^d`` with the change of
    variables: ``log N(u; μ, σ) - Σ log(1 - tanh(u)²)`` (SB3's convention, so that a target
    entropy ``-dim(A)`` means the same on every Box)."""

    LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0

    def __init__(self, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (256, 256),
                 activation: str = "relu", dtype: torch.dtype = torch.float32,
                 index_input: bool = False, low: list[float] | None = None,
                 high: list[float] | None = None):
        # Policy's constructor, not GaussianPolicy's: no state-independent log-std here
        Policy.__init__(self, n_inputs, n_actions, dtype)
        self.index_input = index_input
        self.net = ObsMLP(n_inputs, 2 * n_actions, tuple(hidden), activation, dtype,
                          index_input)
        if low is None or high is None or not all(math.isfinite(x) for x in [*low, *high]):
            raise ValueError("a tanh-squashed Gaussian needs a finite Box")
        self.register_buffer("low", torch.tensor(low, dtype=dtype))
        self.register_buffer("high", torch.tensor(high, dtype=dtype))
        self.squash_mean = True

    def gaussian(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """``(μ, log σ)`` of the pre-squash Gaussian, each (B, n_actions)."""
        out = self.net(self.inputs(obs))
        mu, log_std = out.chunk(2, dim=-1)
        return mu, log_std.clamp(self.LOG_STD_MIN, self.LOG_STD_MAX)

    def to_box(self, y: Tensor) -> Tensor:
        """A normalised action ``y`` in ``[-1, 1]^d`` in the Box's units: ``c + h y``."""
        half = 0.5 * (self.high - self.low)
        return self.low + half + half * y

    def from_box(self, actions: Tensor) -> Tensor:
        """The normalised action ``(a - c) / h`` of an action in the Box's units."""
        half = 0.5 * (self.high - self.low)
        return (actions - self.low - half) / half

    def mean(self, obs: Tensor) -> Tensor:
        """The deterministic action ``c + h tanh(μ(o))`` (B, n_actions)."""
        return self.to_box(torch.tanh(self.gaussian(obs)[0]))

    def rsample(self, obs: Tensor, generator: torch.Generator, size: int = 1
                ) -> tuple[Tensor, Tensor]:
        """``size`` reparameterised draws per observation: the normalised actions
        ``tanh(u)`` (size, B, n_actions) and their ``log π`` (size, B), with gradient."""
        mu, log_std = self.gaussian(obs)
        eps = torch.randn((size, *mu.shape), generator=generator, dtype=mu.dtype,
                          device=mu.device)
        u = mu + log_std.exp() * eps
        return torch.tanh(u), squashed_log_prob(u, mu, log_std)

    def sample_raw(self, obs: Tensor, generator: torch.Generator, size: int = 1) -> Tensor:
        """``size`` draws per observation in the Box's units (size, B, n_actions), no
        gradient (inside the Box: nothing to clip)."""
        with torch.no_grad():
            return self.to_box(self.rsample(obs, generator, size)[0])

    def log_prob(self, obs: Tensor, raw_actions: Tensor) -> Tensor:
        """``log π`` (normalised units, see the class) of actions in the Box's units
        (..., B, n_actions) -> (..., B), through ``u = atanh((a - c) / h)``."""
        mu, log_std = self.gaussian(obs)
        y = self.from_box(raw_actions).clamp(-1.0 + 1e-6, 1.0 - 1e-6)
        return squashed_log_prob(torch.atanh(y), mu, log_std)


def squashed_log_prob(u: Tensor, mu: Tensor, log_std: Tensor) -> Tensor:
    """``log N(u; μ, σ) - Σ_i log(1 - tanh(u_i)²)`` summed over the last dim: the density of
    ``tanh(u)``. ``log(1 - tanh²u) = 2 (log 2 - u - softplus(-2u))``, exact and stable for
    large ``|u|`` (SB3 adds 1e-6 inside the log instead)."""
    z = (u - mu) / log_std.exp()
    gauss = (-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
    correction = 2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))
    return gauss - correction.sum(-1)


POLICIES = ("direct", "softmax", "mlp")
GAUSSIAN_MEANS = ("linear", "tanh", "squashed")


def make_policy(kind: str, n_inputs: int, n_actions: int, hidden: tuple[int, ...] = (15,),
                activation: str = "tanh", dtype: torch.dtype = torch.float64,
                index_input: bool = True, box: tuple[list[float], list[float]] | None = None,
                gaussian_mean: str = "linear") -> Policy:
    """A policy of class ``kind`` in ``POLICIES`` (direct and softmax: index input only).
    With ``box = (low, high)`` (a Box action space of ``n_actions`` dimensions) ``mlp`` is
    the ``GaussianPolicy`` (its mean ``gaussian_mean``, one of ``GAUSSIAN_MEANS``;
    ``squashed``: SAC's ``SquashedGaussianPolicy``)."""
    if box is not None:
        if kind != "mlp":
            raise ValueError(f"policy {kind!r} needs discrete actions; this env's actions are "
                             "continuous: use the mlp policy (Gaussian)")
        gauss = (SquashedGaussianPolicy(n_inputs, n_actions, tuple(hidden), activation,
                                        dtype, index_input, box[0], box[1])
                 if gaussian_mean == "squashed" else
                 GaussianPolicy(n_inputs, n_actions, tuple(hidden), activation, dtype,
                                index_input, box[0], box[1], mean=gaussian_mean))
        gauss.spec = {"kind": "gaussian", "n_inputs": n_inputs, "n_actions": n_actions,
                      "hidden": list(hidden), "activation": activation,
                      "index_input": index_input, "box": [list(box[0]), list(box[1])],
                      "mean": gaussian_mean, "dtype": str(dtype).removeprefix("torch.")}
        return gauss
    if kind in ("direct", "softmax") and not index_input:
        raise ValueError(f"policy {kind!r} is a table over states; this env's observations "
                         "are features: use the mlp policy")
    policy: Policy
    if kind == "direct":
        policy = DirectPolicy(n_inputs, n_actions, dtype)
    elif kind == "softmax":
        policy = SoftmaxPolicy(n_inputs, n_actions, dtype)
    elif kind == "mlp":
        policy = MLPPolicy(n_inputs, n_actions, tuple(hidden), activation, dtype, index_input)
    else:
        raise ValueError(f"policy must be one of {POLICIES}, got {kind!r}")
    # what make_policy needs to build it again (robust_ac.policy_io)
    policy.spec = {"kind": kind, "n_inputs": n_inputs, "n_actions": n_actions,
                   "hidden": list(hidden), "activation": activation, "index_input": index_input,
                   "dtype": str(dtype).removeprefix("torch.")}
    return policy
