"""Write tests/data/resolved_configs.json: the fully resolved config of every run that validates.

For every algorithm (``configs/algo/*.yaml``) on every env (``configs/env/*.yaml``), and for
every experiment (``configs/experiment/*.yaml``) with each algorithm its sweep names, this
composes the config as ``python train.py env=<e> algo=<a> --cfg job --resolve`` prints it
(Hydra's compose API, the ``hydra`` node left out), keeps the pairs that ``validate``
accepts, and stores each as ``dotted key -> value``. ``tests/test_resolved_configs.py``
compares today's configs with the stored ones, so a restructuring of the YAML files that
changes a value fails a test.

    python scripts/resolved_configs.py            # rewrite tests/data/resolved_configs.json
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SNAPSHOT = ROOT / "tests" / "data" / "resolved_configs.json"
# env files whose gymnasium id is required (``name: ???``): the id each case uses
NAMES = {"gym": "CartPole-v1", "gym_box": "Pendulum-v1"}


def names(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIGS / group).glob("*.yaml"))


def cases() -> dict[str, list[str]]:
    """``label -> overrides`` of every case: each (env, algo) pair, then each experiment
    with each algorithm of its sweep (``hydra.sweeper.params.algo``)."""
    out: dict[str, list[str]] = {}
    for env in names("env"):
        extra = [f"env.name={NAMES[env]}"] if env in NAMES else []
        for algo in names("algo"):
            out[f"env={env} algo={algo}"] = [f"env={env}", f"algo={algo}", *extra]
    for exp in names("experiment"):
        text = (CONFIGS / "experiment" / f"{exp}.yaml").read_text()
        sweep = re.search(r"^\s+algo:\s*([\w,]+)\s*$", text, flags=re.M)
        algos = sweep[1].split(",") if sweep else [None]
        for algo in algos:
            label = f"experiment={exp}" + (f" algo={algo}" if algo else "")
            out[label] = [f"+experiment={exp}", *([f"algo={algo}"] if algo else [])]
    return out


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}``; lists and empty mappings are values."""
    if isinstance(node, dict) and node:
        out: dict[str, Any] = {}
        for key, value in node.items():
            out.update(flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: node}


def resolved(labels: list[str] | None = None, check: bool = True) -> dict[str, dict[str, Any]]:
    """``label -> (dotted key -> value)``: the resolved config of each case (``labels``: only
    those), the cases ``validate`` refuses left out where ``check``."""
    import robust_ac.config  # noqa: F401  (registers the npz_gamma resolver)
    from robust_ac.build import validate
    from robust_ac.errors import ConfigError

    out: dict[str, dict[str, Any]] = {}
    every = cases()
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        for label in every if labels is None else labels:
            cfg = compose("config", overrides=every[label])
            if check:
                try:
                    validate(cfg)
                except ConfigError:
                    continue
            container = OmegaConf.to_container(cfg, resolve=True)
            assert isinstance(container, dict)
            out[label] = flatten(container)
    return out


def main() -> None:
    data = resolved()
    SNAPSHOT.parent.mkdir(parents=True, exist_ok=True)
    SNAPSHOT.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {SNAPSHOT}: {len(data)} configs of {len(cases())} cases")


if __name__ == "__main__":
    main()
