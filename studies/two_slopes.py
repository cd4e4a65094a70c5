"""Study: McGeer 1989 figure 14 (§8.2): two running cycles on slopes 17 % apart, made nearly
alike by stance thrust l_θ and the leg-mass offset w; the data of the "Two slopes" section of
``notebooks/running_parameters.ipynb``.

The figure's parameters were printed on the lost figure.  Here: the Table 1 biped with the
offset w = −0.10 of figure 13's stored family (``studies/results/running_figures/fig13_w-0.10``,
``trace_family("l_theta", …)``, θ_CT = 0.45 pinned); along it the slope γ needed for the cycle
falls from +0.011 at l_θ = 0 to −0.168 where the flight phase vanishes (l_θ ≈ 0.19), so a
pair 0.17 apart fits: γ = +0.005 and γ = −0.165 (γ > 0 downhill, eq 13).  For each target the
l_θ is interpolated along the stored family and then solved for exactly by a secant
iteration on γ(l_θ), each step one batched ``running.find_cycle`` of both designs warm-started
from the stored take-off state (the slope is the cycle's solved parameter, eq 5).  With θ_CT
pinned the two cycles differ much in speed (V = 1.67 and 0.53): the speed follows l_θ
whatever w.  So a second pair solves for l_θ *and* θ_CT per slope (the paper's speed control,
§6) so that both run at one speed, ``SPEED`` = 0.9: a two-unknown Newton iteration on
(γ − target, V − SPEED), its Jacobian by finite differences (three batched ``find_cycle``
per step).  Each matched cycle's stride is then recorded with ``running.stride_trajectory``
for ``plot_cycle``.

Usage (from the repository root): ``python studies/two_slopes.py``; writes
``studies/results/two_slopes.json`` (the designs, their stride features and eigenvalues) and
``studies/results/two_slopes.npz`` (the two strides' time histories); exits 1 when a design
does not reach its slope (and the matched pair its speed) to 1e-9.  About a
minute of compilation on 2 cores.
"""
from __future__ import annotations

import datetime
import json
import pathlib
import sys
import time

import numpy as np

import jaxgait
from jaxgait import running
from jaxgait.gait import GaitFamily
from jaxgait.running import RunningParams

RESULTS = pathlib.Path(__file__).parent / "results"
FAMILY = RESULTS / "running_figures" / "fig13_w-0.10"
#: the offset of the stored l_θ family used, and the two target slopes (0.17 apart)
W = -0.10
TARGETS = (0.005, -0.165)
THETA_CT = 0.45
#: the common speed of the matched pair (between the pinned pair's 1.67 and 0.53)
SPEED = 0.9


def solve(l_theta: np.ndarray, guess: np.ndarray, theta_ct=THETA_CT):
    """The designs' cycles (one batched solve) at thrusts ``l_theta`` (and ``theta_ct``)."""
    params = RunningParams.create(w=np.full(len(l_theta), W), l_theta=np.asarray(l_theta))
    return running.find_cycle(params, theta_ct, guess=guess,
                              gamma_guess=np.zeros(len(l_theta))), params


def match_speed(l_theta, theta_ct, state, h=1e-5, steps=20):
    """(l_θ, θ_CT) per design with γ = target and V = ``SPEED``: Newton on both residuals,
    the 2 × 2 Jacobian by forward differences, steps capped at 0.02."""
    x = np.stack([l_theta, theta_ct], axis=1).astype(float)
    n = len(x)
    for _ in range(steps):
        xs = np.concatenate([x, x + [h, 0.0], x + [0.0, h]])
        sol, _ = solve(xs[:, 0], np.concatenate([state] * 3), xs[:, 1])
        g, v = np.asarray(sol.gamma), np.asarray(sol.stride.speed)
        r = np.stack([g[:n] - np.asarray(TARGETS), v[:n] - SPEED], axis=1)
        if not np.all(np.isfinite(r)) or np.all(np.abs(r) < 1e-10):
            break
        for k in range(n):
            jac = np.array([[g[n + k] - g[k], g[2 * n + k] - g[k]],
                            [v[n + k] - v[k], v[2 * n + k] - v[k]]]) / h
            dx = np.linalg.solve(jac, -r[k])
            x[k] += min(1.0, 0.02 / np.abs(dx).max()) * dx
        state = np.asarray(sol.state[:n])
    sol, _ = solve(x[:, 0], state, x[:, 1])
    return sol, x


def record(sol, k, l_theta, theta_ct):
    """One design's entry: parameters, stride features, eigenvalues."""
    st = sol.stride
    z = np.asarray(sol.modes.eigenvalues[k])
    gamma = float(np.asarray(sol.gamma)[k])
    return {"l_theta": float(l_theta), "theta_ct": float(theta_ct), "gamma": gamma,
            "status": jaxgait.status_words(sol.status)[k],
            "takeoff_state": np.asarray(sol.state[k]).tolist(),
            "speed": float(st.speed[k]), "tau0": float(st.tau0[k]),
            "tau_c": float(st.tau_c[k]), "tau_b": float(st.tau_b[k]),
            "impulse": float(st.impulse[k]),
            "eigenvalues_re": z.real.tolist(), "eigenvalues_im": z.imag.tolist(),
            "max_magnitude": float(np.asarray(sol.modes.max_magnitude[k])),
            "params": RunningParams.create(w=W, l_theta=float(l_theta), gamma=gamma).as_dict()}


def main() -> int:
    jaxgait.enable_compile_cache()
    jaxgait.enable_fast_compile()
    fam = GaitFamily.load(str(FAMILY))
    order = np.argsort(fam.gamma)  # γ falls monotonically with l_θ along this family
    gam, lth = np.asarray(fam.gamma)[order], np.asarray(fam.p)[order]
    l0 = np.interp(TARGETS, gam, lth)
    guess = np.stack([[np.interp(l, fam.p, np.asarray(fam.states)[:, j]) for j in range(5)]
                      for l in l0])
    t0 = time.perf_counter()
    history = []
    sol, params = solve(l0, guess)
    g0 = np.asarray(sol.gamma)
    history.append({"l_theta": l0.tolist(), "gamma": g0.tolist()})
    # secant on γ(l_θ) − target, the first slope from the family's neighbouring points
    slope = np.interp(l0, fam.p, np.gradient(fam.gamma, fam.p))
    l_prev, g_prev = l0, g0
    l_cur = l0 - (g0 - np.asarray(TARGETS)) / slope
    for _ in range(6):
        sol, params = solve(l_cur, np.asarray(sol.state))
        g = np.asarray(sol.gamma)
        history.append({"l_theta": l_cur.tolist(), "gamma": g.tolist()})
        if np.all(np.abs(g - np.asarray(TARGETS)) < 1e-10):
            break
        l_next = l_cur - (g - np.asarray(TARGETS)) * (l_cur - l_prev) / (g - g_prev)
        l_prev, g_prev, l_cur = l_cur, g, l_next
    pinned = [record(sol, k, l_cur[k], THETA_CT) for k in range(len(TARGETS))]
    msol, mx = match_speed(l_cur, np.full(len(TARGETS), THETA_CT), np.asarray(sol.state))
    solve_s = time.perf_counter() - t0
    designs = [record(msol, k, mx[k, 0], mx[k, 1]) for k in range(len(TARGETS))]
    out = {"figure": "14", "w": W, "targets": list(TARGETS), "speed": SPEED,
           "family": "running_figures/fig13_w-0.10", "secant": history,
           "pinned": {"theta_ct": THETA_CT, "designs": pinned},
           "solve_s": round(solve_s, 2),
           "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "jaxgait": jaxgait.__version__, "designs": designs}
    arrays = {}
    for k, d in enumerate(designs):
        p = RunningParams.create(**d["params"])
        traj = running.stride_trajectory(np.asarray(msol.state[k]), p)
        for key, v in vars(traj).items():
            if isinstance(v, np.ndarray):
                arrays[f"d{k}_{key}"] = v
            elif key != "params":
                d[f"traj_{key}"] = float(v)
    ok = all(d["status"] == "converged" and abs(d["gamma"] - t) < 1e-9
             for ds in (pinned, designs) for d, t in zip(ds, TARGETS))
    ok = ok and all(abs(d["speed"] - SPEED) < 1e-9 for d in designs)
    out["ok"] = ok
    np.savez(RESULTS / "two_slopes.npz", **arrays)
    (RESULTS / "two_slopes.json").write_text(json.dumps(out, indent=1, default=float))
    for d in pinned + designs:
        print(f"γ = {d['gamma']:+.6f}: l_θ = {d['l_theta']:.6f}, θ_CT = {d['theta_ct']:.4f}, "
              f"V = {d['speed']:.4f}, "
              f"τ₀ = {d['tau0']:.4f}, τ_c = {d['tau_c']:.4f}, τ_b = {d['tau_b']:.4f}, "
              f"max |z| = {d['max_magnitude']:.4f} ({d['status']})")
    print(f"solved in {solve_s:.1f} s (compilation included); ok = {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
