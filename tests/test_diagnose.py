"""``python -m robust_ac.diagnose``: the printed figures against independent numpy answers."""

from __future__ import annotations

import re

import numpy as np
import pytest

from robust_ac.diagnose import main
from robust_ac.envs import garnet, make_tabular
from robust_ac.mdp import TabularMDP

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


def test_taxi(capsys: pytest.CaptureFixture[str]) -> None:
    main(["env=taxi", "R=0.1"])
    out = capsys.readouterr().out
    got = _check(out, make_tabular("Taxi-v4", gamma=0.9), 0.1, exact_differ=False)
    assert got["n"] == 500 and "yes" in out


@pytest.mark.parametrize("argv", [["R=1.0"], ["gamma=1.5"], ["env=nosuch"], ["R=abc"],
                                  ["env=garnet", "env.n_states=0"]])
def test_bad_arguments_exit_with_a_message(argv: list[str]) -> None:
    with pytest.raises(SystemExit, match="robust-ac diagnose"):
        main(argv)
