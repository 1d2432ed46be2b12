"""Steps per second of the batched classic-control envs, against gymnasium's vector envs.

Measured in one run, so the ratios compare like with like: each batched env of
``robust_ac.envs.classic`` at ``--copies`` copies, gymnasium's ``CartPoleVectorEnv`` (numpy,
the same copies), gymnasium's ``SyncVectorEnv`` of CartPole-v1 (a Python loop over single
envs, ``--sync-copies``) and ``GymBatchedEnv`` on CartPole-v1 (our slow path, also a Python
loop, ``--sync-copies``). Actions are drawn before timing; auto-resets are included.

    python scripts/bench_envs.py [--copies 4096] [--sync-copies 4096] [--seconds 1.0]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

from robust_ac.envs.classic import CLASSIC
from robust_ac.envs.gym_adapter import GymBatchedEnv


def rate(step: Callable[[int], None], copies: int, seconds: float, repeats: int) -> float:
    """Best steps/s (copies × calls / time) of ``step(call_index)`` over ``repeats`` runs of
    about ``seconds`` each, after a warm-up."""
    for i in range(3):
        step(i)
    best = 0.0
    for _ in range(repeats):
        calls, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            step(calls)
            calls += 1
        best = max(best, calls * copies / elapsed)
    return best


def batched(env_id: str, copies: int, device: str) -> Callable[[int], None]:
    """A step closure over ``copies`` copies of our batched ``env_id``."""
    gen = torch.Generator(device).manual_seed(0)
    env = CLASSIC[env_id](generator=gen, device=device)
    box = isinstance(env.action_space, gym.spaces.Box)
    acts = [torch.rand(copies, 1, generator=gen, dtype=torch.float64, device=device) * 4 - 2
            if box else
            torch.randint(int(env.action_space.n), (copies,), generator=gen, device=device)
            for _ in range(16)]
    state = [env.reset(copies)]

    def step(i: int) -> None:
        state[0] = env.step(state[0], acts[i % 16]).next_states
    return step


def adapter(copies: int) -> Callable[[int], None]:
    """A step closure over ``copies`` copies of ``GymBatchedEnv("CartPole-v1")``."""
    env = GymBatchedEnv("CartPole-v1", generator=torch.Generator().manual_seed(0))
    acts = [torch.randint(2, (copies,)) for _ in range(16)]
    state = [env.reset(copies)]

    def step(i: int) -> None:
        state[0] = env.step(state[0], acts[i % 16]).next_states
    return step


def numpy_vector(env: gym.vector.VectorEnv, copies: int) -> Callable[[int], None]:
    """A step closure over a gymnasium vector env of CartPole."""
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [rng.integers(2, size=copies) for _ in range(16)]

    def step(i: int) -> None:
        env.step(acts[i % 16])
    return step


def main() -> None:
    """Measure and print steps/s and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--copies", type=int, default=4096)
    parser.add_argument("--sync-copies", type=int, default=4096,
                        help="copies of the Python-loop envs (SyncVectorEnv, GymBatchedEnv)")
    parser.add_argument("--seconds", type=float, default=1.0, help="per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    n, m = args.copies, args.sync_copies
    print(f"torch {torch.__version__} ({args.device}, {torch.get_num_threads()} thread(s)), "
          f"gymnasium {gym.__version__}, numpy {np.__version__}; best of {args.repeats} × "
          f"{args.seconds:g} s")

    results: list[tuple[str, int, float]] = []
    for env_id in CLASSIC:
        results.append((f"robust_ac Batched {env_id}", n,
                        rate(batched(env_id, n, args.device), n, args.seconds, args.repeats)))
    results.append(("gymnasium CartPoleVectorEnv", n,
                    rate(numpy_vector(CartPoleVectorEnv(num_envs=n), n), n, args.seconds,
                         args.repeats)))
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * m)
    results.append(("gymnasium SyncVectorEnv CartPole-v1", m,
                    rate(numpy_vector(sync, m), m, args.seconds, args.repeats)))
    results.append(("robust_ac GymBatchedEnv CartPole-v1", m,
                    rate(adapter(m), m, args.seconds, args.repeats)))

    ref = results[len(CLASSIC)][2]  # CartPoleVectorEnv
    width = max(len(name) for name, _, _ in results)
    print(f"{'env':<{width}}  {'copies':>6}  {'steps/s':>10}  vs CartPoleVectorEnv")
    for name, copies, sps in results:
        print(f"{name:<{width}}  {copies:>6}  {sps:>10.3g}  {sps / ref:>8.3g}x")


if __name__ == "__main__":
    main()
