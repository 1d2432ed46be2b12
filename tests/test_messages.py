"""What a user reads: durations as a person writes them, the two times a run reports, and
messages that say what to do."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from robust_ac.build import validate
from robust_ac.config import ConfigError
from robust_ac.envs.npz import load_npz
from robust_ac.paths import CONFIG_DIR
from robust_ac.run_dir import LOCK
from robust_ac.tools.launch import family_warning
from robust_ac.tools.summary import duration, summary_block
from robust_ac.trainer import train

REPO = Path(__file__).resolve().parents[1]
TRAIN = str(REPO / "train.py")
# a run whose loop goes on until it is stopped (rpg on G(100, 6): about 5 ms an iteration)
ENDLESS = ["algo=rpg", "env.n_states=100", "iterations=1000000", "progress=false"]


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize(("seconds", "text"), [
    (0.0177, "0.018 s"), (8.3, "8.3 s"), (45.23, "45.2 s"), (59.96, "1 min 00 s"),
    (61.4, "1 min 01 s"), (1165.0, "19 min 25 s"), (3599.4, "59 min 59 s"),
    (3599.6, "1 h 00 min"), (3720.0, "1 h 02 min"), (7322.0, "2 h 02 min"),
])
def test_durations_read_as_a_person_writes_them(seconds: float, text: str) -> None:
    assert duration(seconds) == text


def test_the_end_block_gives_both_times(tmp_path: Path) -> None:
    block = summary_block("run finished", tmp_path, {"iterations": 3, "elapsed_s": 1170.2,
                                                     "wall_s": 1165.0})
    assert "  elapsed        19 min 30 s" in block
    assert "  training loop  19 min 25 s" in block
    assert "e+03" not in block


def test_a_run_reports_the_loop_and_the_whole_run(tmp_path: Path) -> None:
    summary = train(compose_cfg("algo=rpg", "progress=false", "iterations=5"), tmp_path)
    assert 0 < summary["wall_s"] < summary["elapsed_s"]


# ----------------------------------------------------------------------------------------
# messages that say what to do (in-process)
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("content", "why"), [
    (b"P = [[1.0]]\n", "not an .npz archive: not a zip archive of arrays"),
    (b"", "not an .npz archive: an empty file"),
    (b"PK\x03\x04 cut short", "not an .npz archive: a truncated or damaged zip archive"),
])
def test_a_file_that_is_no_npz_archive_says_so(tmp_path: Path, content: bytes,
                                                why: str) -> None:
    path = tmp_path / "model.npz"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as info:
        load_npz(path)
    assert str(info.value).startswith(f"invalid config: env.path='{path}' ({why}); allowed: ")
    assert "pickle" not in str(info.value)


def test_a_single_array_says_it_is_no_archive(tmp_path: Path) -> None:
    path = tmp_path / "model.npz"
    with path.open("wb") as f:
        np.save(f, np.ones(3))
    with pytest.raises(ConfigError, match=r"\(a single array \(\.npy\), not an \.npz archive\)"):
        load_npz(path)


@pytest.mark.parametrize(("override", "line"), [
    ("model.policy_hidden=abc",
     "invalid config: model.policy_hidden='abc'; allowed: a list of ints, e.g. [64, 64]"),
    ("model.critic_hidden=5",
     "invalid config: model.critic_hidden=5; allowed: a list of ints, e.g. [64, 64]"),
])
def test_a_layer_list_that_is_no_list_says_a_list_of_ints(override: str, line: str) -> None:
    with pytest.raises(ConfigError) as info:
        validate(compose_cfg("algo=rpg", override))
    assert str(info.value) == line


def test_env_params_that_is_no_mapping_says_so() -> None:
    with pytest.raises(ConfigError) as info:
        validate(compose_cfg("env=cartpole", "env.params=abc"))
    assert str(info.value) == ("invalid config: env.params='abc'; allowed: a mapping, e.g. "
                               "{key: value}")


@pytest.mark.parametrize(("group", "name", "expected"), [
    ("gym", "Pendulum-v1", "warning: Pendulum-v1 has a Box action space, but env.family="
     "discrete holds the discrete-action family's values; use env=gym_box "
     "env.name=Pendulum-v1 (or env=pendulum, its own config)"),
    ("gym_box", "CartPole-v1", "warning: CartPole-v1 has a Discrete action space, but "
     "env.family=box holds the continuous-action family's values; use env=gym "
     "env.name=CartPole-v1 (or env=cartpole, its own config)"),
    ("gym_box", "MountainCarContinuous-v0", None),
    ("gym", "Acrobot-v1", None),
    ("gym", "Taxi-v4", None),
])
def test_an_action_space_the_family_does_not_fit_is_a_warning(group: str, name: str,
                                                             expected: str | None) -> None:
    env = compose_cfg(f"env={group}", f"env.name={name}").env
    assert family_warning(env) == expected
    assert family_warning(OmegaConf.create({"kind": "garnet", "name": "garnet"})) is None


# ----------------------------------------------------------------------------------------
# the same through python train.py (started together)
# ----------------------------------------------------------------------------------------


def _child_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    return {**env, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _train(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, TRAIN, *args], cwd=cwd, env=_child_env(),
                          capture_output=True, text=True, timeout=300, check=False)


def _signalled(run_dir: Path, signals: list[int], *extra: str) -> dict[str, Any]:
    """Start an ENDLESS run, send ``signals`` once its loop runs; what it left."""
    err_path = run_dir.parent / f"{run_dir.name}.stderr"
    with err_path.open("w") as err_file:
        proc = subprocess.Popen([sys.executable, TRAIN, *ENDLESS, *extra,
                                 f"hydra.run.dir={run_dir}"],
                                cwd=run_dir.parent, env=_child_env(), stdout=subprocess.PIPE,
                                stderr=err_file, text=True)
        deadline = time.monotonic() + 300
        while not (run_dir / "metrics.csv").exists() and proc.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # iteration 0's evaluation is logged just before the loop starts
        for signum in signals:
            proc.send_signal(signum)
            # the next signal once this one is handled (its message written), not by a clock:
            # under load a fixed pause can fall after the iteration has ended
            heard = time.monotonic() + 30
            while "stopping after this iteration" not in err_path.read_text() \
                    and proc.poll() is None and time.monotonic() < heard:
                time.sleep(0.002)
        out, _ = proc.communicate(timeout=300)
    err = err_path.read_text()
    log = run_dir / "train.log"
    return {"rc": proc.returncode, "out": out, "err": err,
            "log": log.read_text() if log.exists() else ""}


def _in_progress(base: Path) -> Path:
    """A run dir as a run in progress leaves it before its first checkpoint: config.yaml
    and a lock held by a live process (this one)."""
    run_dir = base / "in_progress"
    run_dir.mkdir()
    cfg = validate(compose_cfg("algo=rpg", "iterations=3", "progress=false"))
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    (run_dir / LOCK).write_text(f"{socket.gethostname()} {os.getpid()}\n")
    return run_dir


@pytest.fixture(scope="module")
def cli(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    base = tmp_path_factory.mktemp("messages")
    text = base / "model.npz"
    text.write_text("P = [[1.0]]\n")
    busy = _in_progress(base)
    jobs: dict[str, Callable[[], Any]] = {
        "sigterm": lambda: _signalled(base / "sigterm", [signal.SIGTERM]),
        # G(800, 6): about 100 ms an iteration, so that the second signal lands in the first
        # one's iteration
        "sigterm_twice": lambda: _signalled(base / "sigterm_twice",
                                            [signal.SIGTERM, signal.SIGTERM],
                                            "env.n_states=800"),
        "sigint": lambda: _signalled(base / "sigint", [signal.SIGINT]),
        "npz_text": lambda: _train("algo=rpg", "env=npz", f"env.path={text}",
                                   f"hydra.run.dir={base / 'npz'}", cwd=base),
        "hidden": lambda: _train("algo=rpg", "model.policy_hidden=abc",
                                 f"hydra.run.dir={base / 'hidden'}", cwd=base),
        # the warning comes before the run is built (rpg then refuses Pendulum: no model)
        "gym_box_id": lambda: _train("algo=rpg", "env=gym", "env.name=Pendulum-v1",
                                     f"hydra.run.dir={base / 'gym'}", cwd=base),
        "busy": lambda: _train(f"resume={busy}", cwd=base),
        "moved": lambda: _train("env=cartpole", "env.critic_lr=0.1",
                                f"hydra.run.dir={base / 'moved'}", cwd=base),
    }
    with ThreadPoolExecutor(max_workers=len(jobs)) as pool:
        futures = {k: pool.submit(f) for k, f in jobs.items()}
        results: dict[str, Any] = {k: f.result() for k, f in futures.items()}
    results["base"] = base
    return results


def _one_line(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


def test_the_cli_says_a_text_file_is_no_npz_archive(cli: dict[str, Any]) -> None:
    line = _one_line(cli["npz_text"])
    assert "(not an .npz archive: not a zip archive of arrays)" in line
    assert "pickle" not in line


def test_the_cli_says_a_list_of_ints(cli: dict[str, Any]) -> None:
    assert _one_line(cli["hidden"]) == ("error: invalid config: model.policy_hidden='abc'; "
                                       "allowed: a list of ints, e.g. [64, 64]")


def test_the_cli_names_the_new_home_of_a_key_that_left_the_env_files(
        cli: dict[str, Any]) -> None:
    line = _one_line(cli["moved"])
    assert line.startswith("error: invalid config: env.critic_lr is no longer an env key")
    assert "allowed: algo.critic_lr=..." in line and "algo.families.<family>.critic_lr" in line
    assert not (cli["base"] / "moved").exists()


@pytest.mark.parametrize(("override", "new"), [
    ("+env.actor_lr=0.1", "algo.actor_lr"), ("+env.ac_iterations=5", "algo.iterations"),
    ("+env.policy_hidden=[8]", "model.policy_hidden"), ("+env.net_dtype=float32", "model.dtype")])
def test_a_moved_key_is_refused_with_its_new_name(override: str, new: str) -> None:
    with pytest.raises(ConfigError) as info:
        validate(compose_cfg(override))
    key = override[1:].split("=")[0]
    assert str(info.value).startswith(f"invalid config: {key} is no longer an env key")
    assert f"allowed: {new}=..." in str(info.value)


def test_the_cli_warns_when_the_family_does_not_fit(cli: dict[str, Any]) -> None:
    lines = cli["gym_box_id"].stderr.strip().splitlines()
    assert lines[0] == ("warning: Pendulum-v1 has a Box action space, but env.family=discrete "
                        "holds the discrete-action family's values; use env=gym_box "
                        "env.name=Pendulum-v1 (or env=pendulum, its own config)"), lines
    assert len([ln for ln in lines if ln.startswith("warning: ")]) == 1


def test_resuming_a_run_in_progress_without_a_checkpoint_says_so(cli: dict[str, Any]) -> None:
    line = _one_line(cli["busy"])
    busy = cli["base"] / "in_progress"
    assert line.startswith(f"error: resume='{busy}': {busy} is in use by a run in progress "
                           f"(pid {os.getpid()} on {socket.gethostname()}) that has written "
                           "no checkpoint yet; wait for it to finish"), line
    assert (busy / LOCK).exists()  # still the other run's


def test_sigterm_exits_143_and_does_not_say_ctrl_c(cli: dict[str, Any]) -> None:
    res = cli["sigterm"]
    assert res["rc"] == 143, res["err"]
    lines = res["err"].strip().splitlines()
    assert lines[0] == ("stopping after this iteration, writing a checkpoint (SIGTERM; a "
                        "second one stops at once)"), lines
    assert lines[1].startswith("interrupted: stopped by signal 15 after iteration ")
    assert len(lines) == 2 and "Ctrl-C" not in res["err"]
    assert (cli["base"] / "sigterm" / "checkpoint.pt").exists()


def test_a_second_sigterm_stops_at_once_with_143(cli: dict[str, Any]) -> None:
    res = cli["sigterm_twice"]
    assert res["rc"] == 143, res["err"]
    assert res["err"].strip().splitlines()[-1] == "stopped at once, no checkpoint written"
    assert "stopped at once, no checkpoint written" in res["log"]


def test_sigint_keeps_its_message_and_130(cli: dict[str, Any]) -> None:
    res = cli["sigint"]
    assert res["rc"] == 130, res["err"]
    assert res["err"].strip().splitlines()[0] == (
        "stopping after this iteration, writing a checkpoint (press Ctrl-C again to stop at "
        "once)")


@pytest.mark.parametrize("name", ["sigterm", "sigint"])
def test_an_interruption_is_written_to_train_log(cli: dict[str, Any], name: str) -> None:
    res = cli[name]
    number = 15 if name == "sigterm" else 2
    interrupted = [ln for ln in res["log"].splitlines() if "interrupted: " in ln]
    assert len(interrupted) == 1 and "[WARNING]" in interrupted[0], res["log"]
    assert f"interrupted: stopped by signal {number} after iteration " in interrupted[0]
    assert "resume with: python train.py resume=" in interrupted[0]
