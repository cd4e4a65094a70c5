"""Identify McGeer's figure-2 runner from its published gradient matrices (issue 17).

Two studies on one :class:`jaxgait.design.IdentificationProblem` (so the second-order
evaluator — quantities and their exact Jacobian through the cycle, ``vmap`` over the starts —
is compiled once, ~8 min on the 2-core machine, and serves both):

(a) ``table1``: the known-answer check.  Targets: the Table 1 biped's own ∇S and ∇_c S at
    θ_CT = 0.45, rounded to two decimals (σ = 0.005); starts: the Table 1 design perturbed by
    up to ±``--perturb`` of each value (θ_CT, w by absolute amounts).  Success: every start
    returns to R=0, r_gyr=1/3, c=0.7, w=0, K_leg=20, K_hip=0.2, m_T=0.8, θ_CT=0.45.
(b) ``figure2``: eq 24 (∇S, 5 × 5) and eq 25 (∇_c S, columns l_θ, T_T) as printed, σ half a
    unit of the last printed digit; τ0 = 2.52/2 ± 0.0025 (§3: two strides take 2.52); the
    scissor period 2π/ω_sc (eq 64) = 2.57 ± 0.005; γ = 0 ± 0.001 (conservative, the caption
    of figure 2: the paper prints no digits, 0.001 is our choice).  Starts: a Latin hypercube
    of the physical box with K_hip then set by eq 64 to give the scissor period 2.57 (so each
    start already meets one printed number; 0.005 < K_hip < 1.5 kept); ``figure2_human``:
    the same from a human-like box (:data:`HUMAN_BOX`); ``figure2_no_6.0``: the same targets
    without eq 25's ∂θ_F/∂T_T = 6.0 (every fit puts it near 0.60), from the best designs of
    the two.  For each study: the legs' moments (:func:`leg_moments`: the only way the mass
    distribution enters the motion) and a check along their family (:func:`same_moments`).
(c) the exact Jacobian against central differences of re-solved cycles at the Table 1 design.

The conservative design: R, r_gyr, c, w, K_leg, K_hip, m_T and θ_CT free; d_leg = d_hip = 0,
T_T = l_θ = 0; γ solved.  Usage::

    python studies/identify_figure2.py [--starts 8] [--iterations 60] [--perturb 0.15]
        [--only table1|figure2] [--start-box physical|human|both] [--max-minutes 4]

(the saved results: ``--starts 8 --iterations 60 --max-minutes 4 --start-box both``)

Writes ``studies/results/identify_<study>.npz`` / ``.json``
(:class:`jaxgait.design.IdentificationResult`, after every iteration) and
``studies/results/identify_figure2_summary.json`` (timings, minima, Table 2 comparison).
The persistent compilation cache is on (:func:`jaxgait.enable_compile_cache`, as for every
other run; ``JAXGAIT_NO_COMPILE_CACHE=1`` measures a cold compile): the second-order evaluator
reloads correctly (``benchmarks/upstream/jax-persistent-cache-orc-recursion.md``).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("JAX_ENABLE_X64", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxgait import design, enable_compile_cache, gait, running, status_word  # noqa: E402

RESULTS = pathlib.Path(__file__).parent / "results"

#: McGeer 1989 eq 24 (∇S of the figure-2 cycle) and eq 25 (∇_c S), as printed
EQ24 = [["-1.36", "0.002", "0.01", "0.013", "0.59"],
        ["-1.26", "1.39", "0.52", "0.70", "0.91"],
        ["-1.73", "0.47", "0.26", "0.27", "1.46"],
        ["-6.34", "-3.37", "-2.92", "-1.49", "-0.06"],
        ["0.51", "-0.67", "0.70", "-0.38", "-0.30"]]
EQ25 = [["1.88", "0.12"], ["1.16", "6.0"], ["-0.41", "0.85"], ["6.27", "-0.22"],
        ["3.60", "0.32"]]
#: Table 2: eigenvalues (magnitude, ±phase) and eigenvector components (magnitude, phase) of
#: the speed, swing and totter modes (θ_C, θ_F, Ω_C, Ω_F, l̇_C)
TABLE2 = {
    "speed": dict(mag=1.0, phase=0.0, vec_mag=[0.13, 0.08, 0.42, 0.72, 0.53],
                  vec_phase=[0.0, np.pi, 0.0, np.pi, 0.0]),
    "swing": dict(mag=0.22, phase=1.62, vec_mag=[0.03, 0.44, 0.07, 0.89, 0.08],
                  vec_phase=[0.0, 1.85, -2.47, -1.44, 0.41]),
    "totter": dict(mag=1.65, phase=2.42, vec_mag=[0.08, 0.23, 0.13, 0.95, 0.14],
                   vec_phase=[0.0, -2.06, -1.07, 0.55, 1.59]),
}
TABLE1 = dict(R=0.0, r_gyr=1 / 3, c=0.7, w=0.0, K_leg=20.0, K_hip=0.2, m_T=0.8, theta_ct=0.45)
BOX = {"R": (0.0, 0.5), "r_gyr": (0.05, 0.6), "c": (0.0, 1.0), "w": (-0.2, 0.2),
       "K_leg": (5.0, 60.0), "K_hip": (0.005, 1.5), "m_T": (0.0, 0.95),
       "theta_ct": (0.2, 0.8)}
SCISSOR_PERIOD = 2.57
#: where the figure-2 starts are drawn (``--start-box human``): a box about a human runner
#: (legs ~30 % of the mass, mass centre a little below mid-leg, leg stiffness 8–30 mg/l0),
#: inside the physical box; K_hip then from eq 64
HUMAN_BOX = {"R": (0.0, 0.2), "r_gyr": (0.2, 0.4), "c": (0.5, 0.8), "w": (-0.05, 0.05),
             "K_leg": (8.0, 30.0), "K_hip": (0.01, 0.5), "m_T": (0.6, 0.85),
             "theta_ct": (0.3, 0.5)}


def scissor_period(f):
    return 2 * np.pi / running.scissor_frequency(f.params)


def build_problem():
    model = running.running_model()
    base = running.RunningParams.create()
    space = design.DesignSpace(model, base, BOX)
    quantities = [design.stride_jacobian(model), design.control_jacobian(model),
                  design.output("tau0", lambda f: f.sol.stride.tau0),
                  design.output("scissor_period", scissor_period),
                  design.output("gamma", lambda f: f.sol.solved),
                  design.output("speed", lambda f: f.sol.stride.speed),
                  design.output("tau_c", lambda f: f.sol.stride.tau_c),
                  design.output("tau_b", lambda f: f.sol.stride.tau_b),
                  design.output("impulse", lambda f: f.sol.stride.impulse)]
    return design.IdentificationProblem(space, quantities)


def k_hip_for_period(theta, names, period):
    """Eq 64 solved for K_hip (scissor period ``period``) at each design of ``theta``."""
    j = {n: i for i, n in enumerate(names)}
    m_leg = 0.5 * (1 - theta[:, j["m_T"]])
    r2 = theta[:, j["r_gyr"]] ** 2 + (1 - theta[:, j["c"]]) ** 2 + theta[:, j["w"]] ** 2
    omega = 2 * np.pi / period
    return 0.5 * omega**2 * m_leg * r2


def table1_targets(problem, n_lanes):
    """Table 1's own ∇S and ∇_c S at θ_CT = 0.45 (R = 1e-9: the box is open at R = 0),
    rounded to two decimals (σ = 0.005).  Evaluated by the problem's own compiled evaluator
    (all lanes at the Table 1 design; this first call is the one that compiles)."""
    names = problem.space.names
    true = np.array([[1e-9 if n == "R" else TABLE1[n] for n in names]] * n_lanes)
    u = problem.space.unconstrained(true)
    g, s = problem.default_guesses(u)
    t0 = time.perf_counter()
    ev = problem.evaluate(u, g, s)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    problem.evaluate(u, ev["state"], ev["solved"])
    eval_s = time.perf_counter() - t0
    assert ev["status"][0] == 0, status_word(int(ev["status"][0]))
    q = ev["q"][0]
    gs = q[problem.slices["grad_S"]].reshape(5, 5)
    gc = q[problem.slices["grad_c_S"]].reshape(5, 2)
    fmt = np.vectorize(lambda a: f"{a:.2f}")
    targets = {"grad_S": design.printed(fmt(gs).tolist()),
               "grad_c_S": design.printed(fmt(gc).tolist())}
    return targets, dict(grad_S=gs.tolist(), grad_c_S=gc.tolist(), state=ev["state"][0].tolist(),
                         gamma=float(ev["solved"][0]), compile_s=compile_s,
                         evaluation_s=eval_s, quantities=dict(zip(problem.labels, q.tolist())))


def gradient_check(problem, n_lanes, h=1e-5):
    """The exact Jacobian dq/du at the Table 1 design against central differences of
    re-solved cycles' quantities (lanes u0 ± h e_j, the same compiled evaluator, warm-started
    from the cycle at u0): the largest |CD − exact| per quantity group, relative to
    max(1, |exact|)."""
    names = problem.space.names
    d = len(names)
    u0 = problem.space.unconstrained(np.array([[1e-9 if n == "R" else TABLE1[n]
                                                for n in names]]))[0]
    g, s = problem.default_guesses(np.repeat(u0[None], n_lanes, 0))
    ev0 = problem.evaluate(np.repeat(u0[None], n_lanes, 0), g, s)
    pert = np.concatenate([u0 + h * np.eye(d), u0 - h * np.eye(d)])
    q = []
    for k in range(0, 2 * d, n_lanes):
        chunk = pert[k:k + n_lanes]
        pad = n_lanes - chunk.shape[0]
        chunk = np.concatenate([chunk, np.repeat(u0[None], pad, 0)]) if pad else chunk
        ev = problem.evaluate(chunk, ev0["state"], ev0["solved"])
        assert np.all(ev["status"] == 0), ev["status"]
        q.append(ev["q"][:n_lanes - pad])
    q = np.concatenate(q)
    cd = (q[:d] - q[d:]).T / (2 * h)
    exact = ev0["dq_du"][0]
    err = np.abs(cd - exact) / np.maximum(1.0, np.abs(exact))
    out = {name: float(np.max(err[sl])) for name, sl in problem.slices.items()}
    out["h"] = h
    return out


def leg_moments(theta, names):
    """The mass distribution enters the runner's equations of motion only through the legs'
    first and second moments about the hip (kinetic energy ``½|v_H|² + m_leg v_H·(Ω × r_HC)
    + ½ m_leg(|r_HC|² + r_gyr²)Ω²`` per leg, total mass 1, all mass above the springs, feet
    massless): ``A = m_leg (1 − c)``, ``B = m_leg w``, ``I = m_leg((1 − c)² + w² + r_gyr²)``.
    Four parameters (m_T, c, w, r_gyr) → three numbers: one direction is not identifiable."""
    j = {n: i for i, n in enumerate(names)}
    t = np.atleast_2d(theta)
    m_leg = 0.5 * (1 - t[:, j["m_T"]])
    a = 1 - t[:, j["c"]]
    w = t[:, j["w"]]
    return dict(A=m_leg * a, B=m_leg * w, I=m_leg * (a**2 + w**2 + t[:, j["r_gyr"]] ** 2))


def same_moments(theta, names, m_T_new):
    """Designs with the legs' moments (A, B, I) of ``theta`` but hip mass ``m_T_new``."""
    j = {n: i for i, n in enumerate(names)}
    mom = leg_moments(theta, names)
    out = np.repeat(np.atleast_2d(theta), len(m_T_new), 0).copy()
    m_leg = 0.5 * (1 - np.asarray(m_T_new))
    a = mom["A"] / m_leg
    w = mom["B"] / m_leg
    out[:, j["m_T"]] = m_T_new
    out[:, j["c"]] = 1 - a
    out[:, j["w"]] = w
    out[:, j["r_gyr"]] = np.sqrt(mom["I"] / m_leg - a**2 - w**2)
    return out


def null_family_check(problem, res, n_lanes):
    """Evaluate the best design's quantities along its family of equal leg moments (m_T
    varied, c, w, r_gyr adjusted): the largest change of any fitted quantity, in units of
    its σ, and of any quantity at all."""
    names = problem.space.names
    b = res.best()
    th = res.theta[b]
    j = names.index("m_T")
    lo = max(problem.space.bounds["m_T"][0] + 0.01, th[j] - 0.1)
    hi = min(problem.space.bounds["m_T"][1] - 0.01, th[j] + 0.1)
    fam = same_moments(th, names, np.linspace(lo, hi, n_lanes))
    inside = np.all([(fam[:, k] > problem.space.bounds[n][0])
                     & (fam[:, k] < problem.space.bounds[n][1]) for k, n in enumerate(names)],
                    axis=0) & np.all(np.isfinite(fam), axis=1)
    fam = np.where(inside[:, None], fam, th[None])
    u = problem.space.unconstrained(fam)
    ev = problem.evaluate(u, np.repeat(res.state[b][None], n_lanes, 0),
                          np.repeat(res.solved[b], n_lanes))
    ok = inside & (ev["status"] == 0)
    dq = np.abs(ev["q"][ok] - res.q[b][None])
    fitted = np.isfinite(res.tol)
    return dict(m_T=fam[ok, j].tolist(), c=fam[ok, names.index("c")].tolist(),
                r_gyr=fam[ok, names.index("r_gyr")].tolist(),
                max_dq_over_sigma=float(np.max(dq[:, fitted] / res.tol[fitted])) if ok.any()
                else None,
                max_abs_dq=float(np.max(dq)) if ok.any() else None)


def figure2_targets():
    return {"grad_S": design.printed(EQ24), "grad_c_S": design.printed(EQ25),
            "tau0": design.Target(2.52 / 2, 0.0025),
            "scissor_period": design.printed("2.57"),
            "gamma": design.Target(0.0, 1e-3)}


def eigen_table(model, jac, dS):
    """Eigenvalues and Table-2-normalised eigenvectors by mode name (speed, swing, totter),
    one representative per complex pair (positive phase)."""
    m = gait.modes(model, jax.numpy.asarray(jac), jax.numpy.asarray(dS))
    z = np.asarray(m.eigenvalues)
    v = np.asarray(m.eigenvectors)
    lab = np.asarray(m.labels)
    out = {}
    for k, name in enumerate(model.mode_names[:3]):
        idx = np.flatnonzero(lab == k)
        if idx.size == 0:
            continue
        i = idx[np.argmax(np.angle(z[idx]))]
        out[name] = dict(mag=float(abs(z[i])), phase=float(np.angle(z[i])),
                         vec_mag=np.abs(v[:, i]).tolist(), vec_phase=np.angle(v[:, i]).tolist())
    return out


def run_study(name, problem, targets, starts, iterations, max_seconds):
    path = str(RESULTS / f"identify_{name}")
    t0 = time.perf_counter()
    res = design.identify(problem, targets, starts=starts, iterations=iterations,
                          history=path, max_seconds=max_seconds)
    res.meta["wall_s"] = time.perf_counter() - t0
    res.meta["study"] = name
    res.save(path)
    return res, path


def report(name, res, model):
    print(f"\n== {name}: {res.theta.shape[0]} starts, {res.meta['iterations_done']} iterations, "
          f"{res.meta['wall_s']:.0f} s (first evaluation, compilation included: "
          f"{res.meta['first_evaluation_s']:.0f} s)")
    head = " ".join(f"{n:>8}" for n in res.names)
    print(f"{'start':>5} {head} {'cost':>10} {'max|r|':>8}  status")
    mar = res.max_abs_residual()
    for i in range(res.theta.shape[0]):
        vals = " ".join(f"{v:8.4f}" for v in res.theta[i])
        word = status_word(int(res.status[i])) if res.status[i] >= 0 else "no start cycle"
        print(f"{i:>5} {vals} {res.cost[i]:10.4g} {mar[i]:8.3g}  {word}")
    minima = res.minima(rtol=1e-2)
    print(f"distinct minima (1 % of the box): {len(minima)}")
    for mi in minima:
        print(f"  starts {mi['starts']}: cost {mi['cost']:.4g}, max|r| "
              f"{mi['max_abs_residual']:.3g}, design "
              + ", ".join(f"{k}={v:.4f}±{mi['std_error'][k]:.2g}" for k, v in mi["theta"].items()))
    b = res.best()
    mom = leg_moments(res.theta, res.names)
    print("legs' moments about the hip (A = m_leg(1−c), B = m_leg w, I = m_leg((1−c)²+w²+r²)):")
    for mi in minima:
        i = mi["index"]
        print(f"  start {i}: A = {mom['A'][i]:.5f}, B = {mom['B'][i]:.2e}, I = {mom['I'][i]:.5f}")
    sv, vt = res.directions(b)
    print("singular values of ∂r/∂θ at the best start:", np.array2string(sv, precision=3))
    print("least determined direction:", dict(zip(res.names, np.round(vt[-1], 4))))
    print(f"best start {b}: residual per fitted entry (r = (value − target)/σ)")
    for lab, y, s, q, r in res.table(b):
        if np.isfinite(s):
            print(f"  {lab:>28} target {y:8.3f} ±{s:<7.4g} value {q:9.4f}  r {r:+8.2f}")
        else:
            print(f"  {lab:>28} (not fitted)            value {q:9.4f}")
    eig = eigen_table(model, res.jacobian[b], res.dS_dsolved[b])
    print("eigen-analysis of the best start beside Table 2 (magnitude, phase):")
    comp = {}
    for mode, pub in TABLE2.items():
        ours = eig.get(mode)
        comp[mode] = dict(table2=pub, identified=ours)
        if ours is None:
            print(f"  {mode}: not found")
            continue
        print(f"  {mode:>6} eigenvalue: Table 2 {pub['mag']:.2f} ±{pub['phase']:.2f}   "
              f"identified {ours['mag']:.3f} ±{abs(ours['phase']):.3f}")
        for k, sn in enumerate(model.state_names):
            print(f"         {sn:>8}: Table 2 {pub['vec_mag'][k]:.2f} ∠{pub['vec_phase'][k]:+.2f}"
                  f"   identified {ours['vec_mag'][k]:.3f} ∠{ours['vec_phase'][k]:+.3f}")
    return dict(minima=minima, best=b, eigen=comp, singular_values=sv.tolist(),
                least_determined=dict(zip(res.names, vt[-1].tolist())),
                moments={k: v.tolist() for k, v in mom.items()},
                first_evaluation_s=res.meta["first_evaluation_s"], wall_s=res.meta["wall_s"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--iterations", type=int, default=25)
    ap.add_argument("--perturb", type=float, default=0.15)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=["table1", "figure2"], default=None)
    ap.add_argument("--start-box", choices=["physical", "human", "both"], default="both",
                    help="where the figure-2 starts are drawn (K_hip then set by eq 64)")
    ap.add_argument("--max-minutes", type=float, default=40.0,
                    help="wall-time budget per study's iterations (compilation excluded)")
    a = ap.parse_args(argv)
    enable_compile_cache()  # before anything is compiled
    RESULTS.mkdir(exist_ok=True)
    t_all = time.perf_counter()
    problem = build_problem()
    model = problem.model
    names = problem.space.names
    summary = dict(box=BOX, starts=a.starts, iterations=a.iterations, studies={},
                   start_box=a.start_box)
    if a.only == "figure2" and (RESULTS / "identify_figure2_summary.json").exists():
        # keep the other study's entries of an earlier run
        old = json.loads((RESULTS / "identify_figure2_summary.json").read_text())
        summary["studies"].update(old.get("studies", {}))
        summary.setdefault("earlier_run", {k: v for k, v in old.items() if k != "studies"})
    rng = np.random.default_rng(a.seed)
    targets1, info1 = table1_targets(problem, a.starts)
    summary["table1_cycle"] = info1
    print(f"compiled evaluator ({a.starts} lanes): first call {info1['compile_s']:.0f} s, "
          f"then {info1['evaluation_s']:.1f} s per evaluation")
    _write(summary)
    t0 = time.perf_counter()
    try:
        summary["gradient_check"] = gradient_check(problem, a.starts)
    except Exception as e:
        import traceback
        traceback.print_exc()
        summary["gradient_check"] = dict(error=repr(e))
    summary["gradient_check"]["seconds"] = time.perf_counter() - t0
    print("exact Jacobian vs central differences of re-solved cycles (max |CD − exact| / "
          "max(1, |exact|) per quantity):", summary["gradient_check"])
    _write(summary)
    max_s = 60 * a.max_minutes
    if a.only in (None, "table1"):
        true = np.array([TABLE1[n] for n in names])
        lo = np.array([BOX[n][0] for n in names])
        hi = np.array([BOX[n][1] for n in names])
        frac = rng.uniform(-a.perturb, a.perturb, size=(a.starts, len(names)))
        absolute = np.isin(names, ["R", "w"])  # zero in Table 1: perturb by box fractions
        starts = np.where(absolute, true + frac * 0.5 * (hi - lo), true * (1 + frac))
        starts = np.clip(starts, lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo))
        res, path = run_study("table1", problem, targets1, starts, a.iterations, max_s)
        try:
            rep = report("table1 (known answer)", res, model)
            err = {n: float(np.max(np.abs(res.theta[res.status == 0, j] - TABLE1[n])))
                   for j, n in enumerate(names)}
            print("largest |θ − Table 1| over the starts with a cycle:", err)
            rep["max_error_vs_table1"] = err
            tm = leg_moments(true[None], names)
            mom = leg_moments(res.theta[res.status == 0], names)
            rep["max_error_moments_vs_table1"] = {k: float(np.max(np.abs(mom[k] - tm[k][0])))
                                                 for k in mom}
            print("largest |moment − Table 1's| (A, B, I):", rep["max_error_moments_vs_table1"],
                  "Table 1:", {k: float(v[0]) for k, v in tm.items()})
            rep["null_family"] = null_family_check(problem, res, a.starts)
            print("along the best design's family of equal leg moments:", rep["null_family"])
        except Exception as e:  # keep the run going: the result itself is saved
            import traceback
            traceback.print_exc()
            rep = dict(error=repr(e))
        summary["studies"]["table1"] = rep
        _write(summary)
    boxes = {"physical": [("figure2", None)], "human": [("figure2_human", HUMAN_BOX)],
             "both": [("figure2", None), ("figure2_human", HUMAN_BOX)]}[a.start_box]
    done = []
    for tag, box in boxes if a.only in (None, "figure2") else []:
        space = problem.space
        if box is not None:
            starts = design.DesignSpace(model, space.base, box).sample(a.starts, a.seed + 2)
        else:
            starts = space.sample(a.starts, a.seed + 1, margin=0.05)
        j = names.index("K_hip")
        starts[:, j] = np.clip(k_hip_for_period(starts, names, SCISSOR_PERIOD), 0.006, 1.49)
        res, path = run_study(tag, problem, figure2_targets(), starts, a.iterations, max_s)
        done.append(res)
        try:
            rep = report(f"{tag} (eqs 24-25, τ0, scissor period)", res, model)
            rep["null_family"] = null_family_check(problem, res, a.starts)
            print("along the best design's family of equal leg moments:", rep["null_family"])
        except Exception as e:  # keep the run going: the result itself is saved
            import traceback
            traceback.print_exc()
            rep = dict(error=repr(e))
        summary["studies"][tag] = rep
        _write(summary)
    if a.only in (None, "figure2") and done:
        # eq 25's ∂θ_F/∂T_T is printed 6.0; every fit above puts it near 0.60 (a slipped
        # decimal point?): the same targets without that one entry (reported, not fitted),
        # from the best designs found so far
        tag = "figure2_no_6.0"
        pool = np.concatenate([r.theta[r.status == 0] for r in done])
        cost = np.concatenate([r.cost[r.status == 0] for r in done])
        order = np.argsort(cost)
        starts = pool[np.resize(order, a.starts)]
        lo = np.array([BOX[n][0] for n in names])
        hi = np.array([BOX[n][1] for n in names])
        starts = np.clip(starts, lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))
        targets = figure2_targets()
        tol = targets["grad_c_S"].tol.copy()
        tol[1, 1] = np.inf
        targets["grad_c_S"] = design.Target(targets["grad_c_S"].value, tol)
        res, path = run_study(tag, problem, targets, starts, a.iterations, max_s)
        try:
            rep = report(f"{tag} (eqs 24-25 without ∂θ_F/∂T_T = 6.0, τ0, scissor period)",
                         res, model)
            rep["null_family"] = null_family_check(problem, res, a.starts)
            print("along the best design's family of equal leg moments:", rep["null_family"])
        except Exception as e:
            import traceback
            traceback.print_exc()
            rep = dict(error=repr(e))
        summary["studies"][tag] = rep
        _write(summary)
    summary["total_s"] = time.perf_counter() - t_all
    _write(summary)
    print(f"\ntotal {summary['total_s']:.0f} s; results in {RESULTS}/identify_*.npz/json")
    return 0


def _write(summary):
    with open(RESULTS / "identify_figure2_summary.json", "w") as fh:
        json.dump(summary, fh, indent=2, default=float)


if __name__ == "__main__":
    sys.exit(main())
