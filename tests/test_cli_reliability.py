"""The real ``python train.py`` (and ``python -m robust_ac.tools.diagnose``) as a user meets it:
unique run dirs, refusals in one line (exit 2, no traceback, no run dir left behind),
unreadable checkpoints, unwritable or full output dirs, memory estimates, Ctrl-C once and
twice, resuming (and resuming a finished run), the end-of-run block, and sweeps on
submitit's local executor and on a Ray cluster started here.

Every subprocess is started by one module fixture, in parallel (each Python start costs
seconds on two cores); the tests then check what each one left.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import torch
from conftest import RunGroups
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from robust_ac.build import validate
from robust_ac.checkpoint import (
    CHECKPOINT,
    RUN_KEYS,
    CheckpointError,
    load_checkpoint,
    rng_state,
    save_checkpoint,
)
from robust_ac.footprint import mem_available
from robust_ac.paths import CONFIG_DIR
from robust_ac.run_dir import LOCK, RunDirError, claim
from robust_ac.tools.launch import FailureReport

REPO = Path(__file__).resolve().parents[1]
TRAIN = str(REPO / "train.py")
TIMEOUT = 300
TINY = ["algo=rpg", "iterations=3", "progress=false"]
# robust_ac with ~1-3 s iterations on two cores: a signal lands inside an iteration
SLOW = ["algo=robust_ac", "iterations=2", "algo.critic_steps=1500", "algo.td_batch=8",
        "algo.pairs=8", "progress=false"]
HAS_RAY = importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is not None
HAS_SUBMITIT = importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is not None


@dataclass
class Proc:
    """What a finished subprocess left: exit status and output."""

    rc: int
    out: str
    err: str
    extra: dict[str, Any]


def child_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "RAY_ADDRESS")}
    return {**env, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **extra}


def run(args: list[str], cwd: Path, env: dict[str, str] | None = None,
        preexec: Callable[[], None] | None = None) -> Proc:
    proc = subprocess.run(args, cwd=cwd, env=env or child_env(), capture_output=True,
                          text=True, timeout=TIMEOUT, check=False, preexec_fn=preexec)
    return Proc(proc.returncode, proc.stdout, proc.stderr, {})


def train(*args: str, cwd: Path, **kwargs: Any) -> Proc:
    return run([sys.executable, TRAIN, *args], cwd, **kwargs)


def one_line(proc: Proc, code: int = 2) -> str:
    """The single stderr line of a refused command (exit ``code``, no traceback)."""
    assert proc.rc == code, (proc.rc, proc.err[-2000:])
    assert "Traceback" not in proc.err and "Traceback" not in proc.out, proc.err
    lines = proc.err.strip().splitlines()
    assert len(lines) == 1, proc.err
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]


def compose_cfg(*overrides: str) -> Any:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides),
                       return_hydra_config=True)


# ----------------------------------------------------------------------------------------
# the jobs (each returns a Proc; started together by the fixture)
# ----------------------------------------------------------------------------------------


def _together(cmds: list[list[str]], cwd: Path, env: dict[str, str] | None = None
              ) -> list[Proc]:
    """Start every command at once; wait for all."""
    procs = [subprocess.Popen(c, cwd=cwd, env=env or child_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for c in cmds]
    outs = [p.communicate(timeout=TIMEOUT) for p in procs]
    return [Proc(p.returncode, o, e, {}) for p, (o, e) in zip(procs, outs, strict=True)]


# Monte-Carlo evaluation on a Garnet (a cheap one), with a low memory-warning threshold
MC = [*TINY, "eval.method=mc", "eval.episodes=4", "eval.rollouts=2", "eval.starts=8",
      "eval.candidates=8", "eval.max_steps=50"]


def _twins(base: Path) -> list[Proc]:
    """Two identical commands (default run dirs) started at once."""
    cwd = base / "twins"
    cwd.mkdir()
    return _together([[sys.executable, TRAIN, *MC]] * 2, cwd,
                     child_env(ROBUST_AC_MEMORY_WARN_GB="0.01"))


def _same_dir(base: Path) -> list[Proc]:
    return _together([[sys.executable, TRAIN, *TINY, f"hydra.run.dir={base / 'same'}"]] * 2,
                     base)


def _saved_run(run_dir: Path, checkpoint: bytes | None) -> Path:
    """A run dir with a valid config.yaml and the given checkpoint.pt bytes."""
    run_dir.mkdir(parents=True)
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        task = compose(config_name="config", overrides=TINY)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(validate(task), resolve=True))
    if checkpoint is not None:
        (run_dir / CHECKPOINT).write_bytes(checkpoint)
    return run_dir


def _real_checkpoint_bytes(tmp: Path) -> bytes:
    generator = torch.Generator().manual_seed(0)
    path = tmp / "real.pt"
    save_checkpoint(path, {"iteration": 1, "wall_s": 0.1, "rng": rng_state(generator),
                           "algorithm": {"theta": torch.zeros(12, 6, dtype=torch.float64)}})
    return path.read_bytes()


def _interrupted_once(base: Path) -> dict[str, Any]:
    """SIGINT once inside iteration 1; then resume it to the end; then resume it again."""
    run_dir = base / "once"
    out = _signalled(run_dir, base, signals=1)
    resumed = train(f"resume={run_dir}", "progress=false", cwd=base)
    summary = run_dir / "summary.json"
    before = (summary.read_bytes(), summary.stat().st_mtime_ns) if summary.exists() else None
    again = train(f"resume={run_dir}", cwd=base)
    after = (summary.read_bytes(), summary.stat().st_mtime_ns) if summary.exists() else None
    return {"first": out, "resumed": resumed, "again": again, "summary_before": before,
            "summary_after": after, "run_dir": run_dir}


def _signalled(run_dir: Path, base: Path, signals: int) -> Proc:
    """Start a SLOW run, SIGINT it once the loop runs, and (``signals=2``) once more."""
    err_path = base / f"{run_dir.name}.stderr"
    with err_path.open("w") as err:
        proc = subprocess.Popen([sys.executable, TRAIN, *SLOW, f"hydra.run.dir={run_dir}"],
                                cwd=base, env=child_env(), stdout=subprocess.DEVNULL,
                                stderr=err)
    deadline = time.monotonic() + TIMEOUT
    while not (run_dir / "metrics.csv").exists() and proc.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)  # iteration 0's evaluation is logged just before the loop starts
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    while "stopping after this iteration" not in err_path.read_text() \
            and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    extra = {"message_s": time.monotonic() - sent, "alive_at_message": proc.poll() is None,
             "checkpoint_at_message": (run_dir / CHECKPOINT).exists()}
    if signals == 2:
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
    proc.wait(timeout=TIMEOUT)
    return Proc(proc.returncode, "", err_path.read_text(), extra)


FULL_DISK = textwrap.dedent("""
    # the real CLI on a file system that reports no free space
    import os
    from robust_ac.tools.train import main

    class Full:
        f_bavail, f_frsize = 0, 4096

    os.statvfs = lambda path: Full()
    main()
""")


def _limit_file_size() -> None:  # a full disk in the middle of the run: writes fail
    resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ray_sweep(base: Path) -> Proc:
    """A local Ray cluster (``ray start --head``), then a sweep on it through
    ``hydra/launcher=ray_cluster``; the cluster's process group is stopped afterwards."""
    temp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: socket paths <= 107
    port = _free_port()
    ray_cli = Path(sys.executable).with_name("ray")
    log_path = base / "ray_head.log"
    with log_path.open("w") as log:
        head = subprocess.Popen([str(ray_cli), "start", "--head", "--block", f"--port={port}",
                                 "--num-cpus=2", "--include-dashboard=false",
                                 "--disable-usage-stats", f"--temp-dir={temp}"],
                                stdout=log, stderr=subprocess.STDOUT, env=child_env(),
                                start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in log_path.read_text():
            if head.poll() is not None or time.monotonic() > deadline:
                return Proc(-1, "", log_path.read_text(), {"cluster": False})
            time.sleep(0.1)
        proc = train("-m", "hydra/launcher=ray_cluster", *TINY, "env=garnet,cartpole",
                     f"hydra.sweep.dir={base / 'ray_sweep'}", cwd=base,
                     env=child_env(RAY_ADDRESS=f"127.0.0.1:{port}"))
        proc.extra["cluster"] = True
        return proc
    finally:
        os.killpg(head.pid, signal.SIGTERM)  # the group this test started, by its id
        try:
            head.wait(timeout=15)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(head.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        head.wait(timeout=15)
        shutil.rmtree(temp, ignore_errors=True)


ONLY = os.environ.get("CLI_RELIABILITY_ONLY")  # a comma list of job names (debugging)


def _jobs(base: Path) -> dict[str, Callable[[], Any]]:
    taken = _saved_run(base / "taken", None)
    real = _real_checkpoint_bytes(base)
    _saved_run(base / "ckpt_truncated", real[: len(real) // 2])
    readonly = base / "readonly"
    readonly.mkdir()
    readonly.chmod(0o555)  # root ignores it: the job runs only for other users
    (base / "full.py").write_text(FULL_DISK)
    jobs: dict[str, Callable[[], Any]] = {
        # the long chains first
        "once": lambda: _interrupted_once(base),
        "twice": lambda: _signalled(base / "twice", base, signals=2),
        "twins": lambda: _twins(base),
        "same_dir": lambda: _same_dir(base),
        "taken": lambda: train(*TINY, f"hydra.run.dir={taken}", cwd=base),
        "sysfs": lambda: train(*TINY, "hydra.run.dir=/sys/robust_ac_test_run", cwd=base),
        "full": lambda: run([sys.executable, str(base / "full.py"), *TINY,
                             f"hydra.run.dir={base / 'full'}"], base),
        "fsize": lambda: train("algo=rpg", "iterations=3", "env.n_states=60", "progress=false",
                               f"hydra.run.dir={base / 'fsize'}", cwd=base,
                               preexec=_limit_file_size),
        "memory": lambda: train(*TINY, "env.n_states=100000", f"hydra.run.dir={base / 'mem'}",
                                cwd=base),
        "frozenlake": lambda: train(*TINY, "env=frozenlake", "+env.kwargs.map_name=9x9",
                                    f"hydra.run.dir={base / 'frozen'}", cwd=base),
        "diagnose_help": lambda: run([sys.executable, "-m", "robust_ac.tools.diagnose", "--help"],
                                     base),
        "train_help": lambda: train("--help", cwd=base),
    }
    if os.geteuid() != 0:
        jobs["readonly"] = lambda: train(*TINY, f"hydra.run.dir={readonly / 'run'}", cwd=base)
    jobs["ckpt_truncated"] = lambda: train(f"resume={base / 'ckpt_truncated'}", cwd=base)
    if HAS_SUBMITIT:
        jobs["submitit"] = lambda: train("-m", "hydra/launcher=submitit_local", *TINY,
                                         "env=garnet,cartpole",
                                         f"hydra.sweep.dir={base / 'submitit'}", cwd=base)
    if HAS_RAY:
        jobs["ray"] = lambda: _ray_sweep(base)
    if ONLY:
        jobs = {k: v for k, v in jobs.items() if k in ONLY.split(",")}
    return jobs


# read only by slow tests: the Ctrl-C chains (a run of 1-3 s iterations, interrupted, then
# resumed twice: three processes in a row) and the sweeps on submitit's local executor and
# on Ray (a process per job, or a cluster)
SLOW_JOBS = ("once", "twice", "submitit", "ray")


@pytest.fixture(scope="module")
def cli(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunGroups]:
    """Every job, run when a test first reads it: the jobs slow tests read together, the
    others together."""
    base = tmp_path_factory.mktemp("cli_reliability")
    jobs = _jobs(base)
    t0 = time.monotonic()
    done: dict[str, float] = {}

    def timed(name: str) -> Callable[[], Any]:
        def job() -> Any:
            try:
                return jobs[name]()
            finally:
                done[name] = time.monotonic() - t0
        return job

    yield RunGroups({k: timed(k) for k in jobs}, [SLOW_JOBS], base=base)
    print("\njobs done at (s):", ", ".join(f"{k} {v:.0f}" for k, v in
                                           sorted(done.items(), key=lambda kv: kv[1])))
    (base / "readonly").chmod(0o755)


def _listing(path: Path) -> list[str]:
    return sorted(p.name for p in path.iterdir())


# ----------------------------------------------------------------------------------------
# run directories
# ----------------------------------------------------------------------------------------


def test_two_identical_commands_started_together_get_two_dirs(cli: RunGroups) -> None:
    procs = cli["twins"]
    assert [p.rc for p in procs] == [0, 0], [p.err for p in procs]
    dirs = sorted((cli["base"] / "twins" / "outputs").glob("*/*"))
    assert len(dirs) == 2, dirs
    pattern = r"\d{2}-\d{2}-\d{2}\.\d{6}_rpg_garnet_R0\.15_s0_[0-9a-f]{4}"  # time.µs_..._uid
    for d in dirs:
        assert re.fullmatch(pattern, d.name), d.name
        assert len(list((d / "tb").glob("events.out.tfevents.*"))) == 1
        rows = (d / "metrics.csv").read_text().splitlines()
        assert [r.split(",")[0] for r in rows[1:]] == ["0", "3"]
        assert not (d / LOCK).exists()
    printed = sorted(re.search(r"run dir\s+(\S+)", p.out)[1] for p in procs)  # type: ignore[index]
    assert printed == [str(d) for d in dirs]


def test_the_sweep_dir_is_unique_too() -> None:
    a, b = (OmegaConf.select(compose_cfg(*TINY), "hydra.sweep.dir") for _ in range(2))
    assert a != b
    assert re.fullmatch(r"multirun/\d{4}-\d{2}-\d{2}/\d{2}-\d{2}-\d{2}\.\d{6}_[0-9a-f]{4}", a)


def test_one_explicit_dir_two_runs_at_once_one_is_refused(cli: RunGroups) -> None:
    procs = sorted(cli["same_dir"], key=lambda p: p.rc)
    assert [p.rc for p in procs] == [0, 2], [p.err for p in procs]
    line = one_line(procs[1])
    assert "is in use by another run" in line or "already holds a run" in line, line
    same = cli["base"] / "same"
    assert len(list((same / "tb").glob("events.out.tfevents.*"))) == 1
    assert len((same / "metrics.csv").read_text().splitlines()) == 3  # header, 0, 3
    assert not (same / LOCK).exists()


def test_an_explicit_dir_holding_a_run_is_refused(cli: RunGroups) -> None:
    line = one_line(cli["taken"])
    taken = cli["base"] / "taken"
    assert f"hydra.run.dir={taken} already holds a run (config.yaml)" in line
    assert f"resume={taken}" in line
    assert _listing(taken) == ["config.yaml"]  # untouched: no .hydra, no train.log


# ----------------------------------------------------------------------------------------
# failures in one line
# ----------------------------------------------------------------------------------------


def test_an_unreadable_checkpoint_is_one_line(cli: RunGroups) -> None:
    run_dir = cli["base"] / "ckpt_truncated"
    line = one_line(cli["ckpt_truncated"])
    assert line == (f"error: checkpoint {run_dir / CHECKPOINT} is unreadable (a truncated or "
                    f"damaged torch.save archive of {(run_dir / CHECKPOINT).stat().st_size} "
                    "bytes)"), line
    assert _listing(run_dir) == ["checkpoint.pt", "config.yaml"]  # no .hydra, no lock


@pytest.mark.parametrize(("data", "reason"), [
    (b"", "the file is empty"),
    (bytes(range(7, 256)) * 40, "9960 bytes that torch.save did not write"),
    (None, "it holds a list, not a checkpoint dict"),
    ({"iteration": 3}, "not a run checkpoint: no wall_s, rng, algorithm"),
])
def test_every_unreadable_checkpoint_names_its_reason(tmp_path: Path, data: Any,
                                                      reason: str) -> None:
    """The other unreadable files (the CLI prints this message as the truncated one)."""
    path = tmp_path / CHECKPOINT
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        torch.save([1, 2] if data is None else data, path)
    with pytest.raises(CheckpointError) as info:
        load_checkpoint(path, RUN_KEYS)
    assert str(info.value) == f"checkpoint {path} is unreadable ({reason})"


def test_frozenlake_with_an_unknown_map_is_one_line(cli: RunGroups) -> None:
    line = one_line(cli["frozenlake"])
    assert "map_name" in line and "9x9" in line, line
    assert not (cli["base"] / "frozen").exists()


@pytest.mark.parametrize(("name", "piece"), [
    ("sysfs", "cannot write the run directory /sys/robust_ac_test_run"),
    ("readonly", "Permission denied"),
    ("full", "has 0 MB free"),
])
def test_an_unwritable_or_full_output_dir_is_one_line(cli: RunGroups, name: str,
                                                      piece: str) -> None:
    """Root ignores permissions: ``readonly`` (chmod 555) is checked only as another user;
    a path under a file, sysfs (mounted read-only) and a full disk fail for root too."""
    if name == "readonly" and os.geteuid() == 0:
        pytest.skip("root bypasses permissions (the other cases cover root)")
    if name == "sysfs" and not Path("/sys").is_dir():
        pytest.skip("no sysfs (it refuses new directories, even to root)")
    line = one_line(cli[name])
    assert "cannot write the run directory" in line and piece in line, line
    base = cli["base"]
    assert not Path("/sys/robust_ac_test_run").exists()
    assert not (base / "full").exists() and _listing(base / "readonly") == []


def test_a_write_failure_mid_run_is_one_line(cli: RunGroups) -> None:
    """RLIMIT_FSIZE makes every write past 64 KB fail, as a full disk does."""
    line = one_line(cli["fsize"])
    assert "cannot write the run directory" in line and "File too large" in line, line
    assert "no checkpoint was written" in line or "last good checkpoint" in line


@pytest.mark.skipif(mem_available() is None, reason="no /proc/meminfo MemAvailable here")
def test_a_garnet_beyond_the_memory_is_refused_before_building(cli: RunGroups) -> None:
    line = one_line(cli["memory"])
    assert "env.n_states=100000" in line and "GB of memory" in line, line
    assert "dense P" in line and "available here (MemAvailable" in line, line
    assert not (cli["base"] / "mem").exists()


def test_a_large_run_warns_and_runs(cli: RunGroups) -> None:
    for proc in cli["twins"]:  # ROBUST_AC_MEMORY_WARN_GB=0.01: every run is "large"
        assert proc.rc == 0, proc.err
        assert proc.err.startswith("warning: this run needs about"), proc.err


@pytest.mark.parametrize(("where", "reason"), [
    ("run", "(a file of that name exists)"),
    ("run/sub", "run is a file, not a directory)"),
])
def test_a_file_in_the_way_of_the_run_dir(tmp_path: Path, where: str, reason: str) -> None:
    (tmp_path / "run").write_text("")
    with pytest.raises(RunDirError) as info:
        claim(tmp_path / where)
    assert str(info.value).startswith(f"cannot write the run directory {tmp_path / where} ")
    assert reason in str(info.value) and (tmp_path / "run").is_file()


def test_diagnose_help_prints_usage(cli: RunGroups) -> None:
    proc = cli["diagnose_help"]
    assert proc.rc == 0, proc.err
    assert proc.out.startswith("usage: python -m robust_ac.tools.diagnose"), proc.out
    assert "Traceback" not in proc.err and proc.err == ""


def test_train_help_lists_only_config_files(cli: RunGroups) -> None:
    proc = cli["train_help"]
    assert proc.rc == 0, proc.err
    assert "schema" not in proc.out.lower()
    stems = ", ".join(sorted(p.stem for p in (Path(CONFIG_DIR) / "algo").glob("*.yaml")))
    assert f"algo: {stems}\n" in proc.out, proc.out[:600]


# ----------------------------------------------------------------------------------------
# Ctrl-C, resume, the end-of-run block
# ----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_first_ctrl_c_says_so_at_once_then_checkpoints(cli: RunGroups) -> None:
    first = cli["once"]["first"]
    assert first.rc == 130, first.err
    lines = first.err.strip().splitlines()
    assert lines[0].startswith("stopping after this iteration, writing a checkpoint"), lines
    assert first.extra["alive_at_message"] and not first.extra["checkpoint_at_message"]
    assert first.extra["message_s"] < 1.0
    assert lines[-1].startswith("interrupted: stopped by signal 2 after iteration 1")
    assert len(lines) == 2 and "Traceback" not in first.err
    run_dir = cli["once"]["run_dir"]
    assert (run_dir / CHECKPOINT).exists() and not (run_dir / LOCK).exists()


@pytest.mark.slow
def test_a_resumed_run_says_where_it_resumes(cli: RunGroups) -> None:
    resumed, run_dir = cli["once"]["resumed"], cli["once"]["run_dir"]
    assert resumed.rc == 0, resumed.err
    assert f"resuming from iteration 1 of 2 in {run_dir}" in resumed.out
    assert "run finished" in resumed.out
    assert json.loads((run_dir / "summary.json").read_text())["iterations"] == 2
    assert not (run_dir / LOCK).exists()


@pytest.mark.slow
def test_resuming_a_finished_run_says_so_and_keeps_summary(cli: RunGroups) -> None:
    again = cli["once"]["again"]
    assert again.rc == 0, again.err
    assert "run already finished: nothing to resume" in again.out
    assert "resuming from" not in again.out
    assert cli["once"]["summary_before"] is not None
    assert cli["once"]["summary_after"] == cli["once"]["summary_before"]


@pytest.mark.slow
def test_second_ctrl_c_stops_at_once_in_one_line(cli: RunGroups) -> None:
    proc = cli["twice"]
    assert proc.rc == 130, proc.err
    lines = proc.err.strip().splitlines()
    assert lines[0].startswith("stopping after this iteration")
    assert lines[1:] == ["stopped at once, no checkpoint written"], lines
    assert "Traceback" not in proc.err
    run_dir = cli["base"] / "twice"
    assert not (run_dir / CHECKPOINT).exists() and not (run_dir / "summary.json").exists()
    assert not (run_dir / LOCK).exists()


def test_the_end_of_run_block_shows_the_headline_numbers(cli: RunGroups) -> None:
    proc = min(cli["same_dir"], key=lambda p: p.rc)  # exact evaluation
    run_dir = Path(re.search(r"run dir\s+(\S+)", proc.out)[1])  # type: ignore[index]
    summary = json.loads((run_dir / "summary.json").read_text())
    block = proc.out[proc.out.index("run finished"):]
    for key in ("algo", "env", "R", "seed", "iterations", "elapsed", "training loop",
                "worst_case_J", "normalized_score", "relative_gap", "greedy_relative_gap"):
        assert re.search(rf"^  {key}\s", block, re.M), (key, block)
    assert f"{summary['worst_case_J']:.6g}" in block
    # the whole run (set-up and the first evaluation included) and the training loop alone
    assert summary["elapsed_s"] > summary["wall_s"] > 0
    assert re.search(r"^  elapsed\s+\d[\d.]* s$", block, re.M), block


def test_the_end_of_run_block_of_a_monte_carlo_run(cli: RunGroups) -> None:
    proc = cli["twins"][0]
    run_dir = Path(re.search(r"run dir\s+(\S+)", proc.out)[1])  # type: ignore[index]
    summary = json.loads((run_dir / "summary.json").read_text())
    block = proc.out[proc.out.index("run finished"):]
    for key in ("worst_case_J", "worst_case_J_ci", "nominal_return_mean"):
        assert key in summary and re.search(rf"^  {key}\s", block, re.M), (key, block)


# ----------------------------------------------------------------------------------------
# sweeps on a real engine
# ----------------------------------------------------------------------------------------


# the failing job: what only building the run shows (every job's config is valid, so the
# sweep starts; algo=rpg needs a tabular model, which CartPole has not)
BUILD_FAILURE = "algo=rpg on env=CartPole-v1"


def _check_sweep(proc: Proc, sweep: Path) -> None:
    assert proc.rc == 1, proc.err[-3000:]
    assert "1 job(s) failed" in proc.err and BUILD_FAILURE in proc.err, proc.err[-3000:]
    good, bad = sorted(p for p in sweep.iterdir() if p.is_dir() and p.name[0].isdigit())
    summary = json.loads((good / "summary.json").read_text())
    assert summary["iterations"] == 3 and not (good / "error.txt").exists()
    assert "run finished" in (good / "train.log").read_text()
    assert BUILD_FAILURE in (bad / "error.txt").read_text()
    assert not (bad / "summary.json").exists() and not (bad / "metrics.csv").exists()
    assert not list(sweep.rglob(LOCK))


@pytest.mark.slow
@pytest.mark.skipif(not HAS_SUBMITIT, reason="pip install hydra-submitit-launcher")
def test_submitit_local_runs_a_sweep_and_collects_failures(cli: RunGroups) -> None:
    """The code path of submitit_slurm (pickled jobs in their own processes) minus SLURM."""
    _check_sweep(cli["submitit"], cli["base"] / "submitit")
    assert (cli["base"] / "submitit" / ".submitit").is_dir()


@pytest.mark.slow
@pytest.mark.skipif(not HAS_RAY, reason="pip install -e '.[ray]' (hydra-ray-launcher, ray)")
def test_ray_cluster_runs_a_sweep_and_collects_failures(cli: RunGroups) -> None:
    proc = cli["ray"]
    if not proc.extra["cluster"]:
        pytest.skip(f"ray start --head failed here: {proc.err[-500:]}")
    _check_sweep(proc, cli["base"] / "ray_sweep")


def test_a_sweep_dir_holding_runs_is_refused(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "0_rpg_R0.15_s0").mkdir()
    (tmp_path / "0_rpg_R0.15_s0" / "summary.json").write_text("{}")
    cfg = compose_cfg(*TINY, f"hydra.sweep.dir={tmp_path}")
    with pytest.raises(SystemExit) as info:
        FailureReport().on_multirun_start(cfg)
    assert info.value.code == 2
    line = capsys.readouterr().err.strip()
    assert line == (f"error: hydra.sweep.dir={tmp_path} already holds runs (0_rpg_R0.15_s0/...);"
                    " use another directory, or leave hydra.sweep.dir unset for a new one")
    FailureReport().on_multirun_start(compose_cfg(*TINY, f"hydra.sweep.dir={tmp_path / 'new'}"))


@pytest.mark.skipif(not HAS_SUBMITIT, reason="pip install hydra-submitit-launcher")
def test_the_slurm_preset_sets_the_cluster_keys() -> None:
    """The preset's keys reach sbatch (partition, time, cpus, array parallelism)."""
    from submitit.slurm.slurm import _make_sbatch_string

    launcher = compose_cfg("hydra/launcher=slurm", "hydra.launcher.partition=cpu",
                           "hydra.launcher.timeout_min=30",
                           "hydra.launcher.array_parallelism=4").hydra.launcher
    text = _make_sbatch_string(
        command="python -m submitit.core._submit", folder="/tmp/x", partition=launcher.partition,
        time=launcher.timeout_min, cpus_per_task=launcher.cpus_per_task,
        mem=f"{launcher.mem_gb}GB", array_parallelism=launcher.array_parallelism, map_count=10)
    for line in ("#SBATCH --partition=cpu", "#SBATCH --time=30", "#SBATCH --cpus-per-task=1",
                 "#SBATCH --array=0-9%4", "#SBATCH --mem=4GB"):
        assert line in text, text


def test_reproduce_launcher_option() -> None:
    spec = importlib.util.spec_from_file_location("reproduce", REPO / "scripts/reproduce.py")
    assert spec is not None and spec.loader is not None
    reproduce = importlib.util.module_from_spec(spec)
    sys.modules["reproduce"] = reproduce  # its dataclasses look their module up
    try:
        spec.loader.exec_module(reproduce)
    finally:
        del sys.modules["reproduce"]
    assert set(reproduce.LAUNCHERS) >= {"joblib", "submitit_local", "slurm", "ray"}
    assert reproduce.launcher_overrides("submitit_local", 2) == ["hydra/launcher=submitit_local"]
    assert reproduce.launcher_overrides("slurm", 2) == ["hydra/launcher=slurm"]
    env = os.environ.pop("RAY_ADDRESS", None)
    try:
        assert reproduce.launcher_overrides("ray", 3) == [
            "hydra/launcher=ray", "++hydra.launcher.ray.init.num_cpus=3"]
        os.environ["RAY_ADDRESS"] = "127.0.0.1:6379"
        assert reproduce.launcher_overrides("ray", 3) == ["hydra/launcher=ray_cluster"]
    finally:
        os.environ.pop("RAY_ADDRESS", None)
        if env is not None:
            os.environ["RAY_ADDRESS"] = env
    for launcher in ("submitit_local", "slurm", "ray"):
        if launcher != "ray" or HAS_RAY:
            cfg = compose_cfg(*TINY, *reproduce.launcher_overrides(launcher, 2))
            assert "_target_" in cfg.hydra.launcher
