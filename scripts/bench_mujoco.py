"""Env steps per second of env=hopper (``robust_ac.envs.mujoco_batch``) against gymnasium's
SyncVectorEnv and AsyncVectorEnv of Hopper-v5 with the same number of copies, in one run.

Each contender steps ``copies`` copies with uniform random actions in [-1, 1] (drawn before
timing), auto-resets included; ours also computes the observations (what a learner reads,
which gymnasium's step returns). The best of ``--repeats`` timings of about ``--seconds``
each is kept, and the ratios are taken within the run (timings on a shared machine are noisy;
the ratios much less so). AsyncVectorEnv runs one process per copy (``fork``, shared memory).

    python scripts/bench_mujoco.py [--copies 64 256] [--seconds 2] [--repeats 3] [--threads N]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch

from robust_ac.envs.mujoco_batch import BatchedHopper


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


def ours(copies: int, threads: int | None) -> Callable[[int], None]:
    """A step closure over ``copies`` copies of the batched Hopper-v5."""
    gen = torch.Generator().manual_seed(0)
    env = BatchedHopper(generator=gen, threads=threads)
    acts = [torch.rand(copies, 3, generator=gen, dtype=torch.float64) * 2 - 1
            for _ in range(16)]
    state = [env.reset(copies)]

    def step(i: int) -> None:
        state[0] = env.step(state[0], acts[i % 16]).next_states
        env.observe(state[0])
    return step


def vector(kind: str, copies: int) -> tuple[Callable[[int], None], gym.vector.VectorEnv]:
    """A step closure over gymnasium's ``SyncVectorEnv`` or ``AsyncVectorEnv``."""
    fns = [lambda: gym.make("Hopper-v5") for _ in range(copies)]
    env: gym.vector.VectorEnv = (gym.vector.SyncVectorEnv(fns) if kind == "sync" else
                                 gym.vector.AsyncVectorEnv(fns, shared_memory=True,
                                                           context="fork"))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1, 1, (copies, 3)).astype(np.float32) for _ in range(16)]

    def step(i: int) -> None:
        env.step(acts[i % 16])
    return step, env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None,
                        help="the batch's threads (default: the CPUs, at most 8)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"Hopper-v5, random actions; {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} at the start")
    for n in args.copies:
        rates = {"ours": rate(ours(n, args.threads), n, args.seconds, args.repeats)}
        for kind in ("sync", "async"):
            step, env = vector(kind, n)
            rates[kind] = rate(step, n, args.seconds, args.repeats)
            env.close()
        best = max(rates["sync"], rates["async"])
        print(f"copies {n:4d}: ours {rates['ours']:9.0f} steps/s | SyncVectorEnv "
              f"{rates['sync']:8.0f} | AsyncVectorEnv {rates['async']:8.0f} | ours / sync "
              f"{rates['ours'] / rates['sync']:.2f}x, ours / async "
              f"{rates['ours'] / rates['async']:.2f}x, ours / the faster "
              f"{rates['ours'] / best:.2f}x", flush=True)


if __name__ == "__main__":
    main()
