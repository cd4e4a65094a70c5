"""Table 5 of McGeer 1989 ("usual effects of parameter variations on the running cycle")
against exact cycles: the sign of ∂y/∂p for y = τ_b, τ_c, τ0, V, γ by central finite
differences, p ± δ.

Representative cycles (all variations of each are ONE batched ``find_cycle`` call of ≤ 32
parameter sets, the bucket test_approximations.py shares):

- ``B`` — a *dissipative* biped: Table 1 with stance damping ζ = 0.05 and K_hip = 0.3, at
  θ_CT = 0.45 (V = 2.92, γ = 0.069, landing impulse +0.015).  Every entry of the table,
  parenthesised ("applies only for cycles with dissipation") or not, applies to it; its
  positive impulse keeps all ± variations physical (on the conservative biped an increment of
  w, l_θ or T_T already needs the ground to pull), d_leg and d_hip can be varied about a
  positive value, and ln γ is defined.  All five columns are checked here.
- ``A`` — the Table 1 biped itself (conservative, γ = 0) at θ_CT = 0.45, the cycle of
  figures 2–3 and 20–23: the τ/V columns of every row that can be varied about it (not d_leg,
  d_hip), to show the signs do not hinge on damping; for w, l_θ, T_T one side of the
  difference has a slightly negative landing impulse (NEGATIVE_IMPULSE, numbers valid).  For
  the conservative rows γ must stay 0 (what the parentheses mean); ln γ is undefined, so the
  γ column is otherwise checked only by sign (l_θ, T_T).

Sign entries: ``sign(y(p + δ) − y(p − δ))`` must match, with ``|y(p+δ) − y(p−δ)| > 1e-8``
(Newton tolerance 1e-10).  Entries ``0`` ("weak") are tested on the normalised effect
``n_y = ∂ ln y/∂p`` (unit-free within a row): ``|n_y| ≤ 0.25 max_row |n|`` — at most a quarter of
the parameter's strongest relative effect on the cycle (the max runs over the five columns at
B, the four τ/V columns at A).  For the rows "with K_hip adjusted for constant ω_sc" (r_gyr,
c, m_T) the yardstick is, as in §12.2–12.4, the same parameter's effect at *constant K_hip*
(direct + scissor-mediated), ``n^K_y = n_y − (∂ ln y/∂K_hip)(dK_hip/dp)|_ω``, from the K_hip
row.  At A, rows whose every τ/V entry is 0 (T_T) have no yardstick without γ and are skipped
there.  ``±`` entries (w on γ) are not a definite sign and are skipped, as is the μ row
(the μ row is not checked: see the skip reason).  Disagreements are marked ``xfail(strict=True)``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import jaxgait  # noqa: F401
from jaxgait import Status
from jaxgait.running import RunningStatus
from jaxgait import running as R
from jaxgait.running import constant_scissor_k_hip

COLS = ("tau_b", "tau_c", "tau0", "speed", "gamma")
#: Table 5, columns τ_b, τ_c, τ0, V, γ ("( )": only for cycles with dissipation)
TABLE5 = {
    "theta_ct": ("+", "-", "0", "+", "(+)"),
    "R": ("-", "+", "0", "-", "(-)"),
    "r_gyr": ("0", "0", "0", "0", "0"),
    "c": ("0", "0", "0", "0", "(+)"),
    "w": ("-", "-", "-", "+", "±"),
    "m_T": ("0", "-", "-", "+", "(+)"),
    "K_leg": ("+", "-", "0", "+", "0"),
    "d_leg": ("+", "-", "0", "+", "+"),
    "K_hip": ("-", "-", "-", "+", "0"),
    "d_hip": ("0", "0", "0", "0", "+"),
    "l_theta": ("-", "+", "0", "-", "-"),
    "T_T": ("0", "0", "0", "0", "-"),
    "mu": ("0", "0", "0", "0", "0"),
}
SCISSOR_ROWS = ("r_gyr", "c", "m_T")
THETA = 0.45
D_LEG_B = 0.05 * math.sqrt(4 * 20.0)
BASE = {"A": {}, "B": {"d_leg": D_LEG_B, "K_hip": 0.3}}
GUESS = {"A": [THETA, 2.63587, 1.64802, -1.21773, 0.89712],
         "B": [THETA, 2.46554, 2.70410, -2.24600, 1.32514]}
#: row -> (centre at A, centre at B, δ); None: not varied about that cycle.  R is varied about
#: 0.1 (its lower bound is 0); d_hip about 2e-4 at B (the impulse of B reaches 0 near 1e-3, where
#: "the cycle vanishes", §7.3).
ROWS = {
    "theta_ct": (THETA, THETA, 0.01),
    "R": (0.1, 0.1, 0.01),
    "r_gyr": (1 / 3, 1 / 3, 0.01),
    "c": (0.7, 0.7, 0.01),
    "w": (0.0, 0.0, 0.005),
    "m_T": (0.8, 0.8, 0.01),
    "K_leg": (20.0, 20.0, 0.5),
    "d_leg": (None, D_LEG_B, 0.02),
    "K_hip": (0.2, 0.3, 0.01),
    "d_hip": (None, 2e-4, 1e-4),
    "l_theta": (0.0, 0.0, 0.005),
    "T_T": (0.0, 0.0, 0.002),
}
NONCONSERVATIVE = ("w", "l_theta", "T_T", "d_leg", "d_hip")
WEAK_FRACTION = 0.25

#: (cycle, row, column) -> reason: where the model disagrees with Table 5 (measured values)
DISAGREE = {
    ("B", "K_hip", "gamma"): "model disagrees with Table 5: on the damped cycle K_hip raises γ "
    "strongly, ∂lnγ/∂K_hip = +1.31, 0.76 of its largest effect (∂lnV/∂K_hip = +1.72); "
    "'0' needs ≤ 0.25 (γ follows the speed, which K_hip raises)",
    ("B", "d_hip", "tau_c"): "model disagrees with Table 5: hip damping is not weak on τ_c, "
    "∂lnτ_c/∂d_hip = −29.7 = 0.28 of ∂lnγ/∂d_hip = +106 (d_leg: 0.30, l_θ: 0.23)",
    ("B", "d_hip", "speed"): "model disagrees with Table 5: hip damping is not weak on V, "
    "∂lnV/∂d_hip = +38.2 = 0.36 of ∂lnγ/∂d_hip = +106 (d_leg: 0.34, l_θ: 0.31)",
}


def _variations(cycle):
    out = []
    for row, (ca, cb, d) in ROWS.items():
        centre = ca if cycle == "A" else cb
        if centre is None:
            continue
        for sgn in (+1, -1):
            kw = dict(BASE[cycle])
            th = THETA
            if row == "theta_ct":
                th = centre + sgn * d
            else:
                kw[row] = centre + sgn * d
                if row in SCISSOR_ROWS:
                    p0 = R.RunningParams.create(**BASE[cycle])
                    kw["K_hip"] = float(constant_scissor_k_hip(p0, **{row: kw[row]}))
            out.append((row, sgn, th, kw))
    return out


def _solve(cycle):
    var = _variations(cycle)
    base = R.default_params()
    keys = sorted({k for *_, kw in var for k in kw})
    kw = {k: np.array([v[3].get(k, float(getattr(base, k))) for v in var]) for k in keys}
    params = R.RunningParams.create(**kw)
    theta = np.array([v[2] for v in var])
    sol = R.find_cycle(params, theta, guess=np.tile(GUESS[cycle], (len(var), 1)),
                       chunk_size=2)  # the session's lane count: executables shared
    vals = {c: np.asarray(getattr(sol.stride, c)) for c in COLS[:4]}
    vals["gamma"] = np.asarray(sol.gamma)
    status = np.asarray(sol.status)
    k_hip = np.asarray(params.K_hip)
    res = {}
    for i in range(0, len(var), 2):
        row = var[i][0]
        d = ROWS[row][2]
        ok = (Status.OK, RunningStatus.NEGATIVE_IMPULSE) if (cycle == "A" and row in NONCONSERVATIVE) \
            else (Status.OK,)
        assert status[i] in ok and status[i + 1] in ok, (cycle, row, status[i], status[i + 1])
        diff = {c: vals[c][i] - vals[c][i + 1] for c in COLS}
        mid = {c: 0.5 * (vals[c][i] + vals[c][i + 1]) for c in COLS}
        res[row] = {"diff": diff, "mid": mid, "d": d,
                    "dK": (k_hip[i] - k_hip[i + 1]) / (2 * d),
                    "gammas": (vals["gamma"][i], vals["gamma"][i + 1])}
    return res


@pytest.fixture(scope="module")
def effects():
    return {c: _solve(c) for c in ("A", "B")}


def _cols(cycle):
    return COLS if cycle == "B" else COLS[:4]


def normalised(eff, cycle, row):
    """``{column: ∂ ln y/∂p}`` (columns of that cycle)."""
    e = eff[cycle][row]
    return {c: e["diff"][c] / (2 * e["d"]) / e["mid"][c] for c in _cols(cycle)}


def yardstick(eff, cycle, row):
    """Largest |n| of the row, or for constant-ω_sc rows of its constant-K_hip counterpart."""
    n = normalised(eff, cycle, row)
    if row in SCISSOR_ROWS:
        nk = normalised(eff, cycle, "K_hip")
        dk = eff[cycle][row]["dK"]
        return max(abs(n[c] - nk[c] * dk) for c in n)
    return max(abs(v) for v in n.values())


def _cases():
    for cycle in ("A", "B"):
        for row, entries in TABLE5.items():
            for col, entry in zip(COLS, entries):
                marks = []
                if (cycle, row, col) in DISAGREE:
                    marks = [pytest.mark.xfail(strict=True, reason=DISAGREE[(cycle, row, col)])]
                yield pytest.param(cycle, row, col, entry, marks=marks,
                                   id=f"{cycle}-{row}-{col}")


@pytest.mark.parametrize("cycle,row,col,entry", list(_cases()))
def test_table5_entry(effects, cycle, row, col, entry):
    if row == "mu":
        pytest.skip("μ row: no reference point — the paper does not state the μ at which Table 5 "
                    "differentiates, and for μ ≥ cot θ_CT the cycle is the zero-slip one (every "
                    "μ-derivative 0); the finite-friction cycles themselves are tested in "
                    "test_friction.py")
    if entry == "±":
        pytest.skip("± is not a definite sign")
    if cycle == "A":
        if ROWS[row][0] is None:
            pytest.skip("d_leg, d_hip cannot be varied about the conservative value 0")
        if col == "gamma":
            if row in NONCONSERVATIVE:
                if entry in ("0",):
                    pytest.skip("no ln γ at γ = 0")
            else:
                # conservative variations: γ stays 0 — no effect without dissipation
                assert max(abs(g) for g in effects["A"][row]["gammas"]) < 1e-8
                return
        elif (entry == "0" and row not in SCISSOR_ROWS
              and all(e == "0" for e in TABLE5[row][:4])):
            pytest.skip("every τ/V entry of this row is 0: no yardstick without γ")
    e = effects[cycle][row]
    if entry == "0":
        n = normalised(effects, cycle, row)[col]
        ref = yardstick(effects, cycle, row)
        assert abs(n) <= WEAK_FRACTION * ref, f"|∂ln y/∂p| = {abs(n):.3g}, yardstick {ref:.3g}"
        return
    sign = 1.0 if "+" in entry else -1.0
    diff = e["diff"][col]
    assert abs(diff) > 1e-8, diff
    assert np.sign(diff) == sign, f"∂{col}/∂{row} = {diff / (2 * e['d']):+.4g}"
