"""The paper's figures: their captions here, their grids from ``configs/experiment/<fig>.yaml``.

A figure's experiment config is the one source of its grid: ``hydra.sweeper.params`` gives
the panels (``R``), the series (the one other swept key: ``algo``, or ``sigma`` for Fig. 4)
and the seeds, and the composed config gives the env (``Garnet G(n,A)``, Taxi), the model
and the family of the method (exact PG or model-free actor-critic). Only what the paper
writes is kept here: titles, legend labels and remarks on the seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = ROOT / "configs"
GROUPS = ("algo", "env", "model")  # config groups: a run records the choice as <group>.name
GARNET_VARIANTS = ("paper", "random")  # env.reward variants of every Garnet figure
EXACT = ("rpg", "srpg", "pg")  # the exact policy-gradient methods (deterministic given the MDP)

ALGO_LABELS = {"rpg": "robust PG (Alg. 1)", "pg": "vanilla PG",
               "robust_ac": "robust AC (Alg. 4)", "ac": "vanilla AC",
               "rarl": "RARL (Pinto et al. 2017)"}
POLICY_NAMES = {"mlp": "MLP", "direct": "direct", "softmax": "softmax"}


@dataclass(frozen=True)
class Caption:
    """What the paper writes about a figure; ``{env}`` and ``{policy}`` in the title are
    filled from its config."""

    title: str
    labels: dict[Any, str] = field(default_factory=dict)  # series value -> legend label
    seeds_note: str | None = None  # what the seeds vary (default: from the config)
    seeds_caption: str | None = None  # a caption remark on the seeds


CAPTIONS: dict[str, Caption] = {
    "fig1": Caption("Fig. 1: robust vs vanilla PG on {env}"),
    "fig2": Caption("Fig. 2: robust vs vanilla PG on {env}"),
    "fig3": Caption("Fig. 3: robust vs vanilla PG on {env}", seeds_note="seed",
                    seeds_caption="PG is deterministic on the one Taxi MDP"),
    "fig4": Caption("Fig. 4: smoothed robust PG (Alg. 2) on {env}",
                    labels={1: "σ = 1", 10: "σ = 10", 100: "σ = 100",
                            math.inf: "σ = ∞ (rpg)"}),
    "fig5": Caption("Fig. 5: robust vs vanilla actor-critic on {env}, {policy} policy"),
    "fig6": Caption("Fig. 6: robust actor-critic vs RARL on {env}"),
    "fig7": Caption("Fig. 7 (appendix): robust vs vanilla PG on {env}"),
    "fig8": Caption("Fig. 8 (appendix): robust vs vanilla PG on {env}"),
    "fig9": Caption("Fig. 9 (appendix): robust vs vanilla AC on {env}, {policy} policy"),
    "fig10": Caption("Fig. 10 (appendix): robust vs vanilla AC on {env}, {policy} policy"),
}


@dataclass
class FigureSpec:
    """What a figure shows: panels (one per value of ``panel_key``), curves (``series_key``)."""

    name: str  # fig1 ... the experiment config configs/experiment/<experiment>.yaml
    title: str
    panels: Sequence[float]  # the R values, one panel each
    series: dict[Any, str]  # series value -> legend label, in drawing order
    series_key: str = "algo.name"
    panel_key: str = "R"
    experiment: str | None = None  # defaults to name
    variants: Sequence[str | None] = (None,)  # env.reward variants (Garnet: paper, random)
    kind: str = "pg"  # pg | ac | taxi_pg | taxi_ac: the --quick budget of scripts/reproduce.py
    seeds_note: str = "training seeds"  # what the seeds vary (PG: the Garnet instance)
    seeds_caption: str = ""  # a caption remark on the seeds
    overrides: Sequence[str] = field(default_factory=tuple)  # extra CLI overrides
    xscale: str = "linear"  # linear | symlog (fast early transients, e.g. exact PG)
    seeds: Sequence[int] = (0,)  # the experiment config's seeds

    @property
    def config_name(self) -> str:
        return self.experiment or self.name


def sweep_params(cfg: Any) -> dict[str, list[Any]]:
    """``hydra.sweeper.params`` of a composed config, each value parsed by Hydra's override
    grammar (``0.1,0.15`` -> [0.1, 0.15], ``range(0,3)`` -> [0, 1, 2], ``inf`` -> inf)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    out: dict[str, list[Any]] = {}
    for key, value in (cfg.hydra.sweeper.params or {}).items():
        override = parser.parse_override(f"{key}={value}")
        out[str(key)] = (list(override.sweep_iterator()) if override.is_sweep_override()
                         else [override.value()])
    return out


def compose_experiment(name: str, config_dir: Path = CONFIG_DIR) -> Any:
    """``config.yaml`` with ``+experiment=<name>``, the Hydra node included (unresolved)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        return compose("config", overrides=[f"+experiment={name}"], return_hydra_config=True)


def _env_text(env: Any) -> str:
    if env.kind == "garnet":
        return f"Garnet G({env.n_states},{env.n_actions})"
    return str(env.name).split("-v")[0]


def figure_spec(name: str, caption: Caption, config_dir: Path = CONFIG_DIR) -> FigureSpec:
    """The figure ``name``: its caption, and its grid from ``configs/experiment/<name>.yaml``."""
    from omegaconf import OmegaConf

    cfg = compose_experiment(name, config_dir)
    params = sweep_params(cfg)
    if "R" not in params:
        raise ValueError(f"configs/experiment/{name}.yaml sweeps no R (the panels)")
    seeds = [int(s) for s in params.get("seed", [cfg.seed])]
    rest = [k for k in params if k not in ("R", "seed")]
    if len(rest) != 1:
        raise ValueError(f"configs/experiment/{name}.yaml must sweep R, seed and one series "
                         f"key; it sweeps {list(params)}")
    key = rest[0]
    algos = params[key] if key == "algo" else [cfg.algo.name]
    exact = all(a in EXACT for a in algos)
    garnet = cfg.env.kind == "garnet"
    env_seed = OmegaConf.to_container(cfg.env, resolve=False).get("seed")  # type: ignore[union-attr]
    instances = garnet and env_seed == "${seed}"  # each seed draws its own Garnet
    labels = caption.labels or ALGO_LABELS
    family = "pg" if exact else "ac"
    return FigureSpec(
        name=name,
        title=caption.title.format(env=_env_text(cfg.env),
                                   policy=POLICY_NAMES.get(cfg.model.policy, cfg.model.policy)),
        panels=[float(R) for R in params["R"]],
        series={v: labels.get(v, str(v)) for v in params[key]},
        series_key=f"{key}.name" if key in GROUPS else key,
        variants=GARNET_VARIANTS if garnet and "reward" in cfg.env else (None,),
        kind=family if garnet else f"{_env_text(cfg.env).lower()}_{family}",
        seeds_note=caption.seeds_note or ("Garnet instances" if instances and exact
                                          else "training seeds"),
        seeds_caption=caption.seeds_caption or (
            "env.seed = seed: PG is deterministic given the MDP" if instances and exact
            else ""),
        xscale="symlog" if exact else "linear",
        seeds=seeds,
    )


@cache
def load_figures(config_dir: Path = CONFIG_DIR) -> dict[str, FigureSpec]:
    """Every captioned figure, in the paper's order."""
    return {name: figure_spec(name, caption, config_dir) for name, caption in CAPTIONS.items()}
