"""Root-locus benchmarks for the running biped (continuation on the steady-cycle equations).

1. A 200-point root locus of the default biped versus K_hip (trace_family, eigenvalues and
   tracked modes at every point).
2. 100 short θ_CT branches (different starting θ_CT) traced together with
   ``continuation.trace_batch`` versus the same branches traced one at a time with
   ``continuation.trace`` — same problem, same settings, results compared.

Prints a table and writes ``benchmarks/results/locus.json`` (or ``--out``).  Compile time is
reported separately (first calls: the whole batch once, one branch once) from the warm runs.
``--quick`` uses 20 branches and 50 points; ``--rounds N`` repeats the (batched, one at a
time) pair N times, each with the 1-minute load average beside it (the machine may be
shared); ``--workers W[,W2...]`` is ``trace_batch``'s (several: each timed in every round,
and each in the first calls); ``--no-locus`` skips part 1; ``--compile-cache DIR``
turns on JAX's persistent compilation cache there (first calls only get cheaper).
"""
from __future__ import annotations

import os
import time

import numpy as np
from _harness import parser, write_result


def main():
    ap = parser(__doc__, out="locus.json")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--workers", default=None, help="trace_batch's workers, e.g. 2 or 1,2")
    ap.add_argument("--no-locus", action="store_true")
    ap.add_argument("--compile-cache", default=None, metavar="DIR")
    a = ap.parse_args()
    import continuation
    import jaxgait
    from jaxgait.running import family_problem, find_cycle, trace_family

    if a.compile_cache:
        jaxgait.enable_compile_cache(a.compile_cache)
    workers = [None] if a.workers is None else [int(w) for w in a.workers.split(",")]
    n_points = 50 if a.quick else 200
    n_branch = 20 if a.quick else 100
    rows = []
    out = {}
    if not a.no_locus:
        kw_locus = dict(max_steps=n_points, ds=0.45 / n_points, ds_max=0.45 / n_points)
        t = time.perf_counter()
        fam = trace_family("K_hip", 0.05, 0.5, **kw_locus)
        t_first = time.perf_counter() - t
        t = time.perf_counter()
        fam = trace_family("K_hip", 0.05, 0.5, **kw_locus)
        t_warm = time.perf_counter() - t
        rows.append(("root locus vs K_hip", len(fam.p), t_first, t_warm))
        out["root_locus"] = {"points": int(len(fam.p)), "first_call_s": t_first,
                             "warm_s": t_warm, "ms_per_point_warm": 1e3 * t_warm / len(fam.p)}

    thetas = np.linspace(0.42, 0.52, n_branch)
    cyc = find_cycle(theta_ct=thetas)
    ok = np.asarray(cyc.status) == 0
    thetas = thetas[ok]
    u0s = np.concatenate([np.asarray(cyc.state)[ok, 1:], np.asarray(cyc.gamma)[ok, None]], axis=1)
    F, args = family_problem("theta_ct")
    kw = dict(p_min=0.3, p_max=0.7, args=args,
              options=continuation.ContinuationOptions(ds=0.02, max_steps=5))
    # first calls compile: the batch's programs for every lane count the timed run uses (the
    # whole batch: a smaller one would leave some to compile inside the timed run), one branch's
    t = time.perf_counter()
    for w in workers:  # (each workers value runs its own lane counts)
        continuation.trace_batch(F, u0s, thetas, workers=w, **kw)
    t_batch_first = time.perf_counter() - t
    t = time.perf_counter()
    continuation.trace(F, u0s[0], thetas[0], **kw)
    t_single_first = time.perf_counter() - t
    runs = [r for _ in range(a.rounds)
            for r in _round(continuation, F, u0s, thetas, kw, workers)]

    print(f"{'benchmark':34s} {'points':>7s} {'first call s':>13s} {'warm s':>9s}")
    for name, n, t1, t2 in rows:
        print(f"{name:34s} {n:7d} {t1:13.1f} {t2:9.2f}")
    for r in runs:
        print(f"{len(thetas)} θ_CT branches × 5 steps: batched {r['batched_s']:.2f} s, one at a "
              f"time {r['one_at_a_time_s']:.2f} s, ratio {r['ratio']:.2f}×, max |Δu| = "
              f"{r['max_abs_difference']:.1e}, workers {r['workers']}, load "
              f"{r['load_1min_before']:.1f}")
    print(f"first calls: batched {t_batch_first:.1f} s, one branch {t_single_first:.1f} s")
    last = runs[-1]
    out["batch"] = {"branches": int(len(thetas)), "steps": 5, "workers": last["workers"],
                    "batched_s": last["batched_s"], "one_at_a_time_s": last["one_at_a_time_s"],
                    "ratio": last["ratio"], "rounds": runs,
                    "batched_first_call_s": t_batch_first,
                    "one_branch_first_call_s": t_single_first,
                    "max_abs_difference": max(r["max_abs_difference"] for r in runs)}
    out["note"] = "2-core CPU shared with other jobs; compile included only in first_call_s"
    write_result(a.out, out)


def _round(continuation, F, u0s, thetas, kw, workers) -> list[dict]:
    """One timed round: ``trace_batch`` with each of `workers`, then the branches one at a
    time; per workers value the times, their ratio, the 1-minute load average before and
    after, and the largest difference between batched and one-at-a-time branches."""
    load = os.getloadavg()[0]
    batched = []
    for w in workers:
        t = time.perf_counter()
        batch = continuation.trace_batch(F, u0s, thetas, workers=w, **kw)
        batched.append((w, time.perf_counter() - t, batch))
    t = time.perf_counter()
    single = [continuation.trace(F, u, p, **kw) for u, p in zip(u0s, thetas)]
    t_single = time.perf_counter() - t
    return [{"workers": w, "batched_s": t_b, "one_at_a_time_s": t_single,
             "ratio": t_single / t_b, "load_1min_before": load,
             "load_1min_after": os.getloadavg()[0],
             "max_abs_difference": max(float(np.max(np.abs(b.u - s.u)))
                                       for b, s in zip(batch, single)),
             "same_lengths": all(len(b) == len(s) for b, s in zip(batch, single))}
            for w, t_b, batch in batched]


if __name__ == "__main__":
    main()
