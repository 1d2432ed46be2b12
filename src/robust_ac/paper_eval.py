"""The paper's estimate of ``J(θ_t)`` (§7.1): tabular smoothed robust TD (Alg. 5), repeated.

The paper plots, for the policy ``θ_t`` stored at each time step, the 5/50/95 percentiles of
30 estimates of ``J`` obtained by running Alg. 5 with 200 samples each. Alg. 5 (reward form,
docs/method.md §1), from ``s_0 ~ ρ`` on one chain of the nominal kernel:

    a_t ~ π(.|s_t), observe r_t, s_{t+1}
    V_t(s) = Σ_a π(a|s) Q_t(s,a)                           for every s
    Q_{t+1}(s_t,a_t) = Q_t(s_t,a_t) + α_t (r_t + γ(1-R) V_t(s_{t+1}) + γR smin_σ(V_t)
                                              - Q_t(s_t,a_t))

and the estimate is ``Ĵ = Σ_s ρ(s) V_T(s)``. The paper does not state ``α_t`` nor ``Q_0``:
we use ``Q_0 = 0`` and the rescaled-linear step ``α_t = 1 / (1 + (1-γ)(N_t - 1))`` with
``N_t`` the visit count of ``(s_t, a_t)`` (Robbins-Monro per pair; the plain ``1/N`` averages
in the early near-zero bootstraps and converges very slowly for γ near 1). A terminating transition
bootstraps its nominal part with 0 and the chain restarts from ``ρ``; where the MDP can
terminate, the terminal outcome (value 0) is one of nature's choices in ``smin``.

With 200 samples a tabular Q is far from converged on any but the smallest MDPs (G(12,6) has
72 state-action pairs, Taxi 3000), so the estimate is biased towards ``Q_0 = 0``: this is the
paper's protocol, reported as such next to our exact evaluation (``robust_ac.evaluation``).

Everything is batched: all policies × all repeats advance as one batch of chains, with
tensor ops only (one Python loop over the ``samples`` time steps). ``estimate_run`` applies
it to the policies a run saved (``save_policies=true``), cached in the run dir;
``estimate_runs`` to several runs in parallel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from robust_ac.envs.simulator import BatchedSimulator
from robust_ac.mdp import TabularMDP
from robust_ac.run_dir import read_config
from robust_ac.targets import td_target
from robust_ac.uncertainty import RContamination, check_sigma, soft_min

PAPER_SAMPLES = 200  # Alg. 5 time steps per estimate (paper §7.1)
PAPER_REPEATS = 30  # estimates per policy (paper §7.1)


def _estimate_chunk(mdp: TabularMDP, policies: Tensor, R: float, sigma: float, samples: int,
                    repeats: int, generator: torch.Generator) -> Tensor:
    """Alg. 5 estimates for ``policies`` (L, n, A): a (L, repeats) tensor."""
    L, n, A = policies.shape
    B = L * repeats
    sim = BatchedSimulator(mdp, generator)
    pol = policies.unsqueeze(1)  # (L, 1, n, A): broadcast over the repeats
    cum = torch.cumsum(policies.clamp(min=0.0), dim=-1)
    cum = (cum / cum[..., -1:]).repeat_interleave(repeats, dim=0)  # (B, n, A)
    Q = torch.zeros(L, repeats, n, A, dtype=torch.float64)
    counts = torch.zeros(B, n * A, dtype=torch.float64)
    flatQ = Q.view(B, n * A)
    chain = torch.arange(B)
    gamma, term = mdp.gamma, mdp.can_terminate
    s = sim.reset(B)
    for _ in range(samples):
        u = torch.rand(B, 1, generator=generator, dtype=torch.float64)
        a = torch.searchsorted(cum[chain, s], u, right=True).squeeze(1).clamp_(max=A - 1)
        s_next, r, terminated, *_ = sim.step(s, a)
        V = (pol * Q).sum(-1).view(B, n)  # V_t(s) for every state of every chain
        worst = soft_min(V, sigma, term)
        target = td_target(r, V[chain, s_next], terminated, gamma, R, worst)
        idx = s * A + a
        counts[chain, idx] += 1.0
        q = flatQ[chain, idx]
        flatQ[chain, idx] = q + (target - q) / (1.0 + (1.0 - gamma) * (counts[chain, idx] - 1.0))
        s = s_next
    V = (pol * Q).sum(-1)  # (L, repeats, n)
    return V @ mdp.rho


def paper_estimates(mdp: TabularMDP, policies: Tensor, R: float, sigma: float = math.inf,
                    samples: int = PAPER_SAMPLES, repeats: int = PAPER_REPEATS,
                    seed: int = 0, max_chains: int = 4096) -> Tensor:
    """``repeats`` Alg. 5 estimates of ``J`` for each policy in ``policies`` (L, n, A) or (n, A).

    Returns a float64 tensor (L, repeats) (or (repeats,) for one policy). ``sigma = inf`` is
    the hard min, i.e. robust TD estimating the robust ``J`` the trainer evaluates exactly.
    ``max_chains`` bounds how many chains run at once (memory: chains × n × A floats).
    """
    R = RContamination(R).R
    sigma = check_sigma(sigma)
    if samples < 1 or repeats < 1:
        raise ValueError(f"samples and repeats must be >= 1, got {samples}, {repeats}")
    policies = torch.as_tensor(policies, dtype=torch.float64)
    single = policies.ndim == 2
    if single:
        policies = policies.unsqueeze(0)
    if policies.shape[1:] != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"policies must have shape (L, {mdp.n_states}, {mdp.n_actions}), "
                         f"got {tuple(policies.shape)}")
    generator = torch.Generator().manual_seed(int(seed))
    per_chunk = max(1, max_chains // repeats)
    out = [_estimate_chunk(mdp, policies[i:i + per_chunk], R, sigma, samples, repeats,
                           generator) for i in range(0, policies.shape[0], per_chunk)]
    est = torch.cat(out, dim=0)
    return est[0] if single else est


POLICIES_FILE = "policies.npz"


class PolicyLog:
    """The policy table at every log step of a run (``save_policies=true``): ``policies.npz``
    with ``iterations`` (L,) and ``policies`` (L, n, A), the input of ``paper_estimates``.

    ``save`` rewrites the file (the trainer calls it with every checkpoint); a resumed run
    keeps the saved entries up to the iteration it resumes from.
    """

    def __init__(self, out_dir: str | Path, resume_from: int | None = None) -> None:
        self.path = Path(out_dir) / POLICIES_FILE
        self.iterations: list[int] = []
        self.policies: list[np.ndarray] = []
        if resume_from is not None and self.path.exists():
            iters, pols = load_policies(self.path)
            keep = iters <= resume_from
            self.iterations = [int(t) for t in iters[keep]]
            self.policies = list(pols[keep])

    def add(self, iteration: int, policy: Tensor) -> None:
        self.iterations.append(int(iteration))
        self.policies.append(np.asarray(policy.detach().cpu().numpy(), dtype=np.float64))

    def save(self) -> None:
        if not self.policies:
            return
        tmp = self.path.with_name(f".{POLICIES_FILE}.tmp.npz")
        np.savez_compressed(tmp, iterations=np.asarray(self.iterations, dtype=np.int64),
                            policies=np.stack(self.policies))
        tmp.replace(self.path)


def load_policies(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(iterations (L,), policies (L, n, A))`` from a run's ``policies.npz``."""
    with np.load(Path(path)) as data:
        return data["iterations"], data["policies"]


PAPER_CACHE = "paper_eval.npz"


def estimate_run(run_dir: str | Path, samples: int = PAPER_SAMPLES,
                 repeats: int = PAPER_REPEATS, seed: int = 0,
                 sigma: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """``(iterations (L,), estimates (L, repeats))``: Alg. 5 estimates of J for the policy
    saved at every log step of a run (``save_policies=true``), at the run's R, on its
    ``mdp.npz``; cached in the run dir as ``paper_eval.npz``."""
    from robust_ac.run_dir import load_mdp

    run_dir = Path(run_dir)
    cache = run_dir / PAPER_CACHE
    if cache.exists():
        with np.load(cache) as d:
            if (int(d["samples"]), int(d["repeats"]), int(d["seed"])) == (samples, repeats,
                                                                         seed):
                return d["iterations"], d["estimates"]
    torch.set_num_threads(1)
    iters, policies = load_policies(run_dir / POLICIES_FILE)
    config = read_config(run_dir)
    est = paper_estimates(load_mdp(run_dir), torch.as_tensor(policies), float(config["R"]),
                          sigma=sigma, samples=samples, repeats=repeats, seed=seed).numpy()
    np.savez(cache, iterations=iters, estimates=est, samples=samples, repeats=repeats,
             seed=seed)
    return iters, est


def estimate_runs(run_dirs: Sequence[Path], samples: int = PAPER_SAMPLES,
                  repeats: int = PAPER_REPEATS, n_jobs: int = 1
                  ) -> dict[Path, tuple[np.ndarray, np.ndarray]]:
    """``estimate_run`` for every run dir, in ``n_jobs`` processes (joblib)."""
    if n_jobs > 1 and len(run_dirs) > 1:
        from joblib import Parallel, delayed

        results = Parallel(n_jobs=n_jobs)(
            delayed(estimate_run)(d, samples, repeats) for d in run_dirs)
    else:
        results = [estimate_run(d, samples, repeats) for d in run_dirs]
    return dict(zip(run_dirs, results, strict=True))
