"""Nothing is lost: checkpoints, RNG restore, resume after a real signal, NaN guards,
multirun failures, determinism across processes, and the configuration reference.

The subprocess runs go through the real ``python train.py`` entry point and are started
together by one module fixture (each python start costs seconds), then checked by the tests.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from conftest import RunGroups
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from robust_ac.algos import ALGORITHMS, Algorithm, AlgorithmSpec
from robust_ac.checkpoint import (
    CHECKPOINT,
    load_checkpoint,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from robust_ac.config import ConfigError, RPGConfig
from robust_ac.paths import CONFIG_DIR
from robust_ac.policies import make_policy
from robust_ac.trainer import SUMMARY, NonFiniteError, TrainingInterrupted, train

REPO = Path(__file__).resolve().parents[1]
TRAIN_PY = REPO / "train.py"
TIMING = ("per_s", "SPS", "wall", "time", "elapsed")  # columns/keys that measure time, not results
# a small, stochastic robust actor-critic run: ~10 ms per iteration on one core
TINY_AC = ["algo=robust_ac", "env.n_states=6", "env.n_actions=3", "algo.critic_steps=3",
           "algo.pairs=8", "algo.td_batch=16", "progress=false"]
SUBPROCESS_TIMEOUT = 300



# ----------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------


def compose_cfg(*overrides: str) -> DictConfig:
    """The config ``python train.py <overrides>`` would run (without Hydra's own node)."""
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def child_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    env.update({"OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1", **extra})
    return env


def train_cmd(*overrides: str) -> list[str]:
    return [sys.executable, str(TRAIN_PY), *overrides]


def run_cli(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, env=child_env(), capture_output=True, text=True,
                          timeout=SUBPROCESS_TIMEOUT, check=False)


def metrics_rows(run_dir: Path) -> list[dict[str, str]]:
    """``metrics.csv`` without its timing columns."""
    with (run_dir / "metrics.csv").open() as f:
        return [{k: v for k, v in row.items() if not any(t in k for t in TIMING)}
                for row in csv.DictReader(f)]


def summary_without_timing(run_dir: Path) -> dict[str, Any]:
    summary = json.loads((run_dir / SUMMARY).read_text())
    return {k: v for k, v in summary.items() if not any(t in k for t in TIMING)}


def assert_same_state(a: Any, b: Any, where: str = "state") -> None:
    """Bit-for-bit equality of nested state dicts (tensors, arrays, numbers, tuples)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype, where
        assert torch.equal(a, b), f"{where} differs"
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), f"{where} differs"
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same_state(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_state(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def assert_same_results(run: Path, ref: Path) -> None:
    """Two finished runs agree bit for bit, timings aside."""
    assert summary_without_timing(run) == summary_without_timing(ref)
    assert np.array_equal(np.load(run / "policy.npy"), np.load(ref / "policy.npy"))
    assert metrics_rows(run) == metrics_rows(ref)
    a, b = load_checkpoint(run / CHECKPOINT), load_checkpoint(ref / CHECKPOINT)
    assert a["iteration"] == b["iteration"]
    assert_same_state(a["algorithm"], b["algorithm"], "algorithm")
    assert_same_state(a["rng"], b["rng"], "rng")


def wrap_algorithm(monkeypatch: pytest.MonkeyPatch, name: str,
                   after_update: Callable[[Algorithm, int, dict[str, float]], None]) -> None:
    """Make ``ALGORITHMS[name]`` call ``after_update(algo, t, metrics)`` after each update."""
    spec = ALGORITHMS[name]

    def wrapped(env: Any, cfg: Any, model: Any, seed: int) -> Algorithm:
        algo = spec.cls(env, cfg, model, seed)  # type: ignore[call-arg]
        update = algo.update

        def update_and_hook(t: int) -> dict[str, float]:
            metrics = update(t)
            after_update(algo, t, metrics)
            return metrics

        algo.update = update_and_hook  # type: ignore[method-assign]
        return algo

    monkeypatch.setitem(ALGORITHMS, name, dataclasses.replace(spec, cls=wrapped))


# ----------------------------------------------------------------------------------------
# the subprocess runs, started together
# ----------------------------------------------------------------------------------------

INTERRUPT_RUN = [*TINY_AC, "iterations=150", "log_every=10", "checkpoint_every=40", "seed=3"]

NAN_SCRIPT = textwrap.dedent("""
    # the real CLI, with rpg's metrics turning NaN at iteration 6
    import dataclasses

    from robust_ac.algos import ALGORITHMS
    from robust_ac.tools.train import main

    spec = ALGORITHMS["rpg"]

    def nan_at_6(mdp, cfg, model, seed):
        algo = spec.cls(mdp, cfg, model, seed)
        update = algo.update

        def hooked(t):
            metrics = update(t)
            if t == 6:
                metrics["losses/grad_norm"] = float("nan")
            return metrics

        algo.update = hooked
        return algo

    ALGORITHMS["rpg"] = dataclasses.replace(spec, cls=nan_at_6)
    main()
""")


def _interrupt_and_resume(base: Path) -> dict[str, Any]:
    """Start a run, SIGINT it once metrics.csv has rows, then ``resume=`` it to the end."""
    run_dir = base / "interrupted"
    stderr_path = base / "interrupted.stderr"
    with stderr_path.open("w") as stderr:  # files, not pipes: nothing blocks while we poll
        proc = subprocess.Popen(train_cmd(*INTERRUPT_RUN, f"hydra.run.dir={run_dir}"),
                                cwd=base, env=child_env(), stdout=subprocess.DEVNULL,
                                stderr=stderr)
    csv_path, deadline = run_dir / "metrics.csv", time.monotonic() + SUBPROCESS_TIMEOUT
    rows = 0
    while proc.poll() is None and time.monotonic() < deadline:
        if csv_path.exists():
            rows = len(csv_path.read_text().splitlines()) - 1
            if rows >= 3:  # iterations 0, 10 and 20 logged: the loop (and its handler) runs
                proc.send_signal(signal.SIGINT)
                break
        time.sleep(0.005)
    proc.wait(timeout=SUBPROCESS_TIMEOUT)
    interrupted = {"rc": proc.returncode, "stderr": stderr_path.read_text(), "rows_seen": rows,
                   "summary_after_signal": (run_dir / SUMMARY).exists(),
                   "checkpoint": (load_checkpoint(run_dir / CHECKPOINT)
                                  if (run_dir / CHECKPOINT).exists() else None)}
    # resume with the documented command; algo=rpg is ignored (the run's own config is used)
    resumed = run_cli(train_cmd(f"resume={run_dir}", "algo=rpg", "progress=false",
                                f"hydra.run.dir={base / 'resume_hydra_dir'}"), base)
    return {"run_dir": run_dir, "interrupted": interrupted, "resumed": resumed,
            "resume_hydra_dir": base / "resume_hydra_dir"}


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory: pytest.TempPathFactory) -> RunGroups:
    """Every job, run when a test first reads it: the SIGINT-and-resume chain (read by a slow
    test only; test_stochastic_run_resumed_in_process_is_bit_identical is its fast
    in-process counterpart) apart, the others together."""
    base = tmp_path_factory.mktemp("cli_runs")
    (base / "nan_cli.py").write_text(NAN_SCRIPT)
    jobs: dict[str, Callable[[], Any]] = {
        "reference": lambda: run_cli(train_cmd(*INTERRUPT_RUN,
                                               f"hydra.run.dir={base / 'reference'}"), base),
        "interrupt": lambda: _interrupt_and_resume(base),
        # job 0 repeats the reference run in another process, job 1 fails as it starts
        # (a run to continue that does not exist: what a sweep checks only per job)
        "multirun": lambda: run_cli(train_cmd(
            "-m", *INTERRUPT_RUN, "resume=null,no_such_run",
            f"hydra.sweep.dir={base / 'sweep'}"), base),
        "nan": lambda: run_cli([sys.executable, str(base / "nan_cli.py"), "algo=rpg",
                                "iterations=10", "checkpoint_every=5", "log_every=1",
                                "progress=false", f"hydra.run.dir={base / 'nan'}"], base),
    }
    return RunGroups(jobs, [["interrupt"]], base=base)


@pytest.mark.slow
def test_interrupted_by_sigint_then_resumed_equals_uninterrupted(
        cli_runs: RunGroups) -> None:
    ref = cli_runs["base"] / "reference"
    assert cli_runs["reference"].returncode == 0, cli_runs["reference"].stderr
    res = cli_runs["interrupt"]
    first = res["interrupted"]
    assert first["rc"] == 130, first["stderr"]
    assert "interrupted: stopped by signal" in first["stderr"]
    assert "resume=" in first["stderr"] and "Traceback" not in first["stderr"]
    assert not first["summary_after_signal"], "an interrupted run must not look finished"
    ckpt = first["checkpoint"]
    assert ckpt is not None and 20 <= ckpt["iteration"] < 150
    assert set(ckpt["rng"]) >= {"torch", "numpy", "python", "generator"}
    assert {"algorithm", "config", "wall_s"} <= set(ckpt)
    resumed = res["resumed"]
    assert resumed.returncode == 0, resumed.stderr
    assert "ignoring algo=rpg" in resumed.stderr  # resume uses the run's own config
    assert not res["resume_hydra_dir"].exists(), "the resume call's own Hydra dir is removed"
    assert_same_results(res["run_dir"], ref)


def _sweep_jobs(cli_runs: RunGroups) -> list[Path]:
    return sorted(p for p in (cli_runs["base"] / "sweep").iterdir() if p.is_dir())


def test_same_seed_same_results_across_processes(cli_runs: RunGroups) -> None:
    assert cli_runs["reference"].returncode == 0, cli_runs["reference"].stderr
    twin = _sweep_jobs(cli_runs)[0]  # the same config and seed, run by another process
    assert_same_results(twin, cli_runs["base"] / "reference")


def test_multirun_failure_does_not_stop_the_others(cli_runs: RunGroups) -> None:
    proc = cli_runs["multirun"]
    assert proc.returncode == 1, proc.stderr
    good, bad = _sweep_jobs(cli_runs)
    assert (good / SUMMARY).exists() and not (good / "error.txt").exists()
    assert (bad / "error.txt").exists() and not (bad / SUMMARY).exists()
    assert not (bad / "metrics.csv").exists()
    assert "no_such_run" in (bad / "error.txt").read_text()
    assert "1 job(s) failed" in proc.stderr and "no_such_run" in proc.stderr


def test_nonfinite_metric_through_the_cli(cli_runs: RunGroups) -> None:
    proc = cli_runs["nan"]
    run_dir = cli_runs["base"] / "nan"
    assert proc.returncode == 1, proc.stderr
    assert "losses/grad_norm is nan at iteration 6" in proc.stderr
    assert "last good checkpoint" in proc.stderr and "Traceback" not in proc.stderr
    assert not (run_dir / SUMMARY).exists()
    assert load_checkpoint(run_dir / CHECKPOINT)["iteration"] == 5


# ----------------------------------------------------------------------------------------
# checkpoints and RNG states (in-process)
# ----------------------------------------------------------------------------------------


def _draws(generator: torch.Generator) -> tuple[Any, ...]:
    return (torch.rand(4), np.random.rand(4), random.random(),
            torch.rand(4, generator=generator), torch.randint(0, 100, (3,), generator=generator))


def test_rng_state_round_trip_through_a_checkpoint(tmp_path: Path) -> None:
    generator = torch.Generator().manual_seed(11)
    torch.manual_seed(1)
    np.random.seed(2)
    random.seed(3)
    _draws(generator)  # move away from the seeds
    save_checkpoint(tmp_path / CHECKPOINT, {"rng": rng_state(generator)})
    expected = _draws(generator)
    _draws(generator)
    torch.manual_seed(99)  # scramble every source
    np.random.seed(99)
    random.seed(99)
    generator.manual_seed(99)
    set_rng_state(load_checkpoint(tmp_path / CHECKPOINT)["rng"], generator)
    assert_same_state(list(_draws(generator)), list(expected), "draws")


def test_checkpoint_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / CHECKPOINT
    save_checkpoint(path, {"iteration": 1})
    real_save = torch.save

    def crash_midway(obj: Any, f: Any, *args: Any, **kwargs: Any) -> None:
        Path(f).write_bytes(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", crash_midway)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(path, {"iteration": 2})
    monkeypatch.setattr(torch, "save", real_save)
    assert load_checkpoint(path)["iteration"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [CHECKPOINT]


def _tb_scalars(run_dir: Path, tag: str) -> list[tuple[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    return [(e.step, e.value) for e in acc.Scalars(tag)]


def test_stochastic_run_resumed_in_process_is_bit_identical(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """robust_ac samples with the simulator's generator and torch's global RNG; a SIGTERM
    at iteration 7 and a resume reproduce the uninterrupted run exactly (TensorBoard too)."""
    overrides = [*TINY_AC, "iterations=12", "log_every=2", "checkpoint_every=3", "seed=5"]
    ref_dir, run_dir = tmp_path / "reference", tmp_path / "run"
    train(compose_cfg(*overrides), ref_dir)

    def sigterm_at_7(_algo: Algorithm, t: int, _metrics: dict[str, float]) -> None:
        if t == 7:
            os.kill(os.getpid(), signal.SIGTERM)

    def unhandled(_signum: int, _frame: object) -> None:
        raise AssertionError("SIGTERM reached the test: the trainer did not handle it")

    previous = signal.signal(signal.SIGTERM, unhandled)  # a trainer bug fails, not kills
    try:
        with monkeypatch.context() as m:
            wrap_algorithm(m, "robust_ac", sigterm_at_7)
            with pytest.raises(TrainingInterrupted, match="resume="):
                train(compose_cfg(*overrides), run_dir)
        assert signal.getsignal(signal.SIGTERM) is unhandled, "handler not restored"
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert load_checkpoint(run_dir / CHECKPOINT)["iteration"] == 8
    assert not (run_dir / SUMMARY).exists()
    cfg = compose_cfg(*overrides, f"resume={run_dir}")
    train(cfg, run_dir)
    assert_same_results(run_dir, ref_dir)
    for tag in ("robust/worst_case_J", "losses/value_loss", "losses/grad_norm"):
        assert _tb_scalars(run_dir, tag) == _tb_scalars(ref_dir, tag), tag


class NoisyAlgorithm(Algorithm):
    """A stochastic toy method drawing from every RNG the trainer restores (torch's global
    RNG, numpy, python and the simulator's generator), with an Adam optimiser."""

    def __init__(self, env: Any, cfg: Any, _model: Any, seed: int) -> None:
        self.generator = env.generator
        self.policy = make_policy("softmax", env.n_states, int(env.action_space.n))
        shape = (env.n_states, int(env.action_space.n))
        self.logits = torch.nn.Parameter(torch.zeros(shape, dtype=torch.float64))
        self.optimizer = torch.optim.Adam([self.logits], lr=float(cfg.lr))

    def update(self, t: int) -> dict[str, float]:
        shape, dtype = self.logits.shape, torch.float64
        noise = (torch.randn(shape, dtype=dtype)
                 + torch.randn(shape, generator=self.generator, dtype=dtype)
                 + float(np.random.standard_normal()) + random.gauss(0.0, 1.0))
        loss = ((self.logits - noise) ** 2).mean()
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return {"losses/loss": float(loss.detach())}

    def tables(self) -> dict[str, torch.Tensor]:
        return {"policy": torch.softmax(self.logits.detach(), -1).clone()}

    def state_dict(self) -> dict[str, Any]:
        return {"logits": self.logits.detach().clone(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        with torch.no_grad():
            self.logits.copy_(state["logits"])
        self.optimizer.load_state_dict(state["optimizer"])


def test_every_rng_is_restored_on_resume(tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(ALGORITHMS, "noisy", AlgorithmSpec(RPGConfig, NoisyAlgorithm, "env"))
    overrides = ["algo=rpg", "algo.name=noisy", "iterations=10", "log_every=1", "seed=7",
                 "progress=false"]
    ref_dir, run_dir = tmp_path / "reference", tmp_path / "run"
    train(compose_cfg(*overrides), ref_dir)

    def sigint_at_4(_algo: Algorithm, t: int, _metrics: dict[str, float]) -> None:
        if t == 4:
            os.kill(os.getpid(), signal.SIGINT)

    with monkeypatch.context() as m:
        wrap_algorithm(m, "noisy", sigint_at_4)
        with pytest.raises(TrainingInterrupted):
            train(compose_cfg(*overrides), run_dir)
    random.seed(123)  # whatever the process did in between must not matter
    np.random.seed(123)
    torch.manual_seed(123)
    train(compose_cfg(*overrides, f"resume={run_dir}"), run_dir)
    assert_same_results(run_dir, ref_dir)


def test_resume_needs_a_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="resume="):
        train(compose_cfg("algo=rpg", f"resume={tmp_path}"), tmp_path)


# ----------------------------------------------------------------------------------------
# NaN / inf guards (in-process)
# ----------------------------------------------------------------------------------------


def test_nan_metric_stops_and_keeps_the_last_good_checkpoint(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def nan_at_6(_algo: Algorithm, t: int, metrics: dict[str, float]) -> None:
        if t == 6:
            metrics["losses/grad_norm"] = math.nan

    wrap_algorithm(monkeypatch, "rpg", nan_at_6)
    cfg = compose_cfg("algo=rpg", "iterations=10", "checkpoint_every=5", "progress=false")
    with pytest.raises(NonFiniteError, match=r"losses/grad_norm is nan at iteration 6"):
        train(cfg, tmp_path)
    assert load_checkpoint(tmp_path / CHECKPOINT)["iteration"] == 5
    assert not (tmp_path / SUMMARY).exists()


def test_inf_parameter_stops_with_its_name(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    def poison_at_3(algo: Algorithm, t: int, _metrics: dict[str, float]) -> None:
        if t == 3:
            with torch.no_grad():
                next(algo.policy.parameters()).fill_(math.inf)  # type: ignore[attr-defined]

    wrap_algorithm(monkeypatch, "rpg", poison_at_3)
    cfg = compose_cfg("algo=rpg", "iterations=10", "checkpoint_every=2", "progress=false")
    with pytest.raises(NonFiniteError, match=r"parameter policy\.\S+ is not finite at iter"):
        train(cfg, tmp_path)
    state = load_checkpoint(tmp_path / CHECKPOINT)
    assert state["iteration"] == 2
    assert all(torch.isfinite(v).all() for v in state["algorithm"]["policy"].values())


# ----------------------------------------------------------------------------------------
# devices
# ----------------------------------------------------------------------------------------


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")
@pytest.mark.parametrize("algo", ["rpg", "robust_ac"])
def test_cuda_run(tmp_path: Path, algo: str) -> None:
    extra = TINY_AC[1:] if algo == "robust_ac" else ["progress=false"]
    summary = train(compose_cfg(f"algo={algo}", *extra, "iterations=4", "log_every=2",
                                "device=cuda"), tmp_path)
    assert math.isfinite(summary["worst_case_J"])
    assert (tmp_path / SUMMARY).exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is available here")
def test_cuda_requested_without_a_gpu_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="device='cuda'"):
        train(compose_cfg("algo=rpg", "device=cuda", "progress=false"), tmp_path / "run")




def test_a_monte_carlo_run_resumed_evaluates_as_the_uninterrupted_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """CartPole robust_ppo (Monte-Carlo scoring, its own generator) stopped by SIGTERM after
    an evaluation and resumed: every evaluation, the final one and summary.json included,
    is the uninterrupted run's (the evaluator's generator is checkpointed)."""
    overrides = ["env=cartpole", "algo=robust_ppo", "R=0.15", "iterations=4", "log_every=2",
                 "eval.every=2", "algo.n_envs=8", "algo.n_steps=32", "algo.batch_size=64",
                 "progress=false", "seed=3"]
    ref_dir, run_dir = tmp_path / "reference", tmp_path / "run"
    train(compose_cfg(*overrides), ref_dir)

    def sigterm_at_1(_algo: Algorithm, t: int, _metrics: dict[str, float]) -> None:
        if t == 1:
            os.kill(os.getpid(), signal.SIGTERM)

    def unhandled(_signum: int, _frame: object) -> None:
        raise AssertionError("SIGTERM reached the test: the trainer did not handle it")

    previous = signal.signal(signal.SIGTERM, unhandled)
    try:
        with monkeypatch.context() as m:
            wrap_algorithm(m, "robust_ppo", sigterm_at_1)
            with pytest.raises(TrainingInterrupted, match="resume="):
                train(compose_cfg(*overrides), run_dir)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert load_checkpoint(run_dir / CHECKPOINT)["iteration"] == 2
    train(compose_cfg(*overrides, f"resume={run_dir}"), run_dir)
    assert summary_without_timing(run_dir) == summary_without_timing(ref_dir)
    assert metrics_rows(run_dir) == metrics_rows(ref_dir)
    assert "robust/worst_case_J" in metrics_rows(run_dir)[-1]
