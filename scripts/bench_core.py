"""Benchmark the tabular core on Taxi-v4; prints figures, asserts nothing.

(a) exact robust evaluation of a random policy (closed form, docs/method.md §2) vs robust Bellman
    iteration of the same policy to 1e-8; targets: >= 10x faster and <= 5 ms per evaluation.
(b) batched-simulator transitions per second at B = 65,536 vs a gymnasium ``Taxi-v4`` step
    loop (one env, random actions); targets: >= 100x and >= 1e7 transitions/s.

Times are the best of several runs (robust to other load on the box), medians alongside.
Each part runs at every torch thread count in ``--threads`` (default ``1,2``): a 501x501
float64 solve is known to be much slower with 2 threads than with 1 on small CPU boxes.

    python scripts/bench_core.py [--threads 1,2] [--R 0.1] [--gamma 0.99]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch

from robust_ac import robust_value
from robust_ac.envs import BatchedSimulator, make_tabular
from robust_ac.mdp import TabularMDP, policy_kernel, robust_policy_evaluation_iterative

MEDIANS: dict[str, float] = {}


def _timed(fn: Callable[[], object], repeats: int, warmup: int = 2, key: str = "") -> float:
    """Best wall time of ``fn`` in seconds (robust to other load); the median goes to
    ``MEDIANS[key]``."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    MEDIANS[key] = statistics.median(times)
    return min(times)


def components(mdp: TabularMDP) -> np.ndarray:
    """Connected components of the kernel's support graph (over all actions, undirected)."""
    adj = (mdp.P.numpy() > 0).any(1)
    adj = adj | adj.T
    comp = -np.ones(mdp.n_states, dtype=int)
    label = 0
    for start in range(mdp.n_states):
        if comp[start] >= 0:
            continue
        comp[start], stack = label, [start]
        while stack:
            for v in np.flatnonzero(adj[stack.pop()]):
                if comp[v] < 0:
                    comp[v] = label
                    stack.append(v)
        label += 1
    return comp


class BlockEvaluator:
    """What-if (not the library path): the same exact closed form (docs/method.md §2) with the
    solve split over the kernel's connected components. Nature's ``min`` couples the
    blocks only through the scalar ``m``, so ``a`` and ``b`` are solved block by block.
    Needs equal-sized blocks (Taxi: 4 destinations x 125 states)."""

    def __init__(self, mdp: TabularMDP, R: float) -> None:
        comp = components(mdp)
        sizes = np.bincount(comp)
        if len(set(sizes)) != 1:
            raise ValueError("BlockEvaluator needs equal-sized components")
        self.idx = torch.as_tensor(np.argsort(comp, kind="stable").reshape(len(sizes), -1))
        self.P = mdp.P[self.idx][:, :, :, self.idx].diagonal(dim1=0, dim2=3).permute(3, 0, 1, 2)
        self.r = mdp.r[self.idx]
        self.scale, self.gR = mdp.gamma * (1 - R), mdp.gamma * R
        self.eye = torch.eye(self.idx.shape[1], dtype=torch.float64)
        self.term, self.n = mdp.can_terminate, mdp.n_states

    def __call__(self, policy: torch.Tensor) -> torch.Tensor:
        pi = policy[self.idx]  # (k, size, A)
        P_pi = torch.einsum("ksa,ksat->kst", pi, self.P)
        rhs = torch.stack([(pi * self.r).sum(-1), self.gR * pi.sum(-1)], -1)
        sol = torch.linalg.solve(self.eye - self.scale * P_pi, rhs)
        a, b = sol[..., 0], sol[..., 1]
        m = (a / (1 - b)).min()
        if self.term:
            m = m.clamp(max=0.0)
        V = torch.empty(self.n, dtype=torch.float64)
        V[self.idx.reshape(-1)] = (a + b * m).reshape(-1)
        return V


def bench_evaluation(mdp: TabularMDP, R: float, repeats: int, iter_repeats: int) -> None:
    """Part (a) at the current thread count."""
    rng = np.random.default_rng(0)
    policy = torch.as_tensor(rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states))
    n = mdp.n_states
    exact = _timed(lambda: robust_value(mdp, policy, R), repeats, key="exact")
    P_pi, _ = policy_kernel(mdp, policy)
    M = torch.eye(n, dtype=torch.float64) - mdp.gamma * (1 - R) * P_pi
    rhs = torch.ones(n, 2, dtype=torch.float64)
    t_kernel = _timed(lambda: policy_kernel(mdp, policy), repeats)
    t_solve = _timed(lambda: torch.linalg.solve(M, rhs), repeats)
    t_np = _timed(lambda: np.linalg.solve(M.numpy(), rhs.numpy()), max(3, repeats // 10), 1)
    iterative = _timed(lambda: robust_policy_evaluation_iterative(mdp, policy, R, tol=1e-8),
                       iter_repeats, warmup=0, key="iter")
    V_exact = robust_value(mdp, policy, R)
    V_iter = robust_policy_evaluation_iterative(mdp, policy, R, tol=1e-8)
    ok = "met" if exact * 1e3 <= 5 and iterative / exact >= 10 else "MISSED"
    print(f"  exact closed form      {exact * 1e3:9.2f} ms/eval  (target <= 5 ms; "
          f"median {MEDIANS['exact'] * 1e3:.2f} ms)")
    print(f"    of which P_pi einsum {t_kernel * 1e3:9.2f} ms; torch.linalg.solve {n}x{n}"
          f" (2 rhs) {t_solve * 1e3:.2f} ms; numpy.linalg.solve {t_np * 1e3:.2f} ms")
    print(f"  Bellman iteration 1e-8 {iterative * 1e3:9.2f} ms/eval  ({iter_repeats} run(s))")
    print(f"  speed-up               {iterative / exact:9.1f} x      (target >= 10x)  -> {ok}")
    print(f"  max |V_exact - V_iter| {float((V_exact - V_iter).abs().max()):9.2e}")
    block = BlockEvaluator(mdp, R)
    t_block = _timed(lambda: block(policy), repeats)
    err = float((block(policy) - V_exact).abs().max())
    print(f"  what-if: block solve over {block.idx.shape[0]} components of "
          f"{block.idx.shape[1]} states {t_block * 1e3:.2f} ms/eval "
          f"(exact, max |diff| {err:.1e}; hand-written reference: the library path "
          "above already solves by blocks)")


def _burn_in(sim: BatchedSimulator, batch: int, gen: torch.Generator,
             steps: int = 300) -> torch.Tensor:
    """States after ``steps`` random-action steps: some copies terminate at every step from
    then on (steady state), which the first steps from ``reset`` do not show."""
    s = sim.reset(batch)
    for _ in range(steps):
        s, _, _, *_ = sim.step(s, torch.randint(sim.n_actions, (batch,), generator=gen))
    return s


def bench_simulator(mdp: TabularMDP, batch: int, steps: int) -> float:
    """Part (b), batched side: steady-state transitions per second (random actions included)."""
    gen = torch.Generator().manual_seed(0)
    sim = BatchedSimulator(mdp, gen)
    states = _burn_in(sim, batch, gen)

    def run() -> None:
        s = states
        for _ in range(steps):
            actions = torch.randint(mdp.n_actions, (batch,), generator=gen)
            s, _, _, *_ = sim.step(s, actions)

    rate = batch * steps / _timed(run, repeats=5, warmup=1, key="sim")
    MEDIANS["sim"] = batch * steps / MEDIANS["sim"]
    return rate


def bench_simulator_what_if(mdp: TabularMDP, batch: int, steps: int,
                            count_compare: bool) -> float:
    """What-if (not the library path): the simulator's own tables, resetting only the
    terminated copies and, with ``count_compare``, sampling by counting ``cum <= u``
    instead of a batched ``searchsorted``."""
    gen = torch.Generator().manual_seed(0)
    sim = BatchedSimulator(mdp, gen)
    cum, nxt_table, reward = sim._cum, sim._next, sim._reward
    A, n, K = mdp.n_actions, mdp.n_states, sim.max_outcomes
    states = _burn_in(sim, batch, gen)

    def step(s: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        row = s * A + a
        u = torch.rand(batch, 1, generator=gen, dtype=torch.float64)
        if count_compare:
            j = (cum[row] <= u).sum(-1, keepdim=True)
        else:
            j = torch.searchsorted(cum[row], u, right=True)
        nxt = nxt_table[row].gather(1, j.clamp_(max=K - 1)).squeeze(1)
        done = (nxt == n).nonzero().squeeze(1)
        if done.numel():
            nxt[done] = sim.reset(done.numel())
        return nxt, reward[row]

    def run() -> None:
        s = states
        for _ in range(steps):
            s, _ = step(s, torch.randint(A, (batch,), generator=gen))

    return batch * steps / _timed(run, repeats=5, warmup=1)


def bench_gymnasium(env_id: str, steps: int) -> float:
    """Part (b), reference side: a plain single-env gymnasium step loop with random actions."""
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)

    def run() -> None:
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()

    rate = steps / _timed(run, repeats=3, warmup=1, key="gym")
    MEDIANS["gym"] = steps / MEDIANS["gym"]
    env.close()
    return rate


def main(argv: list[str] | None = None) -> None:
    """Parse the arguments and print both benchmarks at every thread count."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", default="1,2",
                        help="comma-separated torch thread counts to measure (default 1,2)")
    parser.add_argument("--R", type=float, default=0.1, help="contamination radius")
    parser.add_argument("--gamma", type=float, default=0.99, help="discount of part (a)")
    parser.add_argument("--repeats", type=int, default=30, help="timed exact evaluations")
    parser.add_argument("--iter-repeats", type=int, default=1, help="timed Bellman iterations")
    parser.add_argument("--batch", type=int, default=65_536, help="simulator batch size B")
    parser.add_argument("--sim-steps", type=int, default=100, help="batched steps per run")
    parser.add_argument("--gym-steps", type=int, default=50_000, help="gymnasium steps per run")
    args = parser.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",") if t.strip()]
    mdp = make_tabular("Taxi-v4", gamma=args.gamma)
    print(f"load average (1 min) {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"Taxi-v4: n={mdp.n_states}, A={mdp.n_actions}, gamma={mdp.gamma}, R={args.R}, "
          f"torch {torch.__version__}, interop threads {torch.get_num_interop_threads()}")
    gym_rate = bench_gymnasium("Taxi-v4", args.gym_steps)
    for t in threads:
        torch.set_num_threads(t)
        print(f"\n[threads={torch.get_num_threads()}] (a) exact robust evaluation")
        bench_evaluation(mdp, args.R, args.repeats, args.iter_repeats)
        sim_rate = bench_simulator(mdp, args.batch, args.sim_steps)
        ok = "met" if sim_rate >= 1e7 and sim_rate / gym_rate >= 100 else "MISSED"
        print(f"[threads={t}] (b) simulator, B={args.batch}")
        print(f"  batched simulator      {sim_rate:12.3e} transitions/s  (target >= 1e7; "
              f"median {MEDIANS['sim']:.3e})")
        print(f"  gymnasium Taxi-v4 loop {gym_rate:12.3e} transitions/s  (median "
              f"{MEDIANS['gym']:.3e})")
        print(f"  speed-up               {sim_rate / gym_rate:12.1f} x  (target >= 100x)  -> {ok}")
        only_done = bench_simulator_what_if(mdp, args.batch, args.sim_steps, False)
        both = bench_simulator_what_if(mdp, args.batch, args.sim_steps, True)
        print(f"  reference (hand-written tables; the library also resets only the terminated "
              f"copies): {only_done:.3e}/s; and count-compare instead of searchsorted "
              f"{both:.3e}/s")


if __name__ == "__main__":
    main()
