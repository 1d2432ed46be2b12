"""A study's jobs: composing a run's config as ``train.py`` does, training a run into its
directory unless it finished (its ``summary.json``), results cached in a run dir beside a
spec of how they were made, and running jobs in a pool of processes."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from robust_ac.run_dir import SUMMARY, read_summary

J = TypeVar("J")
R = TypeVar("R")

# a few iterations and a tiny evaluation: the smoke runs of the studies' --quick
QUICK_TRAIN = ("iterations=2", "log_every=1", "eval.episodes=2", "eval.starts=2",
               "eval.candidates=2", "eval.rollouts=1", "eval.max_steps=50")


def train_overrides(env: str, algo: str, R: float, seed: int, gamma: float | None = None,
                    extra: Sequence[str] = (), quick: bool = False) -> list[str]:
    """A study run's ``train.py`` overrides: the env, algo, radius and seed, an
    ``env.gamma`` where given, ``extra``, one quiet thread and, ``quick``, ``QUICK_TRAIN``."""
    out = [f"env={env}", f"algo={algo}", f"R={R}", f"seed={seed}"]
    if gamma is not None:
        out.append(f"env.gamma={gamma}")
    return [*out, *extra, "progress=false", "threads=1", *(QUICK_TRAIN if quick else ())]


def compose_config(overrides: Sequence[str]) -> Any:
    """The config ``train.py`` would run with ``overrides`` (Hydra, the repo's configs/)."""
    from hydra import compose, initialize_config_dir

    from robust_ac.paths import CONFIG_DIR

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def train_run(run_dir: Path, overrides: Sequence[str],
              fresh: bool = True) -> tuple[dict[str, Any], bool]:
    """Train a run with ``overrides`` into ``run_dir``, or read its ``summary.json`` where it
    finished: ``(summary, cached)``. ``fresh``: an unfinished run dir is removed first (an
    interrupted run starts again)."""
    from robust_ac.trainer import train

    if (run_dir / SUMMARY).exists():
        return read_summary(run_dir), True
    if fresh:
        shutil.rmtree(run_dir, ignore_errors=True)
    return train(compose_config(overrides), run_dir), False


def cached(path: Path, spec: dict[str, Any]) -> dict[str, Any] | None:
    """The JSON record at ``path`` where it was made with ``spec`` (its ``"spec"``), else
    None (missing, or made otherwise: to be computed again)."""
    if path.exists():
        data: dict[str, Any] = json.loads(path.read_text())
        if data.get("spec") == spec:
            return data
    return None


def run_jobs(process: Callable[..., R], jobs: Sequence[J], *args: Any, n_jobs: int = 1,
             done: Callable[[J, R], None] | None = None) -> list[R]:
    """``process(job, *args)`` of every job, ``n_jobs`` spawned processes at a time (1: in
    this process, in order); ``done(job, result)`` as each finishes; the results in the
    jobs' order."""
    results: dict[int, R] = {}

    def finish(k: int, result: R) -> None:
        results[k] = result
        if done is not None:
            done(jobs[k], result)

    if n_jobs <= 1:
        for k, job in enumerate(jobs):
            finish(k, process(job, *args))
    else:
        with ProcessPoolExecutor(n_jobs, mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(process, job, *args): k for k, job in enumerate(jobs)}
            for future in as_completed(futures):
                finish(futures[future], future.result())
    return [results[k] for k in range(len(jobs))]
