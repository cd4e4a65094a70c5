"""Active stabilisation, transients, stumbling limits and basins of the default runner
(McGeer 1989 §9–§10; jaxgait.control).

1. The default (Table 1) biped's cycle at θ_CT = 0.45: exact ∇S, ∇_c S (eq 22), the LQR
   with unit weights (§9) using l_θ only, T_T only and both — gain, Riccati residual,
   closed-loop eigenvalues; and the printed eqs 24–25.
2. Departure of the nonlinear transient from the linear prediction versus the amplitude
   (totter mode; open and closed loop): the log-log slope (expect 2).
3. Stumbling limits by bisection, batched over directions (±speed, ±each swing mode, the
   totter pair at 8 phases), open and closed loop, N strides, failure = fatal status; and
   with a swing foot below the ground at take-off (swing-clearance flag) counted as a stumble.
4. Basin slices over the totter plane (Re v, Im v of the totter eigenvector), G × G
   trajectories in one batch, open and closed loop, with plots.
5. (``--friction``) the same closed-loop design and stumbling limits on the finite-friction
   model at μ = 0.6 (figure 16b: "almost no difference in the stumbling limit").

Prints a table and writes ``benchmarks/results/control.json`` and figures
``benchmarks/results/control_*.png``.  ``--quick``: G = 16, fewer amplitudes.
"""
from __future__ import annotations

import os
import time

import numpy as np
from _harness import RESULTS, parser, write_result


def _z(z):
    return [float(np.real(z)), float(np.imag(z))]


def main():
    ap = parser(__doc__, out="control.json")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--strides", type=int, default=20)
    ap.add_argument("--grid", type=int, default=48, help="basin grid G × G")
    ap.add_argument("--friction", action="store_true", help="also the μ = 0.6 model")
    a = ap.parse_args()
    import jaxgait
    from jaxgait import control as C, gait, status_word
    from jaxgait import running as R

    jaxgait.enable_compile_cache()
    G = 16 if a.quick else a.grid
    N = a.strides
    out = {"strides": N, "grid": G}
    timings = {}

    def clock(name, f):
        t = time.perf_counter()
        r = f()
        timings[name] = time.perf_counter() - t
        return r

    # ---------------------------------------------------------------- 1. LQR
    p = R.default_params()
    model = R.running_model(p)
    cyc = clock("cycle", lambda: gait.find_cycle(model, p, progress=False))
    lin = clock("linearise (compile + run)", lambda: C.linearise(model, cyc, p))
    designs = {}
    for name, ctrl in (("l_theta", ("l_theta",)), ("T_T", ("T_T",)),
                       ("both", ("l_theta", "T_T"))):
        res = C.lqr(lin, controls=ctrl)
        designs[name] = res
        out[f"lqr_{name}"] = {
            "gain": res.gain.tolist(), "riccati_residual": res.riccati_residual,
            "relative_residual": res.relative_residual,
            "closed_loop_eigenvalues": [_z(z) for z in res.eigenvalues],
            "closed_loop_abs": np.abs(res.eigenvalues).tolist(),
            "max_abs_z": res.max_magnitude, "unit_open": res.unit_open,
            "unit_closed": res.unit_closed, "gain_norm": float(np.linalg.norm(res.gain))}
    eq = C.lqr((C.EQ24_GRADIENT, C.EQ25_CONTROL_GRADIENT), controls=[0])
    out["lqr_eq24_l_theta"] = {"gain": eq.gain.tolist(), "riccati_residual": eq.riccati_residual,
                               "closed_loop_abs": np.abs(eq.eigenvalues).tolist()}
    out["open_loop"] = {"eigenvalues": [_z(z) for z in lin.modes.eigenvalues],
                        "labels": [model.mode_names[int(k)] for k in lin.modes.labels],
                        "B": lin.B.tolist()}
    K = designs["l_theta"]
    print("default runner, θ_CT = 0.45: open-loop |z| =",
          np.round(np.abs(lin.modes.eigenvalues), 4).tolist(),
          [model.mode_names[int(k)] for k in lin.modes.labels])
    print(f"{'design':10s} {'Riccati residual':>17s} {'max|z| closed':>14s} {'|K|':>8s}  "
          "closed-loop |z|")
    for name, res in designs.items():
        print(f"{name:10s} {res.riccati_residual:17.2e} {res.max_magnitude:14.4f} "
              f"{np.linalg.norm(res.gain):8.3f}  {np.round(np.abs(res.eigenvalues), 4).tolist()}")
    print(f"{'eqs 24-25':10s} {eq.riccati_residual:17.2e} {eq.max_magnitude:14.4f} "
          f"{np.linalg.norm(eq.gain):8.3f}  {np.round(np.abs(eq.eigenvalues), 4).tolist()}")

    # ---------------------------------------------------------------- 2. second order
    d_tot, z_tot = C.mode_direction(lin, "totter")
    amps = np.geomspace(1e-4, 1e-2, 4 if a.quick else 8)
    slopes = {}
    errs = {}
    for loop, gain in (("open", None), ("closed", K)):
        tr = clock(f"transients {loop} ({len(amps)})", lambda: C.transient(
            lin, amps[:, None] * d_tot, strides=N, gain=gain, controls=("l_theta",)))
        e = tr.linear_error
        errs[loop] = e.tolist()
        slopes[loop] = float(np.polyfit(np.log(amps), np.log(e), 1)[0])
    out["linear_error"] = {"amplitudes": amps.tolist(), "errors": errs, "slopes": slopes}
    print(f"departure from the linear prediction over {N} strides (totter mode): slope "
          f"open {slopes['open']:.3f}, closed {slopes['closed']:.3f} (expect 2)")
    fig = C.plot_linear_error(amps, errs["closed"], slope=slopes["closed"],
                              title=f"closed loop, {N} strides: slope {slopes['closed']:.3f}")
    fig.axes[0].loglog(amps, errs["open"], "s-", label="open loop")
    fig.axes[0].legend(fontsize=8)
    fig.savefig(os.path.join(RESULTS, "control_linear_error.png"), dpi=110)

    # ---------------------------------------------------------------- 3. stumbling limits
    dirs, names = [], []
    unit = lambda v: v / np.linalg.norm(v)  # noqa: E731
    for ph in np.arange(8) * np.pi / 4:
        d, _ = C.mode_direction(lin, "totter", ph)
        dirs.append(unit(d))
        names.append(f"totter φ={ph:.2f}")
    labels = [model.mode_names[int(k)] for k in lin.modes.labels]
    for i, lab in enumerate(labels):
        if lab in ("speed", "swing"):
            d, _ = C.mode_direction(lin, i)
            dirs += [unit(d), -unit(d)]
            names += [f"{lab} {i} +", f"{lab} {i} −"]
    dirs = np.array(dirs)
    from jaxgait.running import RunningStatus

    limits = {}
    for loop, gain in (("open", None), ("closed", K)):
        for crit, stop in (("fatal", ()), ("clearance", (RunningStatus.SWING_CLEARANCE,))):
            lim = clock(f"stumbling limits {loop}/{crit}", lambda: C.stumbling_limits(
                lin, dirs, strides=N, max_amplitude=1.0, gain=gain, controls=("l_theta",),
                iterations=8 if a.quick else 12, stop_on=stop, progress=False))
            limits[f"{loop}/{crit}"] = {
                "limit": lim.limit.tolist(), "lower": lim.amplitude.tolist(),
                "upper": lim.upper.tolist(),
                "status": [status_word(s) if np.isfinite(u) else "none"
                           for s, u in zip(lim.status, lim.upper)],
                "failed_at": lim.failed_at.tolist()}
    out["stumbling_limits"] = {"directions": names, "vectors": dirs.tolist(), **limits}
    print(f"\nstumbling limits (amplitude along the unit vector Re(e^(iφ) v), {N} strides; "
          "'>1' = none up to 1):")
    print(f"{'direction':16s}" + "".join(f"{k:>22s}" for k in limits))
    for i, nm in enumerate(names):
        row = f"{nm:16s}"
        for k, v in limits.items():
            lim = v["limit"][i]
            row += (f"{lim:10.4f} {v['status'][i][:11]:>11s}" if v["status"][i] != "none"
                    else f"{'>1':>10s} {'':11s}")
        print(row)

    # transients near the totter limit (figures 15–16 style)
    for loop, gain in (("open", None), ("closed", K)):
        lim0 = limits[f"{loop}/fatal"]["lower"][0]
        for frac in (0.5, 0.95):
            tr = C.transient(lin, frac * lim0 * dirs[0], strides=N, gain=gain,
                             controls=("l_theta",))
            end = status_word(tr.status) if tr.status else "no failure"
            fig = C.plot_transient(tr, title=f"{loop} loop, totter perturbation {frac:.2f} × "
                                   f"the stumbling limit ({lim0:.4f}); {end}")
            fig.savefig(os.path.join(RESULTS, f"control_transient_{loop}_{int(frac * 100)}.png"),
                        dpi=100)

    # ---------------------------------------------------------------- 4. basins
    d1 = unit(C.mode_direction(lin, "totter", 0.0)[0])
    d2 = unit(C.mode_direction(lin, "totter", -np.pi / 2)[0])
    basins = {}
    for loop, gain in (("open", None), ("closed", K)):
        span = 1.25 * max(limits[f"{loop}/fatal"]["limit"][:8])
        grid = np.linspace(-span, span, G)
        t = time.perf_counter()
        bs = C.basin_slice(lin, np.stack([d1, d2]), grid, grid, strides=N, gain=gain,
                           controls=("l_theta",), chunk_size=1024, progress=False)
        dt = time.perf_counter() - t
        timings[f"basin {loop} ({G * G} trajectories)"] = dt
        counts = {("survived" if c == 0 else status_word(c)): int(np.sum(bs.status == c))
                  for c in np.unique(bs.status)}
        basins[loop] = {"span": span, "survival_fraction": bs.survival_fraction,
                        "statuses": counts, "seconds": dt,
                        "trajectories_per_second": G * G / dt}
        fig = C.plot_basin(bs, labels=("a₁ (unit Re v_totter)", "a₂ (unit Im v_totter)"),
                           title=f"{loop} loop, totter plane, {N} strides: "
                           f"{100 * bs.survival_fraction:.0f}% survive")
        fig.savefig(os.path.join(RESULTS, f"control_basin_{loop}.png"), dpi=100)
    out["basins"] = basins
    print(f"\nbasin slices over the totter plane ({G}×{G}, {N} strides):")
    for loop, b in basins.items():
        print(f"  {loop:6s} span ±{b['span']:.3f}: {100 * b['survival_fraction']:.1f}% survive; "
              f"{b['statuses']}; {b['trajectories_per_second']:.0f} trajectories/s")

    # ---------------------------------------------------------------- 5. friction
    if a.friction:
        pf = R.RunningParams.create(mu=0.6)
        mf = R.running_model(pf)
        cf = clock("friction cycle", lambda: gait.find_cycle(mf, pf, progress=False))
        lf = clock("friction linearise", lambda: C.linearise(mf, cf, pf))
        kf = C.lqr(lf, controls=("l_theta",))
        dft = unit(C.mode_direction(lf, "totter")[0])
        limf = clock("friction stumbling limits", lambda: C.stumbling_limits(
            lf, np.stack([dft, -dft]), strides=N, max_amplitude=1.0, gain=kf,
            controls=("l_theta",), iterations=8 if a.quick else 12, progress=False))
        out["friction_mu_0.6"] = {
            "open_abs": np.abs(lf.modes.eigenvalues).tolist(),
            "closed_abs": np.abs(kf.eigenvalues).tolist(),
            "riccati_residual": kf.riccati_residual,
            "totter_limits_closed": limf.limit.tolist(),
            "status": [status_word(s) for s in limf.status]}
        print(f"\nμ = 0.6: closed-loop max|z| {kf.max_magnitude:.4f}; totter stumbling limits "
              f"(closed loop, ±) {np.round(limf.limit, 4).tolist()} vs zero slip "
              f"{np.round(np.array(limits['closed/fatal']['limit'])[[0, 4]], 4).tolist()}")

    out["seconds"] = timings
    print("\ntimings [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items()))
    write_result(a.out, out)


if __name__ == "__main__":
    main()
