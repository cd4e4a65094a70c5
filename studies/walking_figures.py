"""Study: the walking paper's figures that ``notebooks/walking.ipynb`` does not draw (McGeer
1988 figures 5–6, 16, 18–19, 20–22; 10 and 14 at several w), the data of
``notebooks/walking_gallery.ipynb``.

The walker is cheap to run but each of its programs (the linearised cycle with and without a
toe-off impulse, with a stabilised or a swaying torso, the vertical-torso Newton, the exact
step) compiles for tens of seconds, so the numbers are made here and stored:

- **5–6, the synthetic wheel** (§3): ``WHEEL`` (R → 1, a dominant hip mass; the validated
  ranges need R < 1 and m_H < 1) at α0 = 0.3: its linearised cycle, then one *exact* step
  from that start (``walking.exact_step_trajectory``), sampled; ω_F τ0 of both beside eq 3's
  root (``walking.synthetic_wheel``, 4.058).
- **16, toe-off pulsing over slopes and stride lengths** (§16): for α0 in ``ALPHAS`` and
  uphill γ in ``UPHILL``, ``walking.slope_independent_impulse`` (eq 42): the impulse angle ε
  and τ0 (independent of γ: the table of the figure), E and the constant-energy |z|.
- **18–19, the torso** (§18, eqs 45–47): ``TORSO`` at α0 = 0.3.  Downhill: no impulse, the
  torso leaning back (θ_T swept, γ solved); from the vertical-torso cycle
  (``walking.vertical_torso_cycle``, θ_T = −γ_V) uphill: θ_T = −γ held and the impulse of
  eq 47 in its exact form (``walking.impulse_for_cycle`` at the vertical cycle's τ0), then the
  cycle with that impulse re-solved (``linear_steady_cycle(…, impulse=P0)``, its τ0 and γ
  checked); figure 19's two other uphill options lean the torso ``LEAN`` back or forward from
  the vertical with τ0 held the same way.
- **20–22, the swaying torso** (§§19–24): ``linear_steady_cycle(…, torso="swaying")``.
  Figure 21: a family in the torso's closed-loop frequency ω_T (ζ_T = 1; the PD gains of
  eq 49 from ``walking.torso_gains``) at two offsets w.  Figure 20: one softly stabilised
  cycle (ω_T = ``SOFT_OMEGA_T``, w = ``SOFT_W``) sampled over its step from the linear stance solution
  (eq 116, x(t) = expm(A t) x0), its ω_F τ0 beside the paper's 3.86 (for the paper's own,
  lost, parameters).  Figure 22: the downhill branch (θ_T* swept) at the same two w, and
  (``figure22_uphill``, stored apart in ``walking_figures_f22_uphill.json/.npz``) the uphill
  branch as figure 19's: from the swaying cycle with its set point vertical (θ_T* = −γ_V,
  found by secant on the downhill family) the set point held vertical, θ_T* = −γ, and the
  toe-off impulse and start torso angle making (α0, τ_V) a cycle on each uphill γ
  (``walking.swaying_impulse_for_cycle``, eq 67), its stability by the nonlinear S-to-S map
  (which must return the cycle: status OK).
- **10 and 14 at several w**: the default walker's stance-torque (T_C) and leg-length (Δl)
  families at w in ``OFFSETS_10_14`` (α0 = 0.3).

Usage: ``python studies/walking_figures.py``; writes ``studies/results/walking_figures.json``
and ``walking_figures.npz`` (and figure 22's uphill branch's two files); ``--only
figure22_uphill`` makes that part alone.  Exits 1 if a consistency check fails (printed).
"""
from __future__ import annotations

import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxgait
import jaxgait.walking as W

RESULTS = pathlib.Path(__file__).resolve().parent / "results"
OUT = "walking_figures"
ALPHA0 = 0.3
WHEEL = W.WalkerParams(R=0.999, m_H=0.99)
ALPHAS = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4)
UPHILL = tuple(np.round(np.linspace(-0.1, 0.0, 11), 3))
#: the torso biped of notebooks/walking.py (c_T = 0.3, as §18's example)
TORSO = W.WalkerParams(m_H=0.2, m_T=0.5, c_T=0.3, r_gyr_T=0.3)
LEAN = 0.1
OMEGA_T = tuple(np.round(np.geomspace(0.6, 8.0, 15), 4))
OFFSETS = (0.0, -0.03)
#: figure 20's soft torso: at w = 0 the cycle has vanished below ω_T ≈ 2.6 (figure 21), so
#: with the offset that recovers it
SOFT_OMEGA_T = 1.5
OFFSETS_10_14 = (-0.02, 0.0, 0.02)
SOFT_W = -0.03


def batch(params, n, **fields):
    b = jax.tree_util.tree_map(lambda v: jnp.full(n, v, float), params)
    return b.replace(**{k: jnp.asarray(v, float) for k, v in fields.items()})


def cycle_arrays(c, prefix, arrays, *, fields=("tau0", "gamma", "max_abs_z", "status")):
    for f in fields:
        arrays[f"{prefix}_{f}"] = np.asarray(getattr(c, f))
    arrays[f"{prefix}_omega_F_tau0"] = np.asarray(c.omega_F * c.tau0)


def wheel(arrays, summary):
    lin = W.linear_steady_cycle(WHEEL, ALPHA0, stability=False)
    z0 = np.concatenate([[float(lin.alpha0)], np.asarray(lin.omega)])
    t, x, status = W.exact_step_trajectory(WHEEL, z0, float(lin.gamma))
    arrays["wheel_t"], arrays["wheel_x"] = t, x
    omega_F = float(lin.omega_F)
    summary["wheel"] = {
        "params": {"R": float(WHEEL.R), "m_H": float(WHEEL.m_H), "r_gyr": float(WHEEL.r_gyr),
                   "c": float(WHEEL.c)},
        "alpha0": ALPHA0, "gamma": float(lin.gamma), "omega0": np.asarray(lin.omega).tolist(),
        "omega_F": omega_F, "tau0_linear": float(lin.tau0), "tau0_exact": float(t[-1]),
        "omega_F_tau0_linear": omega_F * float(lin.tau0),
        "omega_F_tau0_exact": omega_F * float(t[-1]),
        "eq3_root": float(W.synthetic_wheel()), "paper": 4.058, "exact_status": int(status),
        "alpha_end_exact": float(x[-1, 0])}
    base = W.WalkerParams()
    c = W.linear_steady_cycle(base, ALPHA0, stability=False)
    summary["default_walker"] = {"omega_F": float(c.omega_F), "tau0": float(c.tau0),
                                 "omega_F_tau0": float(c.omega_F * c.tau0),
                                 "paper_machine": {"omega_F": 1.39, "omega_F_tau0": 3.89}}


def figure16(arrays, summary):
    base = W.WalkerParams()
    a, g = np.meshgrid(np.asarray(ALPHAS), np.asarray(UPHILL), indexing="ij")
    fn = jax.jit(jax.vmap(lambda a0, gm: W.slope_independent_impulse(base, a0, gm)[0]))
    c = fn(jnp.asarray(a.ravel()), jnp.asarray(g.ravel()))
    shape = a.shape
    for f in ("tau0", "gamma", "max_abs_z", "status", "energy", "epsilon"):
        arrays[f"f16_{f}"] = np.asarray(getattr(c, f)).reshape(shape)
    arrays["f16_alpha0"], arrays["f16_slope"] = a, g
    ok = arrays["f16_status"] == 0
    eps = np.where(ok, arrays["f16_epsilon"], np.nan)
    tau = np.where(ok, arrays["f16_tau0"], np.nan)
    summary["figure16"] = {
        "alpha0": list(ALPHAS), "gamma": list(UPHILL),
        "epsilon": np.nanmedian(eps, axis=1).tolist(), "tau0": np.nanmedian(tau, axis=1).tolist(),
        "epsilon_spread": (np.nanmax(eps, axis=1) - np.nanmin(eps, axis=1)).tolist(),
        "tau0_spread": (np.nanmax(tau, axis=1) - np.nanmin(tau, axis=1)).tolist(),
        "converged": int(ok.sum()), "of": int(ok.size)}


def figure18_19(arrays, summary):
    V = W.vertical_torso_cycle(TORSO, ALPHA0)
    tau_V, gamma_V = float(V.tau0), float(V.gamma)
    # downhill: θ_T from vertical (−γ_V) back to −0.8, no impulse
    th = np.linspace(-gamma_V, -0.8, 25)
    down = jax.jit(jax.vmap(lambda q: W.linear_steady_cycle(q, ALPHA0)))(
        batch(TORSO, th.size, theta_T=th))
    cycle_arrays(down, "f18_down", arrays)
    arrays["f18_down_theta_T"] = th
    # uphill: the torso at −γ + lean, P0 making (α0, τ_V) a cycle on γ (exact eq 47)
    g = np.linspace(gamma_V, -0.12, 17)

    def powered(q, gm):
        P0 = W.impulse_for_cycle(q, ALPHA0, tau_V, gm)
        return W.linear_steady_cycle(q, ALPHA0, impulse=P0, pulse="energy"), P0

    up = jax.jit(jax.vmap(powered))
    checks = {}
    summary["figure18_19"] = {"alpha0": ALPHA0, "tau0_vertical": tau_V, "gamma_vertical": gamma_V,
                              "lean": LEAN, "params": {k: float(getattr(TORSO, k)) for k in
                                                       ("m_H", "m_T", "c_T", "r_gyr_T", "R")}}
    for name, lean in (("up", 0.0), ("back", -LEAN), ("forward", LEAN)):
        c, P0 = up(batch(TORSO, g.size, theta_T=-g + lean), jnp.asarray(g))
        cycle_arrays(c, f"f19_{name}", arrays, fields=("tau0", "gamma", "max_abs_z", "status",
                                                      "energy", "epsilon"))
        arrays[f"f19_{name}_impulse"] = np.asarray(P0)
        # the re-solve scans τ0 for the first root: where it is the designed cycle (τ0 = τ_V,
        # to 1e-5: the root's conditioning degrades, 1e-15 → 4e-6, as the designed cycle nears
        # its end; another root is ≥ 0.04 away) its slope must be the one asked for; elsewhere
        # it found another cycle (or none)
        designed = (np.asarray(c.status) == 0) & (np.abs(np.asarray(c.tau0) - tau_V) < 1e-5)
        arrays[f"f19_{name}_designed"] = designed
        checks[f"{name}: where τ0 = the vertical cycle's, γ is the one asked for (1e-6)"] = bool(
            designed.any() and np.max(np.abs(np.asarray(c.gamma)[designed] - g[designed]))
            < 1e-6)
        summary["figure18_19"][f"{name}_designed"] = int(designed.sum())
        if name == "up":
            checks["up: the designed cycle on every slope from γ_V to −0.08"] = bool(
                np.all(designed[g >= -0.08]))
    arrays["f19_slope"] = g
    # the paper's numbers: recline at a 10 % descent, the stable downhill range
    dg, dth = arrays["f18_down_gamma"], th
    okd = arrays["f18_down_status"] == 0
    order = np.argsort(dg[okd])
    reached = dg[okd].max() >= 0.1
    summary["figure18_19"]["theta_T_at_10pc"] = (float(np.interp(0.1, dg[okd][order],
                                                                 dth[okd][order]))
                                                 if reached else None)
    summary["figure18_19"]["gamma_at_0.4"] = float(np.interp(-0.4, dth[okd][::-1],
                                                             dg[okd][::-1]))
    stable = okd & (arrays["f18_down_max_abs_z"] < 1)
    summary["figure18_19"]["stable_downhill"] = ([float(dg[stable].min()),
                                                  float(dg[stable].max())]
                                                 if stable.any() else None)
    return checks


def figure10_14(arrays, summary):
    """The stance-torque (figure 10) and leg-length (figure 14) families of the default walker
    at several offsets w (``notebooks/walking.ipynb`` draws them at w = 0 only)."""
    base = W.WalkerParams()
    fam = jax.jit(jax.vmap(lambda q: W.linear_steady_cycle(q, ALPHA0)))
    n = 25
    values = {"T_C": np.linspace(-0.02, 0.01, n), "delta_l": np.linspace(-0.03, 0.01, n)}
    for field, v in values.items():
        for w in OFFSETS_10_14:
            c = fam(batch(base, n, **{field: v, "w": np.full(n, w)}))
            cycle_arrays(c, f"f10_14_{field}_w{w:+.3f}", arrays)
        arrays[f"f10_14_{field}"] = v
    summary["figure10_14"] = {"w": list(OFFSETS_10_14), "alpha0": ALPHA0}


def sway_trajectory(p, c, samples=80):
    """θ(t) of the swaying-torso stance from the cycle's start (eq 116: the deviation from the
    static equilibrium is ``D(t) x0``, ``D = expm(A t)``; the start angles of eqs 10–11 with
    the torso at θ_T0), ``(t (T,), θ (T, 3) = (Δθ_C, Δθ_F, θ_T))``."""
    torso = "swaying"
    SE = W.static_equilibrium(p, c.gamma, torso)
    start = jnp.concatenate([W.start_angles(p, c.alpha0), c.theta_T0[None]])
    x0 = jnp.concatenate([start - SE, c.omega])
    t = jnp.linspace(0.0, c.tau0, samples)
    x = jax.vmap(lambda s: W.transition_matrix(p, s, torso) @ x0)(t)
    return np.asarray(t), np.asarray(x[:, :3] + SE)


def figure20_22(arrays, summary):
    sway = jax.jit(jax.vmap(lambda q: W.linear_steady_cycle(q, ALPHA0, torso="swaying")))
    om = np.asarray(OMEGA_T)
    fam = {}
    for w in OFFSETS:
        key = f"f21_w{w:+.3f}"
        c = sway(batch(TORSO, om.size, omega_T=om, w=np.full(om.size, w)))
        cycle_arrays(c, key, arrays)
        k_T, tau_T = jax.vmap(W.torso_gains)(batch(TORSO, om.size, omega_T=om))
        arrays[f"{key}_k_T"], arrays[f"{key}_tau_T"] = np.asarray(k_T), np.asarray(tau_T)
        ok = np.asarray(c.status) == 0
        fam[key] = {"w": w, "softest_omega_T": float(om[ok].min()) if ok.any() else None}
    arrays["f21_omega_T"] = om
    # figure 20: one soft cycle, sampled
    p = TORSO.replace(omega_T=SOFT_OMEGA_T, w=SOFT_W)
    c = W.linear_steady_cycle(p, ALPHA0, torso="swaying")
    t, th = sway_trajectory(p, c)
    arrays["f20_t"], arrays["f20_theta"] = t, th
    stab = W.linear_steady_cycle(TORSO.replace(theta_T=float(c.theta_T0), w=SOFT_W), ALPHA0)
    step = W.step_to_step(p, jnp.concatenate([c.alpha0[None], c.theta_T0[None], c.omega]),
                          c.gamma, torso="swaying")
    summary["figure20"] = {
        "omega_T": SOFT_OMEGA_T, "w": SOFT_W, "zeta_T": float(p.zeta_T),
        "gains": [float(v) for v in W.torso_gains(p)], "status": int(c.status),
        "tau0": float(c.tau0), "gamma": float(c.gamma), "theta_T0": float(c.theta_T0),
        "omega_F": float(c.omega_F), "omega_F_tau0": float(c.omega_F * c.tau0),
        "paper": {"omega_F": 1.30, "omega_F_tau0": 3.86}, "max_abs_z": float(c.max_abs_z),
        "stabilised_tau0": float(stab.tau0),
        "step_to_step_tau": float(step.tau),
        "step_to_step_state_error": float(jnp.max(jnp.abs(
            step.state - jnp.concatenate([c.alpha0[None], c.theta_T0[None], c.omega])))),
        "trajectory_end": th[-1].tolist()}
    summary["figure21"] = fam
    # figure 22: downhill branch, θ_T* swept, at the two w
    th_set = np.linspace(0.0, -0.5, 21)
    for w in OFFSETS:
        key = f"f22_w{w:+.3f}"
        c = sway(batch(TORSO, th_set.size, theta_T=th_set, w=np.full(th_set.size, w)))
        cycle_arrays(c, key, arrays)
    arrays["f22_theta_T"] = th_set
    f20 = summary["figure20"]
    return {"fig 20: step_to_step returns the cycle (1e-8)":
            f20["step_to_step_state_error"] < 1e-8 and abs(f20["step_to_step_tau"]
                                                           - f20["tau0"]) < 1e-8}


def vertical_sway_cycle(sway1, p, tol=1e-12, iterations=20):
    """The swaying cycle whose set point is vertical, ``θ_T* = −γ`` (the swaying counterpart
    of ``walking.vertical_torso_cycle``): secant in ``θ_T*`` on ``θ_T* + γ(θ_T*)``."""
    h = lambda th: float(th + sway1(p.replace(theta_T=th)).gamma)
    x0, x1 = 0.0, -float(sway1(p).gamma)
    h0, h1 = h(x0), h(x1)
    for _ in range(iterations):
        if abs(h1) < tol:
            break
        x0, x1, h0 = x1, x1 - h1 * (x1 - x0) / (h1 - h0), h1
        h1 = h(x1)
    return sway1(p.replace(theta_T=x1)), x1


def figure22_uphill():
    """Figure 22's uphill ("toe-off") branch at the offsets w of the downhill one."""
    sway1 = jax.jit(lambda q: W.linear_steady_cycle(q, ALPHA0, torso="swaying",
                                                    stability=False))
    up = jax.jit(jax.vmap(lambda q, t, g: W.swaying_impulse_for_cycle(q, ALPHA0, t, g)))
    arrays, summary, checks = {}, {"alpha0": ALPHA0, "omega_T": float(TORSO.omega_T),
                                   "zeta_T": float(TORSO.zeta_T)}, {}
    for w in OFFSETS:
        key = f"f22up_w{w:+.3f}"
        p = TORSO.replace(w=w)
        V, theta_V = vertical_sway_cycle(sway1, p)
        tau_V, gamma_V = float(V.tau0), float(V.gamma)
        g = np.linspace(gamma_V, -0.12, 17)
        c = up(batch(p, g.size, theta_T=-g), jnp.full(g.size, tau_V), jnp.asarray(g))
        cycle_arrays(c, key, arrays, fields=("tau0", "gamma", "max_abs_z", "status", "energy",
                                             "epsilon", "theta_T0"))
        arrays[f"{key}_impulse"] = P = np.asarray(c.impulse)
        arrays[f"{key}_slope"] = g
        good = np.asarray(c.status) == 0
        summary[key] = {"w": w, "tau0_vertical": tau_V, "gamma_vertical": gamma_V,
                        "theta_T0_vertical": float(V.theta_T0), "theta_T_set_vertical": theta_V,
                        "vertical_status": int(V.status),
                        "cycles": int(good.sum()), "of": int(g.size),
                        "pulls": int((good & (P[:, 0] < 0)).sum()),
                        "stable": int((good & (np.asarray(c.max_abs_z) < 1)).sum())}
        checks[f"fig 22 up, w = {w}: the vertical set-point cycle (|θ_T* + γ| < 1e-10)"] = bool(
            int(V.status) == 0 and abs(theta_V + gamma_V) < 1e-10)
        # at γ_V the impulse of the vertical cycle itself is zero (P0 = 0 solves eq 67 there)
        checks[f"fig 22 up, w = {w}: P0 = 0 at the vertical cycle (1e-8)"] = bool(
            good[0] and np.max(np.abs(P[0])) < 1e-8
            and abs(float(c.theta_T0[0]) - float(V.theta_T0)) < 1e-8)
        checks[f"fig 22 up, w = {w}: a cycle on every slope from γ_V to −0.06"] = bool(
            np.all(good[g >= -0.06]))
    return arrays, summary, checks


def _run_figure22_uphill():
    t = time.perf_counter()
    arrays, summary, checks = figure22_uphill()
    summary["checks"] = checks = {k: bool(v) for k, v in checks.items()}
    print(f"figure22_uphill: {time.perf_counter() - t:.1f} s", flush=True)
    print(json.dumps(summary, indent=1, default=str))
    (RESULTS / f"{OUT}_f22_uphill.json").write_text(json.dumps(summary, indent=1) + "\n")
    np.savez_compressed(RESULTS / f"{OUT}_f22_uphill.npz", **arrays)
    return checks


def main() -> int:
    jaxgait.enable_compile_cache()
    jaxgait.enable_fast_compile()
    if sys.argv[1:] == ["--only", "figure22_uphill"]:
        checks = _run_figure22_uphill()
        for k, v in checks.items():
            print(f"  [{'ok' if v else 'FAIL'}] {k}")
        return 0 if all(checks.values()) else 1
    if sys.argv[1:]:
        raise SystemExit(f"usage: {sys.argv[0]} [--only figure22_uphill]")
    arrays, summary, checks = {}, {}, {}
    t0 = time.perf_counter()
    for name, fn in (("wheel", wheel), ("figure16", figure16), ("figure18_19", figure18_19),
                     ("figure20_22", figure20_22), ("figure10_14", figure10_14)):
        t = time.perf_counter()
        out = fn(arrays, summary)
        checks.update(out or {})
        print(f"{name}: {time.perf_counter() - t:.1f} s", flush=True)
    w = summary["wheel"]
    checks["wheel: exact step ends in heel strike"] = w["exact_status"] == 0
    checks["wheel: linear ω_F τ0 within 1 % of eq 3"] = abs(
        w["omega_F_tau0_linear"] / w["eq3_root"] - 1) < 0.01
    checks = {k: bool(v) for k, v in checks.items()}
    checks.update(_run_figure22_uphill())
    summary["checks"] = checks
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps({k: v for k, v in summary.items()}, indent=1, default=str))
    (RESULTS / f"{OUT}.json").write_text(json.dumps(summary, indent=1) + "\n")
    np.savez_compressed(RESULTS / f"{OUT}.npz", **arrays)
    for k, v in checks.items():
        print(f"  [{'ok' if v else 'FAIL'}] {k}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
