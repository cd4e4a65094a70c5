"""Benchmark: a warm-started grid sweep vs cold (default guess) solves, running biped.

Grid: ``--n × --n`` over K_hip ∈ [0.05, 0.5] (first axis: the rows the warm start steps along)
× θ_CT ∈ [0.3, 0.7], the other parameters at Table 1.  Sweeps into zarr stores in a temporary
directory: a cold and a warm one first (they compile — a warm chunk is one row, so its lane
count differs; reported together as "with compile"), then the cold one again (timed; chunks
of ``--chunk``) and the warm-started one (timed; chunks of one row).  Reported: Newton trials
(stride + Jacobian evaluations) per point, statuses, wall time, and the agreement of the warm
grid with the cold point-by-point solves (max |Δstate| over the points both converged;
points where they differ by more than 1e-8 are counted as another cycle found by the warm
start).

Usage: ``python benchmarks/bench_sweep.py [--n 20] [--chunk 64] [--driver queue]``.
Writes ``benchmarks/results/sweep.json`` (``--out``).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import tempfile
import time

import numpy as np

import jaxgait
from jaxgait import running, status_word, sweep


def _summary(ds, seconds):
    it = ds.iterations.values.ravel()
    st = ds.status.values.ravel()
    words = {}
    for c in np.unique(st):
        words[status_word(int(c))] = int(np.sum(st == c))
    starts = {sweep.START_NAMES[k]: int(np.sum(ds.start.values == k))
              for k in range(len(sweep.START_NAMES)) if np.any(ds.start.values == k)}
    return {"seconds": round(seconds, 3), "points_per_second": round(it.size / seconds, 1),
            "trials_total": int(it.sum()), "trials_per_point": round(float(it.mean()), 3),
            "trials_median": float(np.median(it)), "statuses": words, "starts": starts}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="grid points per axis")
    ap.add_argument("--chunk", type=int, default=64, help="sweep chunk size (capped at a row)")
    ap.add_argument("--driver", default="queue", choices=("queue", "while"))
    ap.add_argument("--out", default=str(pathlib.Path(__file__).parent / "results"
                                         / "sweep.json"))
    a = ap.parse_args()
    jaxgait.enable_compile_cache()
    model, params = running.running_model(), running.default_params()
    d = sweep.grid(K_hip=np.linspace(0.05, 0.5, a.n), theta_ct=np.linspace(0.3, 0.7, a.n))
    kw = dict(chunk_size=a.chunk, driver=a.driver, progress=False)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()  # compiles (cold chunks and warm chunks have other lanes)
        sweep.run_sweep(model, params, d, os.path.join(tmp, "compile.zarr"), warm_start=False,
                        **kw)
        sweep.run_sweep(model, params, d, os.path.join(tmp, "compile-warm.zarr"), **kw)
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        cold = sweep.run_sweep(model, params, d, os.path.join(tmp, "cold.zarr"),
                               warm_start=False, **kw)
        t_cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = sweep.run_sweep(model, params, d, os.path.join(tmp, "warm.zarr"), **kw)
        t_warm = time.perf_counter() - t0
    both = (cold.status.values == 0) & (warm.status.values == 0)
    dx = np.max(np.abs(warm.state.values - cold.state.values), axis=-1)
    other = int(np.sum(both & (dx > 1e-8)))
    agree = float(np.max(dx[both & (dx <= 1e-8)])) if np.any(both & (dx <= 1e-8)) else None
    res = {
        "grid": f"{a.n} x {a.n}: K_hip in [0.05, 0.5] (rows) x theta_ct in [0.3, 0.7]",
        "driver": a.driver, "chunk_cold": a.chunk, "chunk_warm": min(a.chunk, a.n),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "first_cold_and_warm_sweeps_with_compile_s": round(t_first, 2),
        "cold": _summary(cold, t_cold), "warm": _summary(warm, t_warm),
        "points_both_converged": int(both.sum()),
        "max_state_difference_same_cycle": agree,
        "points_where_warm_found_another_cycle": other,
    }
    res["trial_ratio_cold_over_warm"] = round(res["cold"]["trials_total"]
                                              / res["warm"]["trials_total"], 3)
    print(f"{res['grid']}, driver {a.driver}, chunks cold {a.chunk} / warm {min(a.chunk, a.n)}"
          f" (first cold + warm sweeps incl. compile {t_first:.1f} s)")
    print(f"{'':6} {'time s':>8} {'pts/s':>8} {'trials/pt':>10} {'median':>7}  statuses")
    for k in ("cold", "warm"):
        s = res[k]
        print(f"{k:6} {s['seconds']:8.2f} {s['points_per_second']:8.1f} "
              f"{s['trials_per_point']:10.2f} {s['trials_median']:7.1f}  {s['statuses']}")
    print(f"warm starts: {res['warm']['starts']}")
    print(f"trials cold / warm = {res['trial_ratio_cold_over_warm']}; both converged at "
          f"{res['points_both_converged']} points, same cycle to {agree}, another cycle at "
          f"{other}")
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
