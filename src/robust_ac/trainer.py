"""The training loop: config -> env model -> algorithm -> exact evaluator -> logs/checkpoints.

``train(cfg, out_dir)`` is importable and returns the final metrics; ``train.py`` wraps it
with Hydra. The run directory receives TensorBoard events (``tb/``), the resolved
``config.yaml``, ``metrics.csv``, a state-dict ``checkpoint.pt``, ``policy.npy``, ``mdp.npz``
and, last of all, ``summary.json`` (a run without it did not finish).

Two durations go into ``summary.json`` (summed over the sessions of a resumed run):
``wall_s`` is the training loop alone (the iterations with their logging, the evaluations
between them and the checkpoints), ``elapsed_s`` the whole of ``train``: checking the config,
building the env, the algorithm and the evaluator (on a tabular env the robust optimum J*),
the first evaluation, the loop and the final files. Python's start and Hydra's composition
before ``train`` is called (a few seconds) are in neither. ``elapsed_s`` splits into
``time_setup_s`` (checking the config and building the run, up to the first evaluation),
``time_eval_s`` (every evaluation: the first, those between iterations and the final one) and
``time_train_s`` (the rest: the iterations with their logging, the checkpoints and the final
files), likewise summed over sessions.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from tqdm import tqdm

from robust_ac.algos import Algorithm
from robust_ac.build import Run, build, validate
from robust_ac.checkpoint import (
    RUN_KEYS,
    load_checkpoint,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from robust_ac.config import MOVED_KEYS, ConfigError, parse_stop_at
from robust_ac.logging import RunLogger
from robust_ac.paper_eval import PolicyLog
from robust_ac.policy_io import POLICY_FILE, save_policy
from robust_ac.run_dir import (
    CHECKPOINT,
    CONFIG,
    SUMMARY,
    load_config,
    read_summary,
    truncate_metrics,
    write_config,
)


class TrainingInterrupted(RuntimeError):
    """SIGINT/SIGTERM arrived; a checkpoint was written and the run can be resumed
    (``signum``: the signal; a command line exits with 128 + it: 130, 143)."""

    def __init__(self, message: str, signum: int = signal.SIGINT) -> None:
        super().__init__(message)
        self.signum = int(signum)


class StoppedAtOnce(KeyboardInterrupt):
    """A second SIGINT/SIGTERM (or SIGTERM before the loop): stop now, no checkpoint."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__()
        self.signum = int(signum)


class NonFiniteError(RuntimeError):
    """A loss, gradient or value became NaN or inf; the last good checkpoint is kept."""


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


@contextmanager
def _stop_on_signals() -> Iterator[dict[str, int]]:
    """Turn SIGINT/SIGTERM into a flag the loop checks after each iteration, saying so at
    once on stderr (a second signal raises ``StoppedAtOnce``, a ``KeyboardInterrupt``, at
    once; ``robust_ac.tools.train`` turns it into "stopped at once, no checkpoint written")."""
    flag: dict[str, int] = {}
    handled = (signal.SIGINT, signal.SIGTERM)

    def handler(signum: int, _frame: object) -> None:
        if "signal" in flag:  # a second signal: stop at once, without a checkpoint
            raise StoppedAtOnce(signum)
        flag["signal"] = signum
        # os.write, not print: a handler may run inside another write to stderr (tqdm)
        lead = "\n" if sys.stderr.isatty() else ""
        again = ("press Ctrl-C again to stop at once" if signum == signal.SIGINT else
                 f"{signal.Signals(signum).name}; a second one stops at once")
        os.write(2, f"{lead}stopping after this iteration, writing a checkpoint "
                    f"({again})\n".encode())

    try:
        previous = {s: signal.signal(s, handler) for s in handled}
    except ValueError:  # not the main thread (e.g. a joblib worker thread): no handlers
        yield flag
        return
    try:
        yield flag
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _check_finite(metrics: dict[str, float], algo: Algorithm, t: int) -> None:
    for key, value in metrics.items():
        if not math.isfinite(value):
            raise NonFiniteError(f"{key} is {value} at iteration {t}")
    for name, tensor in _tensors(algo.state_dict()):
        if torch.is_floating_point(tensor) and not torch.isfinite(tensor).all():
            raise NonFiniteError(f"parameter {name} is not finite at iteration {t}")


def _tensors(state: Any, prefix: str = "") -> Iterator[tuple[str, torch.Tensor]]:
    if isinstance(state, torch.Tensor):
        yield prefix, state
    elif isinstance(state, dict):
        for k, v in state.items():
            yield from _tensors(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(state, list | tuple):
        for i, v in enumerate(state):
            yield from _tensors(v, f"{prefix}[{i}]")


def load_run_config(run_dir: Path) -> DictConfig:
    """The resolved config saved in a run directory (``robust_ac.run_dir.load_config``),
    brought up to date and validated, for ``resume=<run dir>``."""
    if not (Path(run_dir) / CONFIG).exists():
        raise ConfigError(f"invalid config: resume={str(run_dir)!r}; allowed: a run directory "
                          f"holding {CONFIG} and {CHECKPOINT}")
    try:
        saved = load_config(run_dir)  # a RunDirError (a ConfigError) when it is no mapping
        if "stop_at" not in saved:  # saved before the key
            saved.stop_at = None
        if isinstance(saved.get("env"), DictConfig):
            for key in MOVED_KEYS:  # saved while the env files held learner values (the
                saved.env.pop(key.split(".", 1)[1], None)  # resolved algo/model keep them)
        return validate(saved)
    except (ConfigError, OmegaConfBaseException) as err:
        raise ConfigError(f"invalid config: resume={str(run_dir)!r}; allowed: a run directory "
                          f"whose {CONFIG} fits the config schemas ({err})") from err


def _finish(out_dir: Path, run: Run, cfg: Any, summary: dict[str, Any]) -> None:
    """The final policy (``policy.pt``; ``policy.npy`` and ``mdp.npz`` on tabular envs) and,
    last of all, ``summary.json``."""
    env = run.env
    features = getattr(env, "features", None)
    save_policy(out_dir / POLICY_FILE, run.algorithm.policy, str(cfg.env.name), features)
    tables = run.algorithm.tables()
    if "policy" in tables:
        np.save(out_dir / "policy.npy", tables["policy"].numpy())
    if run.mdp is not None:
        arrays: dict[str, Any] = run.mdp.to_numpy()
        np.savez(out_dir / "mdp.npz", **arrays)
    tmp = out_dir / f".{SUMMARY}.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(out_dir / SUMMARY)


def _prepare(cfg: Any, out_dir: Path) -> tuple[DictConfig, Run]:
    """Validate, check the run dir and the device, seed, build."""
    if not isinstance(cfg, DictConfig):
        cfg = OmegaConf.structured(cfg)
    cfg = validate(cfg)
    if cfg.resume is not None and not (out_dir / CHECKPOINT).exists():
        raise ConfigError(f"invalid config: resume={cfg.resume!r}; allowed: a run directory "
                          f"holding {CHECKPOINT}")
    device = torch.device(cfg.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"invalid config: device={cfg.device!r}; allowed: cpu (no CUDA "
                          "device is available here)")
    torch.set_num_threads(int(cfg.threads))
    seed_everything(int(cfg.seed))
    run = build(cfg)
    if cfg.stop_at is not None:  # the metric must be one this run's evaluator logs
        parse_stop_at(cfg.stop_at, bool(run.evaluator.exact))
    if cfg.save_policies and "policy" not in run.algorithm.tables():
        raise ConfigError("invalid config: save_policies=true; allowed: false on an env "
                          "without a state table (policies.npz stores policy tables)")
    return cfg, run


class _Run:
    """One training run in ``out_dir``: its files (config, logs, checkpoints) and its loop."""

    def __init__(self, cfg: DictConfig, run: Run, out_dir: Path,
                 started: float | None = None) -> None:
        self.cfg, self.run, self.out_dir = cfg, run, out_dir
        # time.perf_counter() when this session began (train's entry: set-up included)
        self.started = time.perf_counter() if started is None else started
        self.algo, self.evaluator = run.algorithm, run.evaluator
        self.iterations = int(cfg.iterations if cfg.iterations is not None
                              else cfg.algo.iterations)
        every = cfg.eval.every
        # null: every log step where scoring is exact (cheap), every 10th with Monte Carlo
        self.eval_every = int(every if every is not None else
                              cfg.log_every * (1 if self.evaluator.exact else 10))
        self.ckpt_path = out_dir / CHECKPOINT
        resuming = cfg.resume is not None
        out_dir.mkdir(parents=True, exist_ok=True)
        self.start, self.wall_before, self.elapsed_before = 0, 0.0, 0.0
        # the set-up and evaluation seconds of the earlier sessions, then of this one too
        self.setup_s, self.eval_s = 0.0, 0.0
        if resuming:
            state = load_checkpoint(self.ckpt_path, RUN_KEYS)
            self.algo.load_state_dict(state["algorithm"])
            set_rng_state(state["rng"], run.generator)
            self.evaluator.set_rng_state(state.get("eval_rng"))
            self.start, self.wall_before = int(state["iteration"]), float(state["wall_s"])
            self.elapsed_before = float(state.get("elapsed_s", state["wall_s"]))
            self.setup_s = float(state.get("time_setup_s", 0.0))
            self.eval_s = float(state.get("time_eval_s", 0.0))
            truncate_metrics(out_dir, self.start)
        else:
            write_config(out_dir, cfg)
        self.logger = RunLogger(out_dir, resume_from=self.start if resuming else None)
        if not resuming:
            self.logger.hparams(_flatten(OmegaConf.to_container(cfg, resolve=True)))
        # save_policies: the policy at every log step, for the paper's Alg. 5 estimate of J
        self.policy_log = (PolicyLog(out_dir, self.start if resuming else None)
                           if cfg.save_policies else None)
        self.last_eval: dict[str, float] = {}
        self.target = None if cfg.stop_at is None else parse_stop_at(cfg.stop_at,
                                                                     run.evaluator.exact)
        self.stopped: dict[str, Any] | None = None  # where stop_at was reached
        self.done = self.iterations  # the iterations trained when the loop ends

    def checkpoint(self, t: int, wall: float) -> None:
        save_checkpoint(self.ckpt_path, {
            "iteration": t, "wall_s": wall, "elapsed_s": self.elapsed(),
            "time_setup_s": self.setup_s, "time_eval_s": self.eval_s,
            "rng": rng_state(self.run.generator),
            "eval_rng": self.evaluator.rng_state(),
            "algorithm": self.algo.state_dict(),
            "config": OmegaConf.to_container(self.cfg, resolve=True)})
        if self.policy_log is not None:
            self.policy_log.save()

    def evaluate_and_log(self, step: int, metrics: dict[str, float], t: int,
                         evaluate: bool = True) -> None:
        """Log ``metrics`` at ``step``, with a fresh evaluation when ``evaluate``."""
        if not evaluate:
            self.logger.log(step, metrics)
            return
        self.last_eval = self.evaluate()
        _check_finite(self.last_eval, self.algo, t)
        self.logger.log(step, {**self.last_eval, **metrics})
        if self.policy_log is not None:
            self.policy_log.add(step, self.algo.policy_matrix())

    def evaluate(self) -> dict[str, float]:
        """A fresh evaluation, its seconds added to ``eval_s``."""
        began = time.perf_counter()
        try:
            return self.evaluator(self.algo)
        finally:
            self.eval_s += time.perf_counter() - began

    def reached(self, done: int) -> bool:
        """Whether the last evaluation reached ``stop_at`` (then ``stopped`` says where)."""
        if self.target is None:
            return False
        metric, target = self.target
        value = self.last_eval.get(metric)
        if value is None:  # the evaluator's metrics and STOP_METRICS disagree
            raise ConfigError(f"invalid config: stop_at={self.cfg.stop_at!r}; allowed: a "
                              f"metric this run logs ({', '.join(sorted(self.last_eval))})")
        if not value >= target:
            return False
        self.stopped = {"metric": metric, "target": target, "value": value,
                        "iteration": done, "budget": self.iterations}
        return True

    def loop(self) -> float:
        """Iterations ``start..iterations`` (fewer when ``stop_at`` is reached at an
        evaluation); returns the training wall time (all sessions)."""
        cfg, iterations = self.cfg, self.iterations
        self.setup_s += time.perf_counter() - self.started
        if self.start == 0:
            self.evaluate_and_log(0, {}, 0)
        t0 = time.perf_counter()
        bar = tqdm(total=iterations, initial=self.start, disable=not cfg.progress,
                   dynamic_ncols=True, desc=f"{cfg.algo.name} {cfg.env.name} R={cfg.R}")
        try:
            with _stop_on_signals() as stop:
                t_last_log, it_last_log = time.perf_counter(), self.start
                for t in range(self.start, iterations):
                    metrics = self.algo.update(t)
                    _check_finite(metrics, self.algo, t)
                    done = t + 1
                    bar.update(1)
                    if done % cfg.log_every == 0 or done == iterations:
                        now = time.perf_counter()
                        metrics["charts/iterations_per_s"] = (done - it_last_log) / max(
                            now - t_last_log, 1e-9)
                        t_last_log, it_last_log = now, done
                        evaluate = done % self.eval_every == 0 or done == iterations
                        self.evaluate_and_log(done, metrics, t, evaluate)
                        if evaluate:
                            bar.set_postfix(
                                worst_case_J=f"{self.last_eval['robust/worst_case_J']:.4f}")
                            if done < iterations and self.reached(done):
                                self.done = done
                                break
                    if (cfg.checkpoint_every and done % cfg.checkpoint_every == 0) or (
                            stop and done < iterations):
                        self.checkpoint(done, self.wall_before + time.perf_counter() - t0)
                    if stop and done < iterations:
                        raise TrainingInterrupted(
                            f"stopped by signal {stop['signal']} after iteration {done}; "
                            f"resume with: python train.py resume={self.out_dir}",
                            stop["signal"])
        finally:
            bar.close()
            self.logger.close()
        return self.wall_before + time.perf_counter() - t0

    def elapsed(self) -> float:
        """Seconds since this run began, set-up included (all sessions)."""
        return self.elapsed_before + time.perf_counter() - self.started

    def finish(self, wall: float) -> dict[str, Any]:
        """The final checkpoint, policy files and summary.json (``wall_s``: the training
        loop; ``elapsed_s``: the whole run, set-up and the first evaluation included)."""
        cfg = self.cfg
        self.checkpoint(self.done, wall)
        final = self.last_eval or self.evaluate()
        summary: dict[str, Any] = {
            **self.evaluator.summary(final), "iterations": self.done, "wall_s": wall,
            "algo": cfg.algo.name, "env": cfg.env.name, "R": float(cfg.R),
            "train_R": float(cfg.algo.train_R), "seed": int(cfg.seed)}
        if self.stopped is not None:
            summary["stopped_at_target"] = self.stopped
        steps = self.algo.env_steps()
        if steps is not None:
            summary["env_steps"] = steps
        elapsed = summary["elapsed_s"] = self.elapsed()
        summary.update(time_setup_s=self.setup_s, time_eval_s=self.eval_s,
                       time_train_s=max(0.0, elapsed - self.setup_s - self.eval_s))
        _finish(self.out_dir, self.run, cfg, summary)
        return summary


def train(cfg: Any, out_dir: str | Path) -> dict[str, Any]:
    """Train ``cfg.algo`` on ``cfg.env``, evaluating at ``cfg.R``; return the summary.

    Continues from ``out_dir/checkpoint.pt`` when ``cfg.resume`` is set (``out_dir`` is then
    the run being resumed; a finished one, with ``summary.json``, is returned unchanged).
    Raises ``ConfigError`` before any work for invalid values,
    ``TrainingInterrupted`` after checkpointing on SIGINT/SIGTERM and ``NonFiniteError`` when
    a metric or parameter stops being finite.
    """
    out_dir = Path(out_dir)
    if cfg.resume is not None and (out_dir / SUMMARY).exists():  # finished: nothing to do
        return read_summary(out_dir)
    started = time.perf_counter()
    session = _Run(*_prepare(cfg, out_dir), out_dir, started)
    return session.finish(session.loop())


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    else:
        out[prefix] = d
    return out
