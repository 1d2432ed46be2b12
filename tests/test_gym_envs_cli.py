"""Any gymnasium env through the real train.py: the slow path trains, a non-restorable env,
model-based algorithms on a model-free env and a ``module:EnvId`` whose module cannot be
imported or does not register the id are one line, exit 2, no run dir; and a run dir named
after ``env.name=module:EnvId`` is a name every file system takes."""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from robust_ac.config import ConfigError
from robust_ac.envs import import_env_module
from robust_ac.paths import safe_name

REPO = Path(__file__).resolve().parents[1]
TINY = ["iterations=2", "log_every=2", "algo.critic_steps=2", "algo.td_batch=4",
        "algo.pairs=4", "eval.episodes=2", "eval.rollouts=2", "eval.starts=2",
        "eval.candidates=2", "eval.max_steps=20", "progress=false"]
CASES = {
    "slow_path": ["env=gym", "env.name=gymnasium.envs.classic_control:CartPole-v1",
                  "algo=robust_ac", *TINY],
    "not_restorable": ["env=gym", "env.name=Blackjack-v1", "algo=robust_ac", *TINY],
    "rpg_on_cartpole": ["env=cartpole", "algo=rpg", "progress=false"],
    "rarl_on_cartpole": ["env=cartpole", "algo=rarl", *TINY],
    "srac_on_acrobot": ["env=acrobot", "algo=srac", *TINY],
    "no_such_module": ["env=gym", "env.name=no_such_module_here:Env-v0", "algo=robust_ac",
                       *TINY],
    "id_not_registered": ["env=gym", "env.name=json:Env-v0", "algo=robust_ac", *TINY],
}


Result = tuple[Path, subprocess.CompletedProcess[str]]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Result]:
    base = tmp_path_factory.mktemp("gym_cli")

    def run(name: str) -> Result:
        run_dir = base / name
        proc = subprocess.run([sys.executable, str(REPO / "train.py"), *CASES[name],
                               f"hydra.run.dir={run_dir}"], cwd=base, capture_output=True,
                              text=True, timeout=600, check=False)
        return run_dir, proc

    with ThreadPoolExecutor(max_workers=len(CASES)) as pool:
        return dict(zip(CASES, pool.map(run, CASES), strict=True))


def test_any_gymnasium_id_trains_through_the_slow_path(runs) -> None:
    run_dir, proc = runs["slow_path"]
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env"] == "gymnasium.envs.classic_control:CartPole-v1"
    assert {"worst_case_J", "worst_case_J_ci", "nominal_return_mean"} <= set(summary)
    assert (run_dir / "policy.pt").exists()


@pytest.mark.parametrize(("name", "piece"), [
    ("not_restorable", "cannot be restored to a given state"),
    ("rpg_on_cartpole", "needs the tabular model"),
    ("rarl_on_cartpole", "needs a tabular env"),
    ("srac_on_acrobot", "needs a tabular env"),
    ("no_such_module", "env.name='no_such_module_here:Env-v0': no module named "
     "'no_such_module_here'; allowed: a module importable from the directory you run in (on "
     "PYTHONPATH, e.g. PYTHONPATH=$PWD, or pip-installed; docs/guides/custom_env.md)"),
    ("id_not_registered", "env.name='json:Env-v0': module 'json' imports but registers no "
     "gymnasium id 'Env-v0'"),
])
def test_refusals_are_one_line(runs, name: str, piece: str) -> None:
    run_dir, proc = runs[name]
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and piece in lines[0] and "Traceback" not in proc.stderr, lines
    assert not run_dir.exists()


@pytest.mark.parametrize(("source", "name", "piece"), [
    (None, "no_such_module_here:My-v0", "no module named 'no_such_module_here'; allowed: a "
     "module importable from the directory you run in (on PYTHONPATH"),
    (None, "os.no_such_sub:My-v0", "no module named 'os.no_such_sub'"),
    ("x = 1\n", "{mod}:My-v0", "module '{mod}' imports but registers no gymnasium id "
     "'My-v0'; allowed: an id the module registers with gymnasium.register(id='My-v0'"),
    ("import no_such_dependency_here\n", "{mod}:My-v0",
     "importing module '{mod}' failed (ModuleNotFoundError: No module named "
     "'no_such_dependency_here'); allowed: a module whose own imports are installed"),
    ("raise RuntimeError('boom\\nsecond line')\n", "{mod}:My-v0",
     "importing module '{mod}' failed (RuntimeError: boom second line)"),
], ids=["no_module", "no_submodule", "not_registered", "missing_dependency", "raises"])
def test_a_module_id_that_cannot_be_used_is_one_line_naming_the_module_or_the_id(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, source: str | None, name: str,
        piece: str) -> None:
    mod = f"user_env_{tmp_path.name}".replace("-", "_")
    if source is not None:
        (tmp_path / f"{mod}.py").write_text(source)
        monkeypatch.syspath_prepend(str(tmp_path))
    name, piece = name.format(mod=mod), piece.format(mod=mod)
    with pytest.raises(ConfigError) as info:
        import_env_module(name)
    message = str(info.value)
    assert message.startswith(f"invalid config: env.name={name!r}: "), message
    assert piece in message and "\n" not in message, message


def test_a_module_that_registers_the_id_passes(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import gymnasium as gym

    mod = f"user_env_{tmp_path.name}".replace("-", "_")
    (tmp_path / f"{mod}.py").write_text(
        "import gymnasium as gym\n"
        f"gym.register(id='{mod}-v0', entry_point='gymnasium.envs.classic_control:CartPoleEnv')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        import_env_module(f"{mod}:{mod}-v0")
        import_env_module("CartPole-v1")  # a plain id: nothing to import
    finally:
        gym.registry.pop(f"{mod}-v0", None)


@pytest.mark.parametrize(("name", "safe"), [
    ("robust_ac_garnet_R0.15_s0", "robust_ac_garnet_R0.15_s0"),  # already safe: unchanged
    ("a-b+c,d=e.f_G9", "a-b+c,d=e.f_G9"),
    ("mymod:Env-v0", "mymod_Env-v0"), ("ALE/Pong-v5", "ALE_Pong-v5"),
    ('a b\\c*d?e"f<g>h|i', "a_b_c_d_e_f_g_h_i"), ("0_rpg_R0.1_s0", "0_rpg_R0.1_s0")])
def test_safe_name_replaces_what_a_file_system_refuses(name: str, safe: str) -> None:
    assert safe_name(name) == safe


@pytest.mark.parametrize(("overrides", "name"), [
    (["env=gym", "env.name=mymod:Env-v0", "R=0.2"], "_robust_ppo_mymod_Env-v0_R0.2_s0_"),
    (["env=gym", "env.name=ALE/Pong-v5", "algo=ac", "R=0.05", "seed=3"],
     "_ac_ALE_Pong-v5_R0.05_s3_"),
    (["algo=rpg", "R=0.15"], "_rpg_garnet_R0.15_s0_"),  # an ordinary run: its old name
])
def test_the_run_dir_of_a_module_id_is_safe_on_every_file_system(
        overrides: list[str], name: str) -> None:
    """The run dir ``python train.py <overrides>`` plans (``robust_ac.tools.train.compose``,
    as the CLI composes it): ``:`` and ``/`` of ``env.name`` become ``_``, in one directory."""
    import re

    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from robust_ac.tools.train import compose

    cfg = compose(overrides)
    HydraConfig.instance().set_config(cfg)  # ${now:} reads Hydra's config
    run_dir = Path(str(OmegaConf.select(cfg, "hydra.run.dir")))
    assert run_dir.parent.parent == Path("outputs"), run_dir
    assert name in run_dir.name and re.fullmatch(r"[A-Za-z0-9._=,+-]+", run_dir.name), run_dir
    assert re.fullmatch(r"\d\d-\d\d-\d\d\.\d{6}" + re.escape(name) + "[0-9a-f]{4}",
                        run_dir.name), run_dir
