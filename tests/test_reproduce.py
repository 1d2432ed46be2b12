"""The reproduction pipeline: Alg. 5 estimates, collecting sweeps, figures, tables, failures."""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from robust_ac import TabularMDP
from robust_ac.figures import is_png
from robust_ac.mdp import robust_objective
from robust_ac.paper_eval import PolicyLog, estimate_runs, load_policies, paper_estimates
from robust_ac.paths import CONFIG_DIR
from robust_ac.report import select
from robust_ac.run_dir import failed_dirs, load_runs
from robust_ac.trainer import train

ROOT = Path(__file__).resolve().parents[1]


def _load_reproduce() -> ModuleType:
    """``scripts/reproduce.py`` as a module (it imports ``scripts/reproduction`` by path)."""
    if "reproduce" in sys.modules:
        return sys.modules["reproduce"]
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts/reproduce.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["reproduce"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


rep = _load_reproduce()
reproduction = rep.reproduction


# ---------------------------------------------------------------- Alg. 5 (paper_eval)

@pytest.mark.parametrize("terminate", [False, True])
def test_alg5_estimate_converges_to_the_exact_robust_J(make_mdp: Callable[..., TabularMDP],
                                                       make_policy: Callable[..., torch.Tensor],
                                                       terminate: bool, one_thread: None) -> None:
    mdp = make_mdp(n=3, A=2, seed=5, terminate=terminate)
    pi = make_policy(3, 2, seed=1)
    for R in (0.0, 0.3):
        exact = float(robust_objective(mdp, pi, R))
        est = paper_estimates(mdp, pi, R, samples=10_000, repeats=4, seed=0)
        assert est.shape == (4,)
        assert abs(float(est.mean()) - exact) < 0.03 * max(1.0, abs(exact)), (R, exact, est)


def test_alg5_is_batched_over_policies_and_seeded(make_mdp: Callable[..., TabularMDP],
                                                  make_policy: Callable[..., torch.Tensor]
                                                  ) -> None:
    mdp = make_mdp(n=5, A=3, seed=2)
    pols = torch.stack([make_policy(5, 3, seed=s) for s in range(3)])
    a = paper_estimates(mdp, pols, 0.2, samples=50, repeats=7, seed=3)
    b = paper_estimates(mdp, pols, 0.2, samples=50, repeats=7, seed=3, max_chains=7)
    assert a.shape == (3, 7) and torch.isfinite(a).all()
    assert torch.equal(a, paper_estimates(mdp, pols, 0.2, samples=50, repeats=7, seed=3))
    assert b.shape == (3, 7)  # chunked one policy at a time: same shape, finite
    assert torch.isfinite(b).all()
    with pytest.raises(ValueError, match="shape"):
        paper_estimates(mdp, torch.ones(2, 4, 3) / 3, 0.2)


def test_policy_log_saves_and_resumes(tmp_path: Path) -> None:
    log = PolicyLog(tmp_path)
    for t in (0, 10, 20):
        log.add(t, torch.full((2, 3), t, dtype=torch.float64))
    log.save()
    iters, pols = load_policies(tmp_path / "policies.npz")
    assert iters.tolist() == [0, 10, 20] and pols.shape == (3, 2, 3)
    resumed = PolicyLog(tmp_path, resume_from=10)
    assert resumed.iterations == [0, 10]


# ---------------------------------------------------------------- collecting and plotting

SPEC = reproduction.FigureSpec("tiny", "tiny G(4,2)", (0.1, 0.2), {"rpg": "robust PG", "pg": "PG"},
                  seeds_note="Garnet instances")


def _tiny_sweep(root: Path) -> Path:
    """A hand-made sweep: rpg/pg x R in {0.1, 0.2} x seeds {0, 1}, plus one failed job."""
    sweep = root / "sweep"
    for algo in ("rpg", "pg"):
        for R in (0.1, 0.2):
            for seed in (0, 1):
                with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
                    cfg = compose("config", overrides=[
                        f"algo={algo}", "env.n_states=4", "env.n_actions=2",
                        "env.reward=random", f"env.seed={seed}", f"seed={seed}", f"R={R}",
                        "iterations=20", "log_every=5", "save_policies=true",
                        "progress=false"])
                train(cfg, sweep / f"{algo}_R{R}_s{seed}")
    bad = sweep / "rpg_R0.9_s0"
    bad.mkdir()
    (bad / "error.txt").write_text("Traceback ...\nRuntimeError: boom\n")
    return sweep


def test_collect_plot_and_tabulate_a_tiny_sweep(tmp_path: Path) -> None:
    sweep = _tiny_sweep(tmp_path)
    runs = load_runs(sweep)
    assert len([r for r in runs if r.finished]) == 8
    assert failed_dirs(sweep) == [sweep / "rpg_R0.9_s0"]
    group = select(runs, R=0.1, algo__name="rpg")
    assert [r.get("seed") for r in group] == [0, 1]
    assert group[0].iterations.tolist() == [0, 5, 10, 15, 20]

    targets = reproduction.paper_targets(SPEC, runs)
    assert len(targets) == 4 and all(p.name.endswith("_s0") for p in targets)
    paper = estimate_runs(targets, samples=20, repeats=5)
    it, est = paper[targets[0]]
    assert it.tolist() == [0, 5, 10, 15, 20] and est.shape == (5, 5)
    assert (targets[0] / "paper_eval.npz").exists()  # cached

    png = reproduction.plot_figure(SPEC, runs, tmp_path / "fig" / "tiny.png", paper,
                                   variant="random", samples=20, repeats=5)
    assert is_png(png)
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100

    rows = reproduction.final_rows(SPEC, runs, paper)
    assert len(rows) == 4
    for row in rows:
        for key in ("J_median", "J_p5", "J_p95", "J_star_median", "score_median",
                    "paper_median"):
            assert math.isfinite(row[key]), (key, row)
        assert row["J_p5"] <= row["J_median"] <= row["J_p95"]
        assert row["J_median"] <= row["J_star_median"] + 1e-9
    table = reproduction.markdown_table(rows)
    assert table.count("\n") == 2 + 4 and "robust PG" in table


def test_reproduce_registry_and_docs_block(tmp_path: Path) -> None:
    figures = reproduction.load_figures()
    assert list(figures) == [f"fig{i}" for i in range(1, 11)]
    experiments = {p.stem for p in (ROOT / "configs" / "experiment").glob("fig*.yaml")}
    assert {s.config_name for s in figures.values()} == experiments  # every config captioned
    cmd = rep.sweep_command(figures["fig1"], "random", tmp_path, rep.Budget(2, 30), 2,
                            "joblib")
    assert "+experiment=fig1" in cmd and "seed=range(0,2)" in cmd
    assert "hydra/launcher=joblib" in cmd and "env.reward=random" in cmd
    assert rep.budget(figures["fig6"], quick=True) == rep.Budget(2, 4)
    assert rep.budget(figures["fig6"], quick=False) == rep.Budget(None, None)
    doc = tmp_path / "results.md"
    doc.write_text(f"# Results\nintro\n{rep.BEGIN}\nold\n{rep.END}\noutro\n")
    rep.update_docs("NEW TABLES", [], docs_dir=tmp_path)
    text = doc.read_text()
    assert "NEW TABLES" in text and "old" not in text
    assert text.startswith("# Results\nintro\n") and text.endswith("outro\n")


def test_figure_grids_come_from_the_experiment_configs() -> None:
    figures = reproduction.load_figures()
    fig1, fig3, fig4, fig6 = (figures[f] for f in ("fig1", "fig3", "fig4", "fig6"))
    assert list(fig1.panels) == [0.0, 0.1, 0.15, 0.25] and list(fig1.seeds) == list(range(10))
    assert list(fig1.series) == ["rpg", "pg"] and fig1.series_key == "algo.name"
    assert fig1.title == "Fig. 1: robust vs vanilla PG on Garnet G(12,6)"
    assert fig1.variants == ("paper", "random") and fig1.kind == "pg"
    assert fig1.seeds_note == "Garnet instances" and fig1.xscale == "symlog"
    assert fig3.variants == (None,) and list(fig3.seeds) == [0] and fig3.kind == "taxi_pg"
    assert fig4.series_key == "sigma" and list(fig4.series) == [1, 10, 100, math.inf]
    assert fig4.series[math.inf] == "σ = ∞ (rpg)"
    assert list(fig6.series) == ["robust_ac", "rarl"] and fig6.kind == "taxi_ac"
    assert fig6.seeds_note == "training seeds" and fig6.xscale == "linear"
    assert figures["fig10"].title.endswith("Garnet G(30,10), direct policy")


def test_a_changed_experiment_config_changes_the_figure(tmp_path: Path) -> None:
    """The grid is read, not repeated: edit fig1.yaml and the figure follows."""
    import shutil

    configs = tmp_path / "configs"
    shutil.copytree(ROOT / "configs", configs)
    fig1 = configs / "experiment" / "fig1.yaml"
    text = fig1.read_text().replace("R: 0.0,0.1,0.15,0.25", "R: 0.05,0.3")
    fig1.write_text(text.replace("seed: range(0,10)", "seed: range(0,3)")
                    .replace("n_states: 12", "n_states: 7"))
    spec = reproduction.figure_spec("fig1", reproduction.CAPTIONS["fig1"], configs)
    assert list(spec.panels) == [0.05, 0.3] and list(spec.seeds) == [0, 1, 2]
    assert spec.title == "Fig. 1: robust vs vanilla PG on Garnet G(7,6)"
    fig1.write_text(text.replace("algo: rpg,pg", "algo: rpg,pg\n      sigma: 1,10"))
    with pytest.raises(ValueError, match="one series"):
        reproduction.figure_spec("fig1", reproduction.CAPTIONS["fig1"], configs)


def test_reproduction_scripts_do_not_touch_sys_path() -> None:
    import ast

    paths = [ROOT / "scripts" / "reproduce.py", ROOT / "scripts" / "bench_taxi_vs_sb3.py",
             *(ROOT / "scripts" / "reproduction").glob("*.py")]
    for path in paths:
        tree = ast.parse(path.read_text())
        assert not [n for n in ast.walk(tree) if isinstance(n, ast.Attribute)
                    and n.attr == "path" and isinstance(n.value, ast.Name)
                    and n.value.id == "sys"], path


@pytest.mark.slow  # a sweep of four train.py jobs on joblib's worker processes
def test_a_failing_job_does_not_lose_the_sweep_with_joblib(tmp_path: Path) -> None:
    """The CartPole jobs fail as they build (algo=rpg needs a tabular model); the Garnet
    jobs of the same joblib sweep finish."""
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "-m", "algo=rpg", "iterations=5", "R=0.1",
         "env=garnet,cartpole", "seed=0,1", "progress=false",
         "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "2 job(s) failed" in proc.stderr
    runs = load_runs(sweep)
    finished = [r for r in runs if r.finished]
    assert sorted((r.get("R"), r.get("seed")) for r in finished) == [(0.1, 0), (0.1, 1)]
    assert len(failed_dirs(sweep)) == 2
    for path in failed_dirs(sweep):
        assert "algo=rpg on env=CartPole-v1" in (path / "error.txt").read_text()


# ---------------------------------------------------------------- the whole quick mode

@pytest.mark.slow
def test_quick_reproduction_end_to_end(tmp_path: Path) -> None:
    """``scripts/reproduce.py all --quick``: every figure, finite values, valid PNGs."""
    out = tmp_path / "quick"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce.py"), "all",
                           "--quick", "--out", str(out), "--no-docs"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = json.loads((out / "results.json").read_text())
    assert data["mode"] == "quick" and data["total_wall_s"] < 600
    names = {r["figure"] for r in data["results"]}
    assert names == {f"fig{i}" for i in range(1, 11)}
    for res in data["results"]:
        assert not res.get("skipped") and not res["failed"], res
        assert is_png(res["png"])
        assert res["rows"], res["figure"]
        for row in res["rows"]:
            assert np.isfinite([row["J_median"], row["J_p5"], row["J_p95"],
                                row["J_star_median"], row["score_median"]]).all()
    assert (out / "results.md").read_text().count("![fig") == len(data["results"])


# ---------------------------------------------------------------- the Taxi benchmark

def _load_bench() -> ModuleType:
    path = ROOT / "scripts" / "bench_taxi_vs_sb3.py"
    spec = importlib.util.spec_from_file_location("bench_taxi_vs_sb3", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_taxi_vs_sb3"] = module
    spec.loader.exec_module(module)
    return module


def test_taxi_benchmark_wires_our_run_by_build_and_reports_ratios(one_thread: None) -> None:
    bench = _load_bench()
    race, mdp = bench.run_ours("mlp_tabular", ["model=mlp_tabular"], R=0.1, target=2.0,
                               cap_s=1e-9, eval_every=1, seed=0)
    assert mdp.n_states == 500 and mdp.n_actions == 6 and race.steps == 1
    assert len(race.curve) == 2 and race.seconds_to_target is None  # 2.0: never reached
    assert "tabular critic" in race.name
    ppo, ours, slow = (bench.Race("ppo"), bench.Race("ours"), bench.Race("slow"))
    for r, wall in ((ppo, 10.0), (ours, 2.0)):
        r.train_seconds = r.cpu_seconds = wall
        r.record(0.95, 0.9)
    slow.record(0.5, 0.9)
    table = bench.report({"ppo": ppo, "ours": ours, "slow": slow}, 0.9)
    assert "| ours | 2.0 s | 2.0 | 0 | 0.9500 | 5.0x | 5.0x |" in table
    assert "not reached in 0.0 s" in table
    ppo.seconds_to_target = ppo.cpu_to_target = None  # PPO capped: a lower bound
    assert "> 5.0x (PPO capped)" in bench.report({"ppo": ppo, "ours": ours}, 0.9)
