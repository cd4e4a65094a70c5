"""Cost of a design gradient through the steady cycle (issue 14): the running biped.

The gradient ``jax.grad`` of a scalar cycle output — the speed V of the Table 1 biped's cycle
at θ_CT = 0.45 (McGeer 1989 §4) — with respect to all 12 running design parameters (the 11
float parameters of Table 1 that the cycle depends on, R … T_T, and the pinned take-off
angle θ_CT), by the implicit derivatives of :func:`jaxgait.gait.steady_cycle` (``order=1``;
the cycle re-solved from itself inside, so Newton confirms it in one stride + Jacobian), timed
after compilation, against

- one stride + its Jacobian ∇S at the converged cycle (:func:`jaxgait.gait.stride_and_jacobian`,
  the unit the issue sizes the gradient in: "no more than about three"), and
- central differences of 24 re-solved cycles (two per parameter, one vmapped batch of Newton
  solves warm from the cycle), in the same run; the FD gradient is also compared with the
  implicit one (step h = 1e-4·max(1, |θ_j|): truncation ~h²·V''' ≈ 1e-8, rounding ~ the
  cycle's residual (~1e-13) / h ≈ 1e-9).

``--order2`` adds the gradient of max |z| (second-order implicit derivatives: eigenvalues of
∇S) against central differences of the same 24 re-solved cycles' max |z| (its compile takes
~8 min on a 2-core machine).

Prints a table and writes ``benchmarks/results/gradient.json``.  Timings are medians of
``--repeat`` calls; the machine's load average is recorded beside them (shared machines are
noisy).
"""
from __future__ import annotations

import os
import time

import numpy as np
from _harness import parser, write_result


def _median_time(fn, repeat):
    import jax

    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), [float(v) for v in ts]


def main():
    ap = parser(__doc__, out="gradient.json")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--order2", action="store_true",
                    help="also the gradient of max |z| (order-2 implicit derivatives)")
    args = ap.parse_args()

    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    import jaxgait
    from jaxgait import gait
    from jaxgait.running import default_params, running_model

    jaxgait.enable_compile_cache()
    load0 = os.getloadavg()
    params = default_params()
    model = running_model(params)
    names = tuple(n for n in model.param_names if n not in ("mu", "m_f"))
    theta_ct = 0.45
    sol = gait.find_cycle(model, params, theta_ct, progress=False)
    assert int(sol.status) == 0, jaxgait.status_word(int(sol.status))
    x_star = jnp.asarray(sol.state)
    g_star = jnp.asarray(sol.solved)
    theta0 = jnp.asarray([float(getattr(params, n)) for n in names] + [theta_ct])

    def at(theta):
        p = params
        for j, n in enumerate(names):
            p = model.set_param(p, n, theta[j])
        return p, theta[-1]

    def cycle(theta, order):
        p, th = at(theta)
        return gait.steady_cycle(model, p, th, guess=x_star, solved_guess=g_star,
                                 order=order)

    speed = jax.jit(lambda th: cycle(th, 1).stride.speed)
    grad_v = jax.jit(jax.grad(lambda th: cycle(th, 1).stride.speed))
    p_star = model.set_param(params, model.solved, g_star)
    sj = jax.jit(lambda x, p: gait.stride_and_jacobian(model, x, p))

    h = 1e-4 * np.maximum(1.0, np.abs(np.asarray(theta0)))
    thetas = np.concatenate([np.asarray(theta0) + np.diag(h), np.asarray(theta0) - np.diag(h)])

    def solve_one(th):
        p, pin = at(th)
        return gait.solve_cycle(model, x_star.at[model.pinned].set(pin), g_star, p)

    solve24 = jax.jit(jax.vmap(solve_one))

    rows = {}
    for key, fn, call in (
            ("grad_V", grad_v, lambda: grad_v(theta0)),
            ("cycle_V", speed, lambda: speed(theta0)),
            ("stride_and_jacobian", sj, lambda: sj(x_star, p_star)),
            ("fd_24_resolves", solve24, lambda: solve24(jnp.asarray(thetas)))):
        t = time.perf_counter()
        jax.block_until_ready(call())
        compile_s = time.perf_counter() - t
        med, all_t = _median_time(call, args.repeat)
        rows[key] = {"compile_and_first_call_s": compile_s, "median_s": med, "times_s": all_t}
        print(f"{key:22s} compile+first {compile_s:8.1f} s   median {med * 1e3:9.2f} ms",
              flush=True)

    g_ad = np.asarray(grad_v(theta0))
    fd_sol = solve24(jnp.asarray(thetas))
    st = np.asarray(fd_sol.status)
    v_fd = np.asarray(fd_sol.stride.speed)
    k = len(theta0)
    g_fd = (v_fd[:k] - v_fd[k:]) / (2 * h)
    err = np.abs(g_ad - g_fd) / np.maximum(1e-3, np.abs(g_fd))
    names_all = list(names) + ["theta_ct"]

    unit = rows["stride_and_jacobian"]["median_s"]
    ratios = {
        "grad_over_stride_and_jacobian": rows["grad_V"]["median_s"] / unit,
        "cycle_over_stride_and_jacobian": rows["cycle_V"]["median_s"] / unit,
        "derivative_part_over_stride_and_jacobian":
            (rows["grad_V"]["median_s"] - rows["cycle_V"]["median_s"]) / unit,
        "fd24_over_grad": rows["fd_24_resolves"]["median_s"] / rows["grad_V"]["median_s"],
    }
    print()
    print(f"{'parameter':10s} {'dV/dθ implicit':>16s} {'central FD':>16s} {'rel. diff':>10s}")
    for n, a, b, e in zip(names_all, g_ad, g_fd, err):
        print(f"{n:10s} {a:16.9e} {b:16.9e} {e:10.1e}")
    print()
    for key, v in ratios.items():
        print(f"{key:42s} {v:8.2f}")
    out = {
        "what": "grad of the speed V of the Table 1 biped's cycle (θ_CT = 0.45) w.r.t. 12 "
                "design parameters by implicit derivatives (gait.steady_cycle, order=1), vs "
                "one stride + Jacobian at the cycle and vs central FD of 24 re-solved cycles",
        "parameters": names_all,
        "times": rows, "ratios": ratios,
        "grad_implicit": g_ad.tolist(), "grad_fd": g_fd.tolist(),
        "fd_step": h.tolist(), "fd_statuses": [jaxgait.status_word(int(s)) for s in st],
        "max_rel_diff": float(np.max(err)),
        "load_average_before": list(load0), "load_average_after": list(os.getloadavg()),
    }
    if args.order2:
        grad_z = jax.jit(jax.grad(lambda th: cycle(th, 2).modes.max_magnitude))
        t = time.perf_counter()
        gz = np.asarray(grad_z(theta0))
        compile_s = time.perf_counter() - t
        med, _ = _median_time(lambda: grad_z(theta0), max(1, args.repeat // 2))
        z_fd = np.asarray(fd_sol.modes.max_magnitude)
        gz_fd = (z_fd[:k] - z_fd[k:]) / (2 * h)
        ez = np.abs(gz - gz_fd) / np.maximum(1e-3, np.abs(gz_fd))
        print()
        print(f"{'parameter':10s} {'d|z|/dθ implicit':>16s} {'central FD':>16s} {'rel. diff':>10s}")
        for n, a, b, e in zip(names_all, gz, gz_fd, ez):
            print(f"{n:10s} {a:16.9e} {b:16.9e} {e:10.1e}")
        print(f"grad max|z| (order 2): compile+first {compile_s:.1f} s, median "
              f"{med * 1e3:.2f} ms = {med / unit:.2f} stride+Jacobian")
        out["order2_max_abs_z"] = {"grad_implicit": gz.tolist(), "grad_fd": gz_fd.tolist(),
                                   "max_rel_diff": float(np.max(ez)),
                                   "compile_and_first_call_s": compile_s, "median_s": med,
                                   "over_stride_and_jacobian": med / unit}
    print(f"\nload average before {load0}, after {os.getloadavg()}")
    write_result(args.out, out)


if __name__ == "__main__":
    main()
