"""``python -m robust_ac.tools.diagnose``: the printed figures against independent numpy answers."""

from __future__ import annotations

import re

import numpy as np
import pytest

from robust_ac.envs import garnet, make_tabular
from robust_ac.evaluation.diagnosis import Diagnosis, verdict
from robust_ac.mdp import TabularMDP
from robust_ac.tools.diagnose import main

TOL = 1e-9


def _arrays(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]:
    P = mdp.P.numpy()
    return P, mdp.r.numpy(), mdp.gamma, mdp.rho.numpy(), bool((P.sum(-1) < 1 - 1e-12).any())


def _worst(V: np.ndarray, term: bool) -> float:
    return min(V.min(), 0.0) if term else float(V.min())


def _backup(mdp: TabularMDP, V: np.ndarray, R: float) -> np.ndarray:
    P, r, g, _, term = _arrays(mdp)
    return r + g * ((1 - R) * P @ V + R * _worst(V, term))


def _iterate(mdp: TabularMDP, R: float, select: str, allowed: np.ndarray | None = None,
             pi: np.ndarray | None = None) -> np.ndarray:
    """Fixed point of ``V = sel_a Q_R(V)`` (sel: max / min over ``allowed``, or ``Σ π``)."""
    V = np.zeros(mdp.n_states)
    for _ in range(100_000):
        Q = _backup(mdp, V, R)
        if select == "policy":
            V_new = (pi * Q).sum(-1)
        else:
            mask = np.ones_like(Q, bool) if allowed is None else allowed
            fill = -np.inf if select == "max" else np.inf
            Q = np.where(mask, Q, fill)
            V_new = Q.max(-1) if select == "max" else Q.min(-1)
        if np.abs(V_new - V).max() < 1e-13:
            return V_new
        V = V_new
    raise AssertionError("no convergence")


def _near_max(Q: np.ndarray) -> np.ndarray:
    best = Q.max(-1, keepdims=True)
    return Q >= best - TOL * (1 + np.abs(best))


def _expected(mdp: TabularMDP, R: float) -> dict[str, float | tuple[float, float]]:
    """Independent figures; the nominal-optimal policy's J_R as a [worst, best] tie range."""
    rho = _arrays(mdp)[3]
    V_R = _iterate(mdp, R, "max")
    V_0 = _iterate(mdp, 0.0, "max")
    Q_0, Q_R = _backup(mdp, V_0, 0.0), _backup(mdp, V_R, R)
    nominal_opt = _near_max(Q_0)
    lo = rho @ _iterate(mdp, R, "min", allowed=nominal_opt)  # worst tie choice under R
    hi = rho @ _iterate(mdp, R, "max", allowed=nominal_opt)  # best tie choice under R
    uniform = np.full(Q_0.shape, 1 / Q_0.shape[1])
    a0 = Q_0.argmax(-1)
    return {"J_R": rho @ V_R, "J_0": rho @ V_0, "J_nom_R": (lo, hi),
            "J_unif": rho @ _iterate(mdp, R, "policy", pi=uniform),
            "ties": float((nominal_opt.sum(-1) > 1).sum()),
            "strictly_worse": float((~_near_max(Q_R)[np.arange(len(a0)), a0]).sum()),
            "differ": float((Q_R.argmax(-1) != a0).sum())}


def _relative(out: str) -> float:
    m = re.search(r"\((-?[\d.e+-]+|inf) % of \|J\*_R\|\)", out)
    assert m, out
    return float(m.group(1))


def _parse(out: str) -> dict[str, float]:
    def num(label: str) -> float:
        m = re.search(re.escape(label) + r"\s+(-?[\d.]+(?:e[-+]?\d+)?)", out)
        assert m, (label, out)
        return float(m.group(1))

    return {"n": num("states"), "A": num("actions"), "J_R": num("robust optimum J*_R"),
            "J_0": num("nominal optimum J*_0 (R=0)"),
            "J_nom_R": num("nominal-optimal policy, worst-case J at R"),
            "price": num("price of non-robustness"),
            "rel": _relative(out),
            "J_unif": num("uniform policy, worst-case J at R"),
            "differ": num("optimal policies differ in"),
            "strictly_worse": num("nominal action strictly worse at R in"),
            "ties": num("states with tied nominal-optimal actions")}


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-8 * (1 + abs(b))


def _check(out: str, mdp: TabularMDP, R: float, exact_differ: bool) -> dict[str, float]:
    got, exp = _parse(out), _expected(mdp, R)
    assert (got["n"], got["A"]) == (mdp.n_states, mdp.n_actions)
    assert ("can terminate" in out) and (("yes" in out) == mdp.can_terminate)
    for key in ("J_R", "J_0", "J_unif"):
        assert _close(got[key], float(exp[key])), (key, got[key], exp[key])  # type: ignore[arg-type]
    lo, hi = exp["J_nom_R"]  # type: ignore[misc]
    assert lo - 1e-8 <= got["J_nom_R"] <= hi + 1e-8
    assert _close(got["price"], got["J_R"] - got["J_nom_R"])
    assert got["price"] >= -1e-9 and got["J_R"] <= got["J_0"] + 1e-9
    if got["J_R"] != 0:
        rel = got["price"] / abs(got["J_R"])
        assert abs(got["rel"] / 100 - rel) <= 1e-3 * abs(rel) + 1e-12
    assert got["ties"] == exp["ties"] and got["strictly_worse"] == exp["strictly_worse"]
    assert got["differ"] >= got["strictly_worse"]
    if exact_differ:
        assert got["differ"] == exp["differ"]
    return got


def test_garnet_paper_reward(capsys: pytest.CaptureFixture[str]) -> None:
    main(["env=garnet", "env.n_states=20", "R=0.2", "gamma=0.95"])
    out = capsys.readouterr().out
    got = _check(out, garnet(20, 6, seed=0, gamma=0.95), 0.2, exact_differ=True)
    # the paper's reward can be collected in every state: J* = 1/(1-γ) at every R
    assert _close(got["J_R"], 20.0) and _close(got["J_0"], 20.0) and got["price"] == 0.0


def test_garnet_random_reward_has_a_price(capsys: pytest.CaptureFixture[str]) -> None:
    main(["env=garnet", "env.n_states=20", "env.reward=random", "env.seed=1", "R=0.3",
          "gamma=0.95"])
    out = capsys.readouterr().out
    got = _check(out, garnet(20, 6, reward="random", seed=1, gamma=0.95), 0.3,
                 exact_differ=True)
    assert got["price"] > 0 and got["differ"] > 0
    last = out.strip().splitlines()[-1]
    assert last.startswith(f"verdict: robustness matters little here: the nominal optimum loses "
                           f"{got['price']:.4g} (")
    assert last.endswith("at discount gamma(1-R) = 0.665")  # no termination: docs/method.md §2


def test_taxi(capsys: pytest.CaptureFixture[str]) -> None:
    main(["env=taxi", "R=0.1"])
    out = capsys.readouterr().out
    got = _check(out, make_tabular("Taxi-v4", gamma=0.9), 0.1, exact_differ=False)
    assert got["n"] == 500 and "yes" in out
    # the robust and nominal policies differ only where actions tie (the price is 0)
    last = out.strip().splitlines()[-1]
    assert last == f"verdict: the optima coincide ({int(got['differ'])} states differ, all ties)"
    assert got["differ"] > 0 and got["strictly_worse"] == 0


@pytest.mark.parametrize(("argv", "start"), [
    (["R=1.0"], "invalid config: R=1.0; allowed: a number in [0, 1)"),
    (["R=abc"], "invalid config: R='abc'; allowed: a number in [0, 1)"),
    (["R=-0.1"], "invalid config: R=-0.1; allowed"),
    (["gamma=1.5"], "invalid config: gamma=1.5; allowed"),
    (["env=nosuch"], "invalid config: "),
    (["env=garnet", "env.n_states=0"], "invalid config: env.n_states=0; allowed"),
    (["env=cartpole"], "invalid config: env=CartPole-v1 has no tabular model"),
])
def test_bad_arguments_exit_2_with_one_line(argv: list[str], start: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"robust-ac diagnose: {start}"), err


# ------------------------------------------------------------------------------ the verdict
def _diagnosis(**changes: object) -> Diagnosis:
    base = {"n_states": 10, "n_actions": 3, "can_terminate": True, "gamma": 0.9, "R": 0.2,
            "J_robust": 2.0, "J_nominal": 2.5, "J_nominal_policy_at_R": 2.0,
            "J_uniform_at_R": 1.0, "differ_states": 0, "strictly_worse_states": 0,
            "nominal_tie_states": 0}
    return Diagnosis(**{**base, **changes})  # type: ignore[arg-type]


@pytest.mark.parametrize(("changes", "expected"), [
    ({}, "the optima coincide (the nominal-optimal policy is robust-optimal)"),
    ({"differ_states": 29, "nominal_tie_states": 29},
     "the optima coincide (29 states differ, all ties)"),
    ({"differ_states": 3, "strictly_worse_states": 2},
     "the optima coincide from rho (3 states differ; in 2 of them the nominal action is "
     "worse at R, but they do not change J)"),
    ({"J_nominal_policy_at_R": 1.5, "differ_states": 4, "strictly_worse_states": 4},
     "robustness matters here: the nominal optimum loses 0.5 (25% of |J*_R|) under the "
     "worst case; the robust optimum acts differently in 4 of 10 states"),
    ({"J_robust": -1.0, "J_nominal_policy_at_R": -3.0, "differ_states": 7},
     "robustness matters here: the nominal optimum loses 2 (200% of |J*_R|) under the "
     "worst case; the robust optimum acts differently in 7 of 10 states"),
    ({"J_nominal_policy_at_R": 1.999, "differ_states": 1},
     "robustness matters little here: the nominal optimum loses 0.001 (0.05% of |J*_R|)"),
    ({"J_robust": 0.0, "J_nominal_policy_at_R": -0.5, "differ_states": 1},
     "robustness matters here: the nominal optimum loses 0.5 (J*_R = 0)"),
    ({"can_terminate": False}, "the optima coincide (the nominal-optimal policy is "
     "robust-optimal). Without termination the robust optimum is the nominal optimum at "
     "discount gamma(1-R) = 0.72"),
])
def test_verdict_wording(changes: dict[str, object], expected: str) -> None:
    assert verdict(_diagnosis(**changes)).startswith(expected)


def test_the_report_ends_with_the_verdict(capsys: pytest.CaptureFixture[str]) -> None:
    main(["env=garnet", "env.reward=random", "env.seed=1", "env.terminal_prob=0.3", "R=0.2"])
    lines = capsys.readouterr().out.strip().splitlines()
    got = _parse("\n".join(lines))
    assert lines[-1].startswith("verdict: ")
    mdp = garnet(12, 6, reward="random", seed=1, terminal_prob=0.3)
    assert mdp.can_terminate and "Without termination" not in lines[-1]
    _check("\n".join(lines), mdp, 0.2, exact_differ=True)
    if got["price"] > 1e-9 * (1 + abs(got["J_R"])):
        assert "robustness matters" in lines[-1]
    else:
        assert "the optima coincide" in lines[-1]
