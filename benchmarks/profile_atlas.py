"""Where the multilevel atlas's time goes: per level (points, seconds, Newton trials, trials
per second), compilations during the timed run, and the host-side pieces (chunk writes,
finishing, guesses' lookups), then the trials by status and by start.

Usage: ``PYTHONPATH=. python benchmarks/profile_atlas.py [N] [--predictor cubic|linear]
[--no-stop-hopeless]`` (default N = 100: the 100 × 100 atlas, default runner, K_hip ∈
[0.05, 0.5] × θ_CT ∈ [0.3, 0.7]).  A compile run on a 12 × 12 sub-grid first (untimed), as
``bench_sweep.py --study atlas``.  Wrapped pieces run on other threads in part (the writer
thread, the queue's finisher on the calling thread while the workers step), so their
seconds overlap the levels'.  Prints the table and appends it to
``benchmarks/results/atlas_profile.json`` under a key naming the options.
"""
from __future__ import annotations

import collections
import json
import os
import pathlib
import tempfile
import time

import numpy as np

import jaxgait
from jaxgait import running, status_word, sweep
from _harness import parser, write_result

# instrumentation: the profile times private pieces of the queue, the sweep's job and its
# store by wrapping them (no public hooks exist; see tests/test_source_structure.py)
from jaxgait.gait import _queue
from jaxgait.sweep import _job, _store


def ceiling(model, params, K, T, trials, points, lanes=64, n=2048, seed=0):
    """The raw throughput of whole Newton trials: ``jit(vmap(newton_step))`` (stride +
    Jacobian + Newton update, no phase split, no pool) at ``lanes`` lanes, from the default
    guesses at ``n`` random points of the atlas (seeded), two trials per batch, on one thread
    and on two threads (XLA releases the GIL), after compiling it; and the floor it implies:
    ``trials`` (the atlas's count) over the two-thread rate, and ``points`` × 2 trials
    (a guess within 1e-10 still needs one trial to show it, and a point from any
    other guess at least two) over it."""
    import threading

    import jax
    import jax.numpy as jnp

    from jaxgait.gait import NewtonOptions
    from jaxgait.gait import newton_init, newton_step

    rng = np.random.default_rng(seed)
    kh, th = rng.choice(K, n), rng.choice(T, n)
    P = jax.tree.map(lambda v: np.full(n, v, np.float64), params)
    P = model.set_param(P, "K_hip", kh)
    g0, s0 = jax.vmap(model.default_guess)(jax.tree.map(jnp.asarray, P), jnp.asarray(th))
    g0 = np.array(g0)
    g0[:, model.pinned] = th
    C = jax.jit(jax.vmap(lambda x, s, p: newton_init(model, x, s, p)))(g0, s0, P)
    newton = NewtonOptions()
    f = jax.jit(jax.vmap(lambda c, p: newton_step(model, c, p, newton)))
    batches = [jax.tree.map(lambda v, i=i: np.asarray(v)[i * lanes:(i + 1) * lanes], (C, P))
               for i in range(n // lanes)]
    t0 = time.perf_counter()
    jax.block_until_ready(f(*batches[0]))
    t_compile = time.perf_counter() - t0

    def runner(bs):
        for c, p in bs:
            jax.block_until_ready(f(f(c, p), p))

    out = {"lanes": lanes, "problems": n, "compile_s": round(t_compile, 1),
           "load_1_5_15_before": list(np.round(os.getloadavg(), 2))}
    for k in (1, 2):
        ths = [threading.Thread(target=runner, args=(batches[j::k],)) for j in range(k)]
        t0 = time.perf_counter()
        for t in ths:
            t.start()
        for t in ths:
            t.join()
        out[f"trials_per_s_{k}_thread" + ("s" if k > 1 else "")] = round(
            2 * n / (time.perf_counter() - t0), 1)
    rate = out["trials_per_s_2_threads"]
    out["load_1_5_15_after"] = list(np.round(os.getloadavg(), 2))
    out["floor_s_for_the_atlas_trials"] = round(trials / rate, 1)
    out["floor_s_at_2_trials_per_point"] = round(2 * points / rate, 1)
    return out


def main():
    ap = parser(__doc__, out="atlas_profile.json", out_help="default: results/atlas_profile.json; "
                "the profile is added to the file's under a key naming the options")
    ap.add_argument("n", type=int, nargs="?", default=100)
    ap.add_argument("--predictor", default="cubic", choices=("cubic", "linear"))
    ap.add_argument("--no-stop-hopeless", action="store_true")
    ap.add_argument("--stop-hopeless", default=None, choices=("propagate",),
                    help="stop_hopeless='propagate' instead of True")
    ap.add_argument("--no-ceiling", action="store_true",
                    help="skip the raw whole-trial kernel throughput")
    a = ap.parse_args()
    jaxgait.enable_compile_cache()
    secs, calls = collections.defaultdict(float), collections.Counter()

    def wrap(owner, name, key):
        f = getattr(owner, name)

        def timed(*args, **kw):
            t0 = time.perf_counter()
            try:
                return f(*args, **kw)
            finally:
                secs[key] += time.perf_counter() - t0
                calls[key] += 1
        setattr(owner, name, timed)

    wrap(_store, "write_chunk", "chunk writes (writer thread)")
    wrap(_store, "write_chunks", "chunk writes, several at once (writer thread)")
    wrap(_store, "read_points", "store reads (guesses)")
    wrap(_job._Job, "_lookup", "guess lookups")
    wrap(_job._Job, "_nearest", "nearest-point fallback")
    wrap(_job, "_scalar_outputs", "scalar outputs")
    wrap(_queue._Finisher, "run", "finishing (eigenvalues, outputs; calling thread)")
    compiles = []
    get = _queue.EXECUTABLES.get

    def counted(name, lanes, model, newton, example, phases=None, on_compile=None,
                solve_lanes=None):
        n = len(_queue.EXECUTABLES._cache)
        t0 = time.perf_counter()
        r = get(name, lanes, model, newton, example, phases, on_compile, solve_lanes)
        if len(_queue.EXECUTABLES._cache) > n:
            compiles.append({"piece": name, "lanes": lanes, "phases": phases,
                             "seconds": round(time.perf_counter() - t0, 2)})
        return r
    _queue.EXECUTABLES.get = counted
    levels = []
    solve = _job._solve_queue

    def per_level(model, params, pv, guess, solved_guess, kw, partial, warm=None):
        t0 = time.perf_counter()
        res = solve(model, params, pv, guess, solved_guess, kw, partial, warm)
        dt = time.perf_counter() - t0
        it = np.asarray(res.solution.iterations)
        levels.append({"points": len(guess), "seconds": round(dt, 2), "trials": int(it.sum()),
                       "trials_per_s": round(float(it.sum()) / dt, 1)})
        return res
    _job._solve_queue = per_level

    model, params = running.running_model(), running.default_params()
    n = a.n
    K, T = np.linspace(0.05, 0.5, n), np.linspace(0.3, 0.7, n)
    opts = {"predictor": a.predictor,
            "stop_hopeless": a.stop_hopeless or not a.no_stop_hopeless}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        s = max(1, n // 12)
        sweep.run_sweep(model, params, sweep.grid(K_hip=K[::s][:12], theta_ct=T[::s][:12]),
                        os.path.join(tmp, "c.zarr"), coarse=4, progress=False, **opts)
        t_compile = time.perf_counter() - t0
        first = list(compiles)
        compiles.clear(), levels.clear(), secs.clear(), calls.clear()
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        ds = sweep.run_sweep(model, params, sweep.grid(K_hip=K, theta_ct=T),
                             os.path.join(tmp, "w.zarr"), progress=False, **opts)
        total = time.perf_counter() - t0
        load1 = os.getloadavg()
    it, st, sd = (ds.iterations.values.ravel(), ds.status.values.ravel(),
                  ds.start.values.ravel())
    res = {"grid": f"{n} x {n}", **opts, "compile_run_s": round(t_compile, 1),
           "compiles_in_compile_run": first, "compiles_in_timed_run": compiles,
           "total_s": round(total, 2), "load_1_5_15": [list(np.round(load0, 2)),
                                                       list(np.round(load1, 2))],
           "levels": levels, "levels_s": round(sum(v["seconds"] for v in levels), 2),
           "outside_levels_s": round(total - sum(v["seconds"] for v in levels), 2),
           "host_pieces_s": {k: {"seconds": round(v, 2), "calls": calls[k]}
                             for k, v in secs.items()},
           "trials_per_point": round(float(it.mean()), 3), "trials_total": int(it.sum()),
           "by_status": {status_word(int(c)): {"points": int(np.sum(st == c)),
                                               "trials": int(it[st == c].sum())}
                         for c in np.unique(st)},
           "by_start": {sweep.START_NAMES[k]: {"points": int(np.sum(sd == k)),
                                               "trials": int(it[sd == k].sum())}
                        for k in np.unique(sd)}}
    if not a.no_ceiling:
        res["ceiling"] = ceiling(model, params, K, T, res["trials_total"], n * n)
    print(json.dumps(res, indent=1))
    out = pathlib.Path(a.out)
    allres = json.loads(out.read_text()) if out.exists() else {}
    key = f"{n}x{n}_{a.predictor}" + {True: "", False: "_no_stop_hopeless"}.get(
        opts["stop_hopeless"], f"_stop_hopeless_{opts['stop_hopeless']}")
    allres[key] = res
    allres.pop("meta", None)  # (this run's: write_result's)
    write_result(out, allres, indent=1)


if __name__ == "__main__":
    main()
