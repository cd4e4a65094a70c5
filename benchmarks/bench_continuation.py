"""Benchmark: 100 Bratu branches traced with ``trace_batch`` vs one at a time with ``trace``.

Problem: u'' + lam (1 + q) e^u = 0 on (0, 1), u(0) = u(1) = 0, N interior finite-difference
points; the 100 branches differ in q (fold at lam = 3.5097 / (1 + q) for N = 20).  Both runs are
timed after a warm-up call so that compilation is excluded (compile times reported separately).

Usage: ``python benchmarks/bench_continuation.py [--branches 100] [--n 20] [--steps 40]``.
Writes ``benchmarks/results/continuation.json``.
"""
from __future__ import annotations

import time

import jax.numpy as jnp
import numpy as np
from _harness import parser, write_result

import continuation as cont


def make_bratu(n: int):
    h = 1.0 / (n + 1)

    def bratu(u, lam, q):
        up = jnp.concatenate([u[1:], jnp.zeros(1)])
        um = jnp.concatenate([jnp.zeros(1), u[:-1]])
        return (up - 2.0 * u + um) / h**2 + lam * (1.0 + q) * jnp.exp(u)

    return bratu


def main() -> None:
    ap = parser(__doc__, out="continuation.json")
    ap.add_argument("--branches", type=int, default=100)
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--steps", type=int, default=40)
    a = ap.parse_args()

    f = make_bratu(a.n)
    qs = np.linspace(0.0, 1.0, a.branches)
    u0s = np.zeros((a.branches, a.n))
    p0s = np.full(a.branches, 0.1)
    kw = dict(p_min=-1.0, p_max=5.0,
              options=cont.ContinuationOptions(ds=0.3, max_steps=a.steps, ds_max=1.0))

    t0 = time.perf_counter()
    cont.trace_batch(f, u0s[:2], p0s[:2], q=qs[:2], **kw)  # compile the batched corrector (B=2)
    cont.trace(f, u0s[0], p0s[0], args=(qs[0],), **kw)  # compile the unbatched corrector
    t_warm_small = time.perf_counter() - t0

    t0 = time.perf_counter()
    cont.trace_batch(f, u0s, p0s, q=qs, **kw)  # compile for the full batch size
    t_compile_batch = time.perf_counter() - t0

    t0 = time.perf_counter()
    batched = cont.trace_batch(f, u0s, p0s, q=qs, **kw)
    t_batch = time.perf_counter() - t0

    t0 = time.perf_counter()
    serial = [cont.trace(f, u0s[i], p0s[i], args=(qs[i],), **kw) for i in range(a.branches)]
    t_serial = time.perf_counter() - t0

    max_diff = max(
        float(np.max(np.abs(b.x - s.x))) if len(b) == len(s) else float("inf")
        for b, s in zip(batched, serial)
    )
    folds = [b.special("fold")[0].p * (1 + q) for b, q in zip(batched, qs) if b.special("fold")]
    points = int(sum(len(b) for b in batched))
    result = {
        "problem": f"Bratu N={a.n}, {a.branches} branches (q in [0, 1]), max_steps={a.steps}",
        "points_total": points,
        "time_batch_s": t_batch,
        "time_serial_s": t_serial,
        "speedup": t_serial / t_batch,
        "compile_and_first_run_small_s": t_warm_small,
        "compile_and_first_run_batch_s": t_compile_batch,
        "max_abs_diff_batch_vs_serial": max_diff,
        "fold_lambda_times_1_plus_q_spread": float(np.ptp(folds)) if folds else None,
        "folds_found": len(folds),
    }
    print(f"{'method':<28}{'time [s]':>10}{'points/s':>12}")
    print(f"{'trace_batch (vmapped)':<28}{t_batch:>10.3f}{points / t_batch:>12.0f}")
    print(f"{'trace, one at a time':<28}{t_serial:>10.3f}{points / t_serial:>12.0f}")
    print(f"speed-up {result['speedup']:.2f}x; max |batch - serial| = {max_diff:.2e}; "
          f"folds found {len(folds)}/{a.branches}")
    write_result(a.out, result)


if __name__ == "__main__":
    main()
