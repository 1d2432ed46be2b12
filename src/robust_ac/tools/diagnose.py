"""What the robust problem of a tabular env looks like: ``python -m robust_ac.tools.diagnose``.

Composes the project's Hydra config (``configs/``; the ``algo`` group is not needed and is
dropped unless an override names it), builds the tabular model and prints its size, the
robust optimum ``J*_R``, the nominal optimum ``J*_0``, the worst case at ``R`` of the
nominal-optimal policy (the price of non-robustness), the uniform policy's worst case, and
how far apart the robust and nominal optimal policies are, and ends with a one-sentence
verdict. Bad values are one line and exit status 2, as for ``train.py``.

    python -m robust_ac.tools.diagnose env=taxi R=0.1
    python -m robust_ac.tools.diagnose env=garnet env.n_states=20 R=0.2 gamma=0.95
"""

from __future__ import annotations

import sys

import hydra
import torch
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from robust_ac.config import ENV_SCHEMAS, ConfigError, check_positive, check_unit, fail
from robust_ac.evaluation.diagnosis import diagnose, format_report
from robust_ac.paths import CONFIG_DIR


def compose(overrides: list[str]) -> DictConfig:
    """The project's config with ``overrides``; the ``algo`` group is dropped unless named."""
    names_algo = any(o.lstrip("+~").split("=")[0].split(".")[0] == "algo" for o in overrides)
    extra = [] if names_algo else ["~algo"]
    with hydra.initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return hydra.compose("config", overrides=[*overrides, *extra])


def main(argv: list[str] | None = None) -> None:
    """Console entry point: Hydra-style ``key=value`` overrides; prints the report."""
    from robust_ac.envs import make

    overrides = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in overrides):
        print(f"usage: python -m robust_ac.tools.diagnose [key=value ...]\n\n{__doc__ or ''}")
        return
    flags = [a for a in overrides if a.startswith("-")]
    if flags:  # Hydra's override parser would fail on them with a lexer error
        print(f"robust-ac diagnose: unknown option {flags[0]}; usage: python -m "
              "robust_ac.tools.diagnose [key=value ...] (--help for more)", file=sys.stderr)
        sys.exit(2)
    try:
        cfg = compose(overrides)
        _check(cfg)
        torch.set_num_threads(int(cfg.threads))
        mdp = make(cfg.env, float(cfg.gamma), torch.Generator()).mdp
        if mdp is None:
            raise ConfigError(f"invalid config: env={cfg.env.name} has no tabular model; "
                              "allowed: garnet, npz, a toy-text env or a gymnasium env with "
                              "unwrapped.P")
        report = format_report(diagnose(mdp, float(cfg.R)), str(cfg.env.name))
    except (ValueError, HydraException, OmegaConfBaseException) as err:
        # one line and exit status 2, as train.py (robust_ac.tools.train)
        line = " ".join(str(err).split("Config search path")[0].split())
        if not line.startswith("invalid config:"):  # Hydra's own errors, as train.py says them
            line = f"invalid config: {line}"
        print(f"robust-ac diagnose: {line}", file=sys.stderr)
        sys.exit(2)
    print(report)


def _check(cfg: DictConfig) -> None:
    """The ranges train.py checks for what diagnose uses: ``R``, ``gamma``, ``threads`` and
    the env's own schema; raises ``ConfigError`` (one line naming the key)."""
    check_unit("R", cfg.R)
    check_unit("gamma", cfg.gamma)
    check_positive("threads", cfg.threads)
    kind = cfg.env.get("kind")
    if kind not in ENV_SCHEMAS:
        fail("env.kind", kind, " | ".join(ENV_SCHEMAS))
    env = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ENV_SCHEMAS[kind]),
                                              cfg.env))
    env.check()  # type: ignore[union-attr]


if __name__ == "__main__":
    main()
