"""``python -m robust_ac.tools.plot``: learning curves of run dirs, one per method with seed bands.

The fixture trains two methods (robust_ac, ac) x two seeds of a tiny Garnet run once; the
expected bands are computed here straight from their ``metrics.csv`` files.
"""

from __future__ import annotations

import csv
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_dir

from robust_ac.figures import is_png
from robust_ac.paths import CONFIG_DIR
from robust_ac.tools.plot import main, plot
from robust_ac.trainer import train

J = "robust/worst_case_J"
TINY = ["env=garnet", "R=0.15", "iterations=4", "log_every=2", "progress=false"]
METHODS = {"robust_ac": "robust_ac train_R=0.15", "ac": "ac train_R=0"}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``<sweep>/<algo>/s<seed>``: robust_ac and ac, seeds 0 and 1 (nested one level deeper
    than a Hydra sweep, to exercise the recursive search)."""
    root = tmp_path_factory.mktemp("sweep")
    for algo in METHODS:
        for seed in (0, 1):
            with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
                cfg = compose("config", overrides=[*TINY, f"algo={algo}", f"seed={seed}"])
            train(cfg, root / algo / f"s{seed}")
    return root


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def metrics(run: Path) -> dict[int, dict[str, str]]:
    return {int(r["iteration"]): r for r in read_csv(run / "metrics.csv")}


def copy_run(src: Path, dst: Path, **config: object) -> Path:
    """A copy of run ``src`` with top-level or dotted config keys changed."""
    shutil.copytree(src, dst)
    cfg = yaml.safe_load((dst / "config.yaml").read_text())
    for key, value in config.items():
        node = cfg
        *parents, last = key.split("__")
        for part in parents:
            node = node[part]
        node[last] = value
    (dst / "config.yaml").write_text(yaml.safe_dump(cfg))
    return dst


def test_groups_by_method_with_the_seed_band_computed_by_hand(
        sweep: Path, tmp_path: Path) -> None:
    out, csv_path, panels = plot([sweep], out=tmp_path / "fig" / "curves.png")
    assert csv_path == tmp_path / "fig" / "curves.csv"
    assert is_png(out) and out.stat().st_size > 1000
    assert len(panels) == 1 and panels[0].env == "garnet" and panels[0].R == 0.15
    rows = read_csv(csv_path)
    assert list(rows[0]) == ["env", "R", "y", "method", "x", "median", "low", "high", "n_seeds"]
    assert {r["method"] for r in rows} == set(METHODS.values())
    assert {r["y"] for r in rows} == {J} and {r["env"] for r in rows} == {"garnet"}
    for algo, label in METHODS.items():
        seeds = [metrics(sweep / algo / f"s{s}") for s in (0, 1)]
        mine = [r for r in rows if r["method"] == label]
        assert [float(r["x"]) for r in mine] == [0.0, 2.0, 4.0]
        for r in mine:
            a, b = (float(m[int(float(r["x"]))][J]) for m in seeds)
            assert float(r["median"]) == pytest.approx((a + b) / 2, rel=1e-12)
            assert float(r["low"]) == min(a, b) and float(r["high"]) == max(a, b)
            assert r["n_seeds"] == "2"
    # the two methods' curves differ after the first update (same initial policy per seed)
    final = {r["method"]: float(r["median"]) for r in rows if r["x"] == "4.0"}
    assert final[METHODS["ac"]] != final[METHODS["robust_ac"]]


def test_iqr_band_any_column_and_a_single_seed(sweep: Path, tmp_path: Path) -> None:
    col = "losses/entropy"  # logged from iteration 2 on (empty at iteration 0)
    _, csv_path, _ = plot([sweep], [col], out=tmp_path / "c.png", band="iqr")
    rows = read_csv(csv_path)
    mine = [r for r in rows if r["method"] == METHODS["ac"]]
    assert [float(r["x"]) for r in mine] == [2.0, 4.0]
    assert {r["R"] for r in rows} == {""}  # not a robust/ column: no split by R
    for r in mine:
        a, b = sorted(float(metrics(sweep / "ac" / f"s{s}")[int(float(r["x"]))][col])
                      for s in (0, 1))
        assert float(r["low"]) == pytest.approx(a + 0.25 * (b - a), rel=1e-12)
        assert float(r["high"]) == pytest.approx(a + 0.75 * (b - a), rel=1e-12)
    # one run dir given directly: its line alone, n_seeds 1, low = median = high
    _, csv_path, _ = plot([sweep / "ac" / "s1"], out=tmp_path / "one.png")
    rows = read_csv(csv_path)
    m = metrics(sweep / "ac" / "s1")
    assert all(r["n_seeds"] == "1" and r["low"] == r["median"] == r["high"] for r in rows)
    assert [float(r["median"]) for r in rows] == [float(m[i][J]) for i in (0, 2, 4)]


def test_envs_and_radii_go_to_separate_panels(sweep: Path, tmp_path: Path) -> None:
    extra = tmp_path / "extra"
    copy_run(sweep / "ac" / "s0", extra / "other_env", env__name="garnet_b")
    copy_run(sweep / "ac" / "s1", extra / "other_R", R=0.1)
    _, csv_path, panels = plot([sweep, extra], out=tmp_path / "p.png")
    keys = [(p.env, p.R) for p in panels]
    assert keys == [("garnet", 0.1), ("garnet", 0.15), ("garnet_b", 0.15)]
    rows = read_csv(csv_path)
    assert {r["n_seeds"] for r in rows if r["env"] == "garnet_b" or r["R"] == "0.1"} == {"1"}
    # a column that does not depend on R: one panel per env
    _, _, panels = plot([sweep, extra], ["losses/entropy"], out=tmp_path / "q.png")
    assert [(p.env, p.R) for p in panels] == [("garnet", None), ("garnet_b", None)]
    assert sum(len(g) for g, _ in panels[0].curves.values()) == 5


def test_x_wall_is_summed_from_iterations_per_s_and_env_steps_falls_back(
        sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, csv_path, panels = plot([sweep], out=tmp_path / "w.png", x="wall")
    assert panels[0].x == "wall"
    rows = [r for r in read_csv(csv_path) if r["method"] == METHODS["robust_ac"]]
    walls = []
    for s in (0, 1):
        m = metrics(sweep / "robust_ac" / f"s{s}")
        walls.append([0.0, 2 / float(m[2]["charts/iterations_per_s"]),
                      2 / float(m[2]["charts/iterations_per_s"])
                      + 2 / float(m[4]["charts/iterations_per_s"])])
    expected = np.median(np.array(walls), axis=0)
    assert [float(r["x"]) for r in rows] == pytest.approx(list(expected), rel=1e-9)
    capsys.readouterr()
    assert main([str(sweep), "--x", "env_steps", "--out", str(tmp_path / "e.png")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no cumulative env-step column" in err
    assert "x = iteration" in err
    assert [r["x"] for r in read_csv(tmp_path / "e.csv")][:3] == ["0.0", "2.0", "4.0"]


def test_default_y_is_the_greedy_return_where_logged(tmp_path: Path, sweep: Path) -> None:
    """A Monte-Carlo run's main score is eval/greedy_return_mean (empty between evaluations)."""
    run = copy_run(sweep / "ac" / "s0", tmp_path / "mc", env__name="MC-v0")
    with (run / "metrics.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", J, "eval/greedy_return_mean", "charts/iterations_per_s"])
        w.writerows([[0, 1.0, 10.0, ""], [2, 1.5, "", 4.0], [4, 2.0, 30.0, 2.0]])
    _, csv_path, panels = plot([run], out=tmp_path / "mc.png", x="wall")
    assert panels[0].y == "eval/greedy_return_mean" and panels[0].R is None
    rows = read_csv(csv_path)
    assert [(float(r["x"]), float(r["median"])) for r in rows] == [(0.0, 10.0), (1.5, 30.0)]


def test_errors_are_one_line_and_exit_2(sweep: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    def err_of(*argv: str) -> str:
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            raise SystemExit(main(list(argv)))
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        return err

    (tmp_path / "empty" / "sub").mkdir(parents=True)
    assert "no run directories" in err_of(str(tmp_path / "empty"))
    assert "is not a directory" in err_of(str(tmp_path / "nowhere"))
    err = err_of(str(sweep), "--y", "robust/nope", "--out", str(tmp_path / "x.png"))
    assert "unknown column 'robust/nope'" in err and J in err and "losses/entropy" in err
    assert "invalid choice" in err_of(str(sweep), "--x", "steps")
    assert ".png" in err_of(str(sweep), "--out", str(tmp_path / "x.csv"))
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.csv").exists()


def test_a_failed_run_is_left_out_with_a_note(sweep: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    bad = copy_run(sweep / "ac" / "s0", tmp_path / "runs" / "bad", seed=7)
    (bad / "error.txt").write_text("Traceback ...\nFloatingPointError: nan\n")
    copy_run(sweep / "ac" / "s1", tmp_path / "runs" / "good")
    capsys.readouterr()
    assert main([str(tmp_path / "runs"), "--out", str(tmp_path / "f.png")]) == 0
    out, err = capsys.readouterr()
    assert "1 failed run(s)" in err and "1 seed(s)" in out
    assert {r["n_seeds"] for r in read_csv(tmp_path / "f.csv")} == {"1"}


def test_the_module_runs_as_a_command(sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "cmd.png"
    proc = subprocess.run([sys.executable, "-m", "robust_ac.tools.plot", str(sweep), "--y", J,
                           "robust/nominal_J", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert is_png(out) and out.stat().st_size > 1000
    assert f"wrote {out} and {out.with_suffix('.csv')}" in proc.stdout
    rows = read_csv(out.with_suffix(".csv"))
    assert {r["y"] for r in rows} == {J, "robust/nominal_J"}
    assert all(math.isfinite(float(r["median"])) for r in rows)
    proc = subprocess.run([sys.executable, "-m", "robust_ac.tools.plot", str(tmp_path / "none")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1


def test_the_console_script_is_declared() -> None:
    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert 'robust-ac-plot = "robust_ac.tools.plot:main"' in text


def write_perturb(run: Path, param: str, rows: list[tuple[float, float, float]]) -> None:
    """``perturb_<param>.csv`` as robust_ac.tools.perturb writes it: (value, mean, factor) rows."""
    with (run / f"perturb_{param}.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["value", "mean", "std", "episodes", "factor"])
        w.writerows([[repr(v), repr(m), "1.0", 3, repr(k)] for v, m, k in rows])


def test_perturbation_curves_grouped_by_method(sweep: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "runs"
    means = {("robust_ac", 0): [20.0, 30.0], ("robust_ac", 1): [24.0, 10.0],
             ("ac", 0): [5.0, 7.0], ("ac", 1): [9.0, 8.0]}
    for (algo, seed), (m1, m2) in means.items():
        run = copy_run(sweep / algo / f"s{seed}", root / f"{algo}_{seed}", env__name="Toy-v0")
        write_perturb(run, "length", [(0.25, m1, 0.5), (0.1 + 0.2 + 0.2, m2, 1.0)])
    write_perturb(root / "ac_0", "gravity", [(9.8, 1.0, 1.0)])  # one seed only
    _, csv_path, panels = plot([root], out=tmp_path / "pt.png", perturb=[])
    assert [(p.env, p.param) for p in panels] == [("Toy-v0", "gravity"), ("Toy-v0", "length")]
    rows = [r for r in read_csv(csv_path) if r["y"] == "perturb_length"]
    for algo, label in METHODS.items():
        mine = [r for r in rows if r["method"] == label]
        assert [float(r["x"]) for r in mine] == [0.25, 0.5]  # 0.1+0.2+0.2 matches 0.5
        for k, r in enumerate(mine):
            a, b = means[algo, 0][k], means[algo, 1][k]
            assert (float(r["median"]), float(r["low"]), float(r["high"])) == (
                (a + b) / 2, min(a, b), max(a, b))
            assert r["n_seeds"] == "2"
    _, csv_path, panels = plot([root], out=tmp_path / "pf.png", perturb=["length"], x="factor")
    assert [p.param for p in panels] == ["length"]
    assert sorted({float(r["x"]) for r in read_csv(csv_path)}) == [0.5, 1.0]
    capsys.readouterr()
    assert main([str(root), "--perturb", "mass", "--out", str(tmp_path / "m.png")]) == 2
    assert "perturb_mass.csv" in capsys.readouterr().err
    assert main([str(root), "--perturb", "--x", "wall"]) == 2
    assert main([str(root), "--perturb", "--y", J]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "with --perturb" in err


def test_a_2d_grid_from_perturb_is_a_heat_map(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """A tiny CartPole run, perturbed over a 2-D grid by robust_ac.tools.perturb itself: its
    ``perturb_<a>_<b>.csv`` (``greedy_mean``, no ``mean``) is drawn as a heat map titled with
    the method, R and the uncertainty set; the nominal point is marked where it is on the
    grid, and said to lie outside where it is not; the CSVs of 1-D and 2-D grids plot
    together."""
    from robust_ac.curves import GridPanel
    from robust_ac.tools.perturb import Options
    from robust_ac.tools.perturb import run as perturb

    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[
            "env=cartpole", "algo=robust_ac", "iterations=1", "algo.critic_steps=2",
            "algo.td_batch=8", "algo.pairs=8", "progress=false", "eval.episodes=2",
            "eval.rollouts=2", "eval.starts=2", "eval.candidates=2", "eval.max_steps=20"])
    inside, outside = tmp_path / "inside", tmp_path / "outside"
    train(cfg, inside)
    shutil.copytree(inside, outside)
    for run, length in ((inside, [0.25, 0.5, 1.0]), (outside, [1.0, 2.0])):
        axes = {"length": length, "masspole": [0.05, 0.1]}
        perturb(Options(runs=[run], param="length", values=length, episodes=2, max_steps=20,
                        worst_case=False, axes=axes, progress=False))
        assert is_png(run / "perturb_length_masspole.png")
    perturb(Options(runs=[inside], param="length", values=[0.5, 1.0], episodes=2,
                    max_steps=20, worst_case=False, progress=False))  # a 1-D CSV beside
    capsys.readouterr()
    for run, where in ((inside, "nominal (length 0.5, masspole 0.1): x"),
                       (outside, "nominal (length 0.5, masspole 0.1) lies outside the grid")):
        out = tmp_path / f"{run.name}.png"
        assert main([str(run), "--perturb", "--out", str(out)]) == 0
        printed = capsys.readouterr().out
        assert where in printed and is_png(out)
        _, _, panels = plot([run], out=out, perturb=[])
        grid = [p for p in panels if isinstance(p, GridPanel)]
        assert len(grid) == 1 and grid[0].inside is (run is inside)
        assert grid[0].title.startswith(f"CartPole-v1: robust_ac train_R={cfg.algo.train_R:g}, "
                                        f"R = {cfg.R:g} (R-contamination)")
        assert where in grid[0].title
        rows = read_csv(out.with_name(f"{out.stem}_grid.csv"))
        assert len(rows) == grid[0].median.size and {r["a"] for r in rows} == {"length"}
    assert len(panels) == 1  # outside: the grid alone
    _, _, both = plot([inside], out=tmp_path / "both.png", perturb=[])
    assert sorted(type(p).__name__ for p in both) == ["GridPanel", "Panel"]
