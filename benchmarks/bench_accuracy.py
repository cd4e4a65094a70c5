"""Benchmark: accuracy and cost of the stride integrators (choose-the-integrator evidence).

For a batch of bipeds (K_leg in 10–40, and a tail up to 100; K_hip in 0.1–0.5) the stride is
taken from the default cycle state of the default biped, with every fixed-step tableau of the
hybrid layer (rk4, tsit5, dopri5, dopri8) at several step sizes, stages scanned or unrolled.
Each is compared with a tight, independent reference: diffrax's *adaptive* Dopri8 with
``rtol = atol = 1e-13`` and ``diffrax.Event`` (optimistix Newton root find on the dense
output) for foot strike and take-off, through the library's own resets (take-off chart,
landing impulse).  The reference itself is checked against SciPy ``solve_ivp(DOP853,
rtol=atol=1e-13)`` on the independently derived NumPy equations of motion
(``_baseline_scipy.py``) for a few bipeds.

Reported per configuration: max |Δ next state|, max |Δτ_b|, max |Δτ_c| (over lanes whose
stride succeeded in both), split K_leg ≤ 40 / > 40; µs per stride at the batch size
(best of several runs); compile seconds.  The step size is used in both phases; the library's
current default ``StrideOptions()`` are run as an extra row (whatever they are when the
benchmark runs).

Usage: ``python benchmarks/bench_accuracy.py [--batch 500] [--quick]``.
Writes ``benchmarks/results/accuracy.json``.  Timings are on a shared machine: best of
``--repeat`` runs.
"""
from __future__ import annotations

import os
import pathlib
import sys
import time

# Compile times are part of the report: measure them cold, without jaxgait's persistent
# compilation cache, unless --use-compile-cache is given.
if "--use-compile-cache" not in sys.argv:
    os.environ["JAXGAIT_NO_COMPILE_CACHE"] = "1"

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import optimistix as optx  # noqa: E402

from jaxgait.hybrid import PhaseOptions  # noqa: E402
from jaxgait.running import RunningParams, StrideOptions, stride  # noqa: E402
import jaxgait  # noqa: E402
from jaxgait.running import dynamics as dyn  # noqa: E402
from jaxgait.running.dynamics import (landing, stance_to_flight, stance_to_takeoff,  # noqa: E402
                                      takeoff_to_stance)

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import _baseline_scipy as base  # noqa: E402
from _harness import parser, write_result  # noqa: E402

#: the library's default stride options
DEFAULT_OPTIONS = StrideOptions()

#: cap on the adaptive step: the event is located on diffrax's dense output, whose error at
#: the unconstrained steps (~0.02) was ~1e-10 in the state; capped at 2e-3 the reference agrees
#: with fixed-step dopri8 at dt = 5e-4 to ~1e-13 (checked in every run)
REF_DTMAX = 2e-3
X_CYCLE = np.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])  # default cycle, θ_CT = 0.45


#: statuses whose stride numbers are valid (OK, and the flags swing clearance / negative impulse)
COMPLETED = (0, 4, 5)


def make_batch(n: int, seed: int = 0) -> tuple[RunningParams, np.ndarray]:
    """80% K_leg ∈ U(10, 40), 20% ∈ U(40, 100); K_hip ∈ U(0.1, 0.5)."""
    rng = np.random.default_rng(seed)
    n_hi = n // 5
    k_leg = np.concatenate([rng.uniform(10, 40, n - n_hi), rng.uniform(40, 100, n_hi)])
    k_hip = rng.uniform(0.1, 0.5, n)
    return RunningParams.create(K_leg=k_leg, K_hip=k_hip), k_leg


# ------------------------------------------------------------------ diffrax reference
def _ref_phase(vf, guard, x0, p, t_max, tol, dtmax):
    term = diffrax.ODETerm(lambda t, y, a: vf(y, a))
    event = diffrax.Event(lambda t, y, args, **kw: guard(y, args),
                          root_finder=optx.Newton(rtol=1e-14, atol=1e-14), direction=False)
    sol = diffrax.diffeqsolve(
        term, diffrax.Dopri8(), 0.0, t_max, 1e-3, x0, args=p, event=event,
        stepsize_controller=diffrax.PIDController(rtol=tol, atol=tol, dtmax=dtmax),
        max_steps=200_000,
        throw=False)
    return sol.ts[-1], sol.ys[-1], sol.stats["num_steps"], sol.result == diffrax.RESULTS.event_occurred


def reference_stride(x, p, tol=1e-13, dtmax=REF_DTMAX):
    """The library's stride with the fixed-step phases replaced by adaptive diffrax."""
    xf0 = stance_to_flight(takeoff_to_stance(x, p), p)
    tb, xf, nf, okf = _ref_phase(dyn.flight_vector_field, dyn.swing_foot_height, xf0, p, 6.0, tol, dtmax)
    xs0, *_ = landing(xf, p)
    tc, xs, ns, oks = _ref_phase(dyn.stance_vector_field,
                                 lambda y, a: dyn.leg_force(y[1], y[3], y[7], a), xs0, p, 4.0, tol, dtmax)
    return dict(state=stance_to_takeoff(xs, p), tau_b=tb, tau_c=tc, ok=okf & oks,
                steps=nf + ns)


def timed(f, *args, repeat=3):
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        best = min(best, time.perf_counter() - t0)
    return out, first - best, best


CONFIGS = {  # tableau -> step sizes (flight and stance)
    "rk4": (0.02, 0.01, 0.005),
    "tsit5": (0.05, 0.02, 0.01),
    "dopri5": (0.05, 0.02, 0.01),
    "dopri8": (0.1, 0.05, 0.025),
}
QUICK = {"rk4": (0.01,), "tsit5": (0.02,), "dopri5": (0.02,), "dopri8": (0.05,)}


def main() -> None:
    ap = parser(__doc__, out="accuracy.json")
    ap.add_argument("--batch", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--use-compile-cache", action="store_true",
                    help="keep jaxgait's persistent XLA cache (compile times then mostly loads)")
    ap.add_argument("--quick", action="store_true", help="one step size per tableau, scan only")
    a = ap.parse_args()
    if a.use_compile_cache:
        jaxgait.enable_compile_cache()

    params, k_leg = make_batch(a.batch)
    xs = jnp.broadcast_to(jnp.asarray(X_CYCLE), (a.batch, 5))
    hi = k_leg > 40

    print(f"reference: diffrax Dopri8 adaptive rtol=atol=1e-13, dtmax={REF_DTMAX} + Event, "
          f"batch {a.batch} ...",
          flush=True)
    ref_fn = jax.jit(jax.vmap(reference_stride))
    ref, ref_compile, ref_time = timed(ref_fn, xs, params, repeat=1)
    ref = jax.tree.map(np.asarray, ref)
    print(f"  compile {ref_compile:.1f} s, run {ref_time:.2f} s, {int(ref['ok'].sum())} of "
          f"{a.batch} strides completed, adaptive steps/stride median "
          f"{np.median(ref['steps']):.0f}")

    # independent cross-check of the reference: NumPy EOMs + SciPy DOP853 at 1e-13
    check_idx = [0, 1, 2, int(np.argmax(k_leg))]
    scipy_dev = []
    for i in check_idx:
        b = base.Biped(K_leg=float(k_leg[i]), K_hip=float(np.asarray(params.K_hip)[i]))
        r = base.stride(X_CYCLE, b, rtol=1e-13, atol=1e-13, full=True)
        scipy_dev.append(max(float(np.max(np.abs(r["state"] - ref["state"][i]))),
                             abs(r["tau_b"] - ref["tau_b"][i]), abs(r["tau_c"] - ref["tau_c"][i])))
    print(f"  reference vs SciPy DOP853 (NumPy EOMs, 1e-13) on {len(check_idx)} bipeds: "
          f"max dev {max(scipy_dev):.1e}")
    fine = StrideOptions(flight=PhaseOptions(dt=1e-3, max_time=6.0, tableau="dopri8"),
                         stance=PhaseOptions(dt=5e-4, max_time=4.0, tableau="dopri8"))
    fx = jax.jit(jax.vmap(lambda x, p: stride(x, p, fine)))(xs, params)
    okf = ref["ok"] & np.isin(np.asarray(fx.status), COMPLETED)
    fine_dev = max(float(np.max(np.abs(np.asarray(fx.state) - ref["state"])[okf])),
                   float(np.max(np.abs(np.asarray(fx.tau_b) - ref["tau_b"])[okf])),
                   float(np.max(np.abs(np.asarray(fx.tau_c) - ref["tau_c"])[okf])))
    print(f"  reference vs library fixed-step dopri8 dt=5e-4 (all lanes): max dev {fine_dev:.1e}")

    rows = []
    configs = QUICK if a.quick else CONFIGS
    scans = (True,) if a.quick else (True, False)
    hdr = (f"{'tableau':7s} {'dt':>6s} {'scan':>5s} | {'max|Δx|':>9s} {'K≤40':>9s} {'K>40':>9s} "
           f"{'max|Δτb|':>9s} {'max|Δτc|':>9s} {'fail':>4s} | {'µs/stride':>9s} {'compile s':>9s}")
    print("\n" + hdr + "\n" + "-" * len(hdr))
    cases = [("default", DEFAULT_OPTIONS)]
    for tab, dts in configs.items():
        for dt in dts:
            for scan in scans:
                o = StrideOptions(
                    flight=PhaseOptions(dt=dt, max_time=6.0, tableau=tab, scan_stages=scan),
                    stance=PhaseOptions(dt=dt, max_time=4.0, tableau=tab, scan_stages=scan))
                if o != DEFAULT_OPTIONS:
                    cases.append((tab, o))
    for label, opts in cases:
        tab = opts.stance.tableau if label != "default" else "default"
        dt = opts.stance.dt
        scan = opts.stance.scan_stages
        f = jax.jit(jax.vmap(lambda x, p, o=opts: stride(x, p, o)))
        res, comp, best = timed(f, xs, params, repeat=a.repeat)
        ok = np.isin(np.asarray(res.status), COMPLETED) & ref["ok"]
        dx = np.max(np.abs(np.asarray(res.state) - ref["state"]), axis=1)
        dtb = np.abs(np.asarray(res.tau_b) - ref["tau_b"])
        dtc = np.abs(np.asarray(res.tau_c) - ref["tau_c"])

        def mx(v, m):
            return float(np.max(v[m])) if np.any(m) else float("nan")

        row = dict(tableau=opts.stance.tableau, dt_stance=dt, dt_flight=opts.flight.dt,
                   scan_stages=scan, event_iterations=opts.stance.event_iterations,
                   max_state_err=mx(dx, ok), max_state_err_kleg_le_40=mx(dx, ok & ~hi),
                   max_state_err_kleg_gt_40=mx(dx, ok & hi),
                   max_tau_b_err=mx(dtb, ok), max_tau_c_err=mx(dtc, ok),
                   failed=int(np.sum(~ok)), us_per_stride=best / a.batch * 1e6,
                   batch_seconds=best, compile_s=comp,
                   is_library_default=(opts == DEFAULT_OPTIONS))
        rows.append(row)
        print(f"{tab:7s} {dt:6.3f} {str(scan):>5s} | {row['max_state_err']:9.1e} "
              f"{row['max_state_err_kleg_le_40']:9.1e} {row['max_state_err_kleg_gt_40']:9.1e} "
              f"{row['max_tau_b_err']:9.1e} {row['max_tau_c_err']:9.1e} {row['failed']:4d} | "
              f"{row['us_per_stride']:9.1f} {comp:9.1f}"
              + ("  <- library default" if row["is_library_default"] else ""), flush=True)

    result = {
        "problem": (f"one stride from the default cycle state {X_CYCLE.tolist()} for {a.batch} "
                    "bipeds: 80% K_leg~U(10,40), 20% K_leg~U(40,100), K_hip~U(0.1,0.5), seed 0"),
        "reference": ("diffrax Dopri8 adaptive, PIDController rtol=atol=1e-13, dtmax=2e-3, diffrax.Event "
                      "(optimistix Newton 1e-14), library resets"),
        "reference_compile_s": ref_compile, "reference_run_s": ref_time,
        "reference_completed": int(ref["ok"].sum()),
        "reference_vs_scipy_dop853_numpy_eoms_max_dev": max(scipy_dev),
        "reference_vs_fixed_dopri8_dt5e-4_max_dev": fine_dev,
        "step_note": "dt is used in both phases (see dt_flight, dt_stance)",
        "library_default_options": repr(DEFAULT_OPTIONS),
        "error_note": "max over lanes where both strides completed (status OK or the flags "
                      "swing-clearance/negative-impulse); inf-norm of the next take-off state",
        "rows": rows,
        "persistent_compile_cache": a.use_compile_cache,
        "timing_note": f"best of {a.repeat} runs on a shared machine (other jobs running)",
    }
    print()
    write_result(a.out, result)


if __name__ == "__main__":
    main()
