"""What the robust problem of a tabular env looks like: ``python -m robust_ac.diagnose``.

Composes the project's Hydra config (``configs/``; the ``algo`` group is not needed and is
dropped unless an override names it), builds the tabular model and prints its size, the
robust optimum ``J*_R``, the nominal optimum ``J*_0``, the worst case at ``R`` of the
nominal-optimal policy (the price of non-robustness), the uniform policy's worst case, and
how far apart the robust and nominal optimal policies are, and ends with a one-sentence
verdict. Bad values are one line and exit status 2, as for ``train.py``.

    python -m robust_ac.diagnose env=taxi R=0.1
    python -m robust_ac.diagnose env=garnet env.n_states=20 R=0.2 gamma=0.95
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import hydra
import torch
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from robust_ac.config import ENV_SCHEMAS, ConfigError, check_positive, check_unit, fail
from robust_ac.mdp import TabularMDP, robust_value, robust_value_iteration
from robust_ac.uncertainty import RContamination

_TIE_TOL = 1e-9


@dataclass(frozen=True)
class Diagnosis:
    """The figures ``main`` prints (``J`` values are ``ρ·V``)."""

    n_states: int
    n_actions: int
    can_terminate: bool
    gamma: float
    R: float
    J_robust: float  # J*_R: the robust optimum
    J_nominal: float  # J*_0: the nominal optimum (R = 0)
    J_nominal_policy_at_R: float  # worst-case J at R of the nominal-optimal policy
    J_uniform_at_R: float  # worst-case J at R of the uniform policy
    differ_states: int  # states where the two optimal (deterministic) policies differ
    strictly_worse_states: int  # ... where the nominal action is strictly worse at R
    nominal_tie_states: int  # states with several nominal-optimal actions

    @property
    def price(self) -> float:
        """Price of non-robustness ``J*_R − J_R(π*_0)`` (>= 0)."""
        return self.J_robust - self.J_nominal_policy_at_R

    @property
    def relative_price(self) -> float:
        """The price relative to ``|J*_R|`` (``inf`` when ``J*_R = 0`` and the price is not)."""
        if self.J_robust == 0.0:
            return 0.0 if self.price == 0.0 else float("inf")
        return self.price / abs(self.J_robust)


def _near_max(Q: torch.Tensor) -> torch.Tensor:
    """Boolean (n, A): the actions within round-off of each state's best."""
    best = Q.max(-1, keepdim=True).values
    return Q >= best - _TIE_TOL * (1.0 + best.abs())


def diagnose(mdp: TabularMDP, R: float) -> Diagnosis:
    """Compute the robust-vs-nominal figures of ``mdp`` at radius ``R`` (hard min)."""
    R = RContamination(R).R
    V_R, pi_R = robust_value_iteration(mdp, R)
    V_0, pi_0 = robust_value_iteration(mdp, 0.0)
    rho = mdp.rho
    uniform = torch.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions,
                         dtype=torch.float64)
    Q_R = mdp.r + mdp.gamma * RContamination(R).support(mdp.P, V_R, can_terminate=mdp.can_terminate)
    Q_0 = mdp.r + mdp.gamma * torch.einsum("sat,t->sa", mdp.P, V_0)
    a_R, a_0 = pi_R.argmax(-1), pi_0.argmax(-1)
    nominal_ok_at_R = _near_max(Q_R).gather(1, a_0[:, None]).squeeze(1)
    return Diagnosis(
        n_states=mdp.n_states, n_actions=mdp.n_actions, can_terminate=mdp.can_terminate,
        gamma=mdp.gamma, R=R,
        J_robust=float(rho @ V_R), J_nominal=float(rho @ V_0),
        J_nominal_policy_at_R=float(rho @ robust_value(mdp, pi_0, R)),
        J_uniform_at_R=float(rho @ robust_value(mdp, uniform, R)),
        differ_states=int((a_R != a_0).sum()),
        strictly_worse_states=int((~nominal_ok_at_R).sum()),
        nominal_tie_states=int((_near_max(Q_0).sum(-1) > 1).sum()),
    )


def format_report(d: Diagnosis, env_name: str) -> str:
    """The human-readable report ``main`` prints."""
    rel = f"{100 * d.relative_price:.4g} % of |J*_R|"
    rows = [
        ("states", f"{d.n_states}"),
        ("actions", f"{d.n_actions}"),
        ("can terminate", "yes" if d.can_terminate else "no"),
        ("robust optimum J*_R", f"{d.J_robust:.10g}"),
        ("nominal optimum J*_0 (R=0)", f"{d.J_nominal:.10g}"),
        ("nominal-optimal policy, worst-case J at R", f"{d.J_nominal_policy_at_R:.10g}"),
        ("price of non-robustness", f"{d.price:.10g}  ({rel})"),
        ("uniform policy, worst-case J at R", f"{d.J_uniform_at_R:.10g}"),
        ("optimal policies differ in", f"{d.differ_states} of {d.n_states} states"),
        ("  nominal action strictly worse at R in", f"{d.strictly_worse_states} states"),
        ("  states with tied nominal-optimal actions", f"{d.nominal_tie_states}"),
    ]
    width = max(len(k) for k, _ in rows)
    head = f"robust-ac diagnose: env={env_name}  gamma={d.gamma:g}  R={d.R:g}  (J = rho . V)"
    return "\n".join([head, *(f"  {k:<{width}}  {v}" for k, v in rows),
                      f"verdict: {verdict(d)}"])


def verdict(d: Diagnosis) -> str:
    """One sentence for a newcomer: do the robust and the nominal optimum differ at ``R``?

    "Coincide" means a price within round-off (``1e-9 (1 + |J*_R|)``); a price under 1 % of
    ``|J*_R|`` "matters little". Without termination the robust optimum is the nominal one
    at discount ``γ(1-R)`` (docs/method.md §2), which the sentence then says.
    """
    if d.price <= 1e-9 * (1.0 + abs(d.J_robust)):
        if d.differ_states == 0:
            text = "the optima coincide (the nominal-optimal policy is robust-optimal)"
        elif d.strictly_worse_states == 0:
            text = f"the optima coincide ({d.differ_states} states differ, all ties)"
        else:
            text = (f"the optima coincide from rho ({d.differ_states} states differ; in "
                    f"{d.strictly_worse_states} of them the nominal action is worse at R, "
                    "but they do not change J)")
    else:
        share = ("J*_R = 0" if math.isinf(d.relative_price)
                 else f"{100 * d.relative_price:.3g}% of |J*_R|")
        lead = ("robustness matters here" if d.relative_price >= 0.01
                else "robustness matters little here")
        text = (f"{lead}: the nominal optimum loses {d.price:.4g} ({share}) under the worst "
                f"case; the robust optimum acts differently in {d.differ_states} of "
                f"{d.n_states} states")
    if not d.can_terminate:
        text += (f". Without termination the robust optimum is the nominal optimum at "
                 f"discount gamma(1-R) = {d.gamma * (1 - d.R):.4g}")
    return text


def compose(overrides: list[str]) -> DictConfig:
    """The project's config with ``overrides``; the ``algo`` group is dropped unless named."""
    from robust_ac.paths import CONFIG_DIR

    names_algo = any(o.lstrip("+~").split("=")[0].split(".")[0] == "algo" for o in overrides)
    extra = [] if names_algo else ["~algo"]
    with hydra.initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return hydra.compose("config", overrides=[*overrides, *extra])


def main(argv: list[str] | None = None) -> None:
    """Console entry point: Hydra-style ``key=value`` overrides; prints the report."""
    from robust_ac.envs import make

    overrides = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in overrides):
        print(f"usage: python -m robust_ac.diagnose [key=value ...]\n\n{__doc__ or ''}")
        return
    flags = [a for a in overrides if a.startswith("-")]
    if flags:  # Hydra's override parser would fail on them with a lexer error
        print(f"robust-ac diagnose: unknown option {flags[0]}; usage: python -m "
              "robust_ac.diagnose [key=value ...] (--help for more)", file=sys.stderr)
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
        # one line and exit status 2, as train.py (robust_ac.cli)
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
