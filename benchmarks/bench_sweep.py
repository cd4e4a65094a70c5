"""Benchmarks of jaxgait.sweep: warm-started grids (the atlas), the stall test, chunk sizes,
Dask workers and a 10⁶-point store.

``--study grid`` (default) — a warm-started grid sweep vs cold (default guess) solves, running
biped.  Grid: ``--n × --n`` over K_hip ∈ [0.05, 0.5] (first axis: the rows the warm start
steps along) × θ_CT ∈ [0.3, 0.7], the other parameters at Table 1.  Sweeps into zarr stores
in a temporary directory: a cold and a warm one of 3 rows first (they compile — a warm chunk
is one row, so its lane count differs; reported together as "with compile"), then the cold
one (timed; chunks of ``--chunk``) and the warm-started one (timed; chunks of one row).
Reported: Newton trials (stride + Jacobian evaluations) per point, statuses, wall time, and
the agreement of the warm grid with the cold point-by-point solves (max |Δstate| over the
points both converged; points where they differ by more than 1e-8 are counted as another
cycle found by the warm start).  Then ``--check`` (50) random grid points of the warm grid against independent solves: one
``find_cycle`` per point from the default guess (same cycle: max |Δstate| ≤ 1e-8, else
counted as another family) and the stride map evaluated at the warm cycle.

``--study stall`` — a trace of ``--stall-n`` random runners' Newton trials (best residual
after each) and what stall rules would save and lose (:func:`stall_analysis`).
``--study chunks`` — cold throughput vs ``--chunks`` on ``--points`` random runners.
``--study dask`` — throughput vs ``--workers`` Dask workers (embedded LocalCluster).
``--study million`` — a 10⁶-point sweep of a toy map: peak RSS vs the store's size.
``--study atlas`` — the multilevel warm-started atlas (``--n``, ``--coarse``) against cold
solves of the same points, with the ``--check`` random-point comparison (:func:`study_atlas`).
``--study devices`` — ``driver="sharded"`` throughput vs ``--devices`` forced host devices.
``--study restarts`` — the atlas's restart policies (``--policies``) on the same points, and
why its warm starts fail (:func:`study_restarts`).

Usage: ``python benchmarks/bench_sweep.py [--study grid --n 100] [--study stall] ...`` (from a
checkout other than the installed one, with ``PYTHONPATH=.``: the script's folder, not the
checkout, is first on ``sys.path``).
Each study's results go under ``studies`` in ``benchmarks/results/sweep.json`` (``--out``;
the other studies in the file are kept).
"""
from __future__ import annotations

import collections
import json
import os
import pathlib
import platform
import tempfile
import time

import numpy as np

import jaxgait
from jaxgait import running, status_word, sweep
from jaxgait.sweep import CONVERGED
from _harness import parser, write_result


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


def study_grid(a) -> dict:
    model, params = running.running_model(), running.default_params()
    d = sweep.grid(K_hip=np.linspace(0.05, 0.5, a.n), theta_ct=np.linspace(0.3, 0.7, a.n))
    kw = dict(chunk_size=a.chunk, driver=a.driver, progress=False)
    # the compile runs: 3 rows of the same θ_CT axis (chunks of the same lanes as below)
    dc = sweep.grid(K_hip=np.linspace(0.05, 0.5, a.n)[:3], theta_ct=np.linspace(0.3, 0.7, a.n))
    # the cold sweep on every --cold-every-th row only (the same points in the comparison)
    rows = slice(None, None, a.cold_every)
    dcold = sweep.grid(K_hip=np.linspace(0.05, 0.5, a.n)[rows],
                       theta_ct=np.linspace(0.3, 0.7, a.n))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()  # compiles (cold chunks and warm chunks have other lanes)
        sweep.run_sweep(model, params, dc, os.path.join(tmp, "compile.zarr"), warm_start=False,
                        **kw)
        sweep.run_sweep(model, params, dc, os.path.join(tmp, "compile-warm.zarr"),
                        warm_start="rows", **kw)
        t_first = time.perf_counter() - t0
        print(f"compile runs: {t_first:.1f} s", flush=True)
        t0 = time.perf_counter()
        cold = sweep.run_sweep(model, params, dcold, os.path.join(tmp, "cold.zarr"),
                               warm_start=False, **kw)
        t_cold = time.perf_counter() - t0
        print(f"cold sweep: {t_cold:.1f} s", flush=True)
        t0 = time.perf_counter()
        warm = sweep.run_sweep(model, params, d, os.path.join(tmp, "warm.zarr"),
                               warm_start="rows", **kw)
        t_warm = time.perf_counter() - t0
    warm_full = warm
    warm = warm.isel(K_hip=rows)
    both = (cold.status.values == 0) & (warm.status.values == 0)
    dx = np.max(np.abs(warm.state.values - cold.state.values), axis=-1)
    other = int(np.sum(both & (dx > 1e-8)))
    agree = float(np.max(dx[both & (dx <= 1e-8)])) if np.any(both & (dx <= 1e-8)) else None
    res = {
        "grid": f"{a.n} x {a.n}: K_hip in [0.05, 0.5] (rows) x theta_ct in [0.3, 0.7]",
        "driver": a.driver, "chunk_cold": a.chunk, "chunk_warm": min(a.chunk, a.n),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "compile_runs_s (3 rows cold + 3 rows warm, with compilation)": round(t_first, 2),
        "cold_rows": f"every {a.cold_every}. row ({dcold.shape[0]} of {a.n})",
        "cold": _summary(cold, t_cold), "warm_full_grid": _summary(warm_full, t_warm),
        "warm": _summary(warm, t_warm * warm.status.size / warm_full.status.size),
        "points_both_converged": int(both.sum()),
        "max_state_difference_same_cycle": agree,
        "points_where_warm_found_another_cycle": other,
    }
    res["trial_ratio_cold_over_warm"] = round(res["cold"]["trials_total"]
                                              / res["warm"]["trials_total"], 3)
    print(f"{res['grid']}, driver {a.driver}, chunks cold {a.chunk} / warm {min(a.chunk, a.n)}"
          f" (3-row cold + warm sweeps incl. compile {t_first:.1f} s)")
    print(f"{'':6} {'time s':>8} {'pts/s':>8} {'trials/pt':>10} {'median':>7}  statuses")
    for k in ("cold", "warm"):
        s = res[k]
        print(f"{k:6} {s['seconds']:8.2f} {s['points_per_second']:8.1f} "
              f"{s['trials_per_point']:10.2f} {s['trials_median']:7.1f}  {s['statuses']}")
    print(f"warm starts: {res['warm']['starts']}")
    print(f"trials cold / warm = {res['trial_ratio_cold_over_warm']}; both converged at "
          f"{res['points_both_converged']} points, same cycle to {agree}, another cycle at "
          f"{other}")
    print(f"warm, the whole grid: {res['warm_full_grid']}")
    res["random_point_check"] = _check_points(model, params, warm_full, a.check, a.seed)
    c = res["random_point_check"]
    print(f"{c['points']} random grid points against point-by-point find_cycle (default "
          f"guess): same cycle to {c['max_state_difference_same_cycle']:.2g} at "
          f"{c['same_cycle']}, another family at {c['another_family']}, converged only warm "
          f"{c['converged_only_warm']}, only cold {c['converged_only_cold']}, neither "
          f"{c['neither']}; stride residual |S(x) − x| at the warm cycles ≤ "
          f"{c['max_stride_residual_warm']:.2g}")
    return res


def _check_flat(shape, n, seed):
    """The C-order indices of the ``n`` random grid points checked (seeded)."""
    return np.random.default_rng(seed).choice(int(np.prod(shape)), size=n, replace=False)


def _check_points(model, params, ds, n, seed, ref=None):
    """``n`` random points of the warm grid against independent solves: ``find_cycle`` from
    the default guess at each point (``ref``: those solves, already made, at the points
    :func:`_check_flat` picks), and the stride map itself evaluated at the warm cycle
    (|S(x) − x| must be at the Newton tolerance).  Same cycle: max |Δstate| ≤ 1e-8."""
    import jax

    from jaxgait.gait import find_cycle

    shape = ds.status.shape
    flat = _check_flat(shape, n, seed)
    ij = np.unravel_index(flat, shape)
    names = list(ds.status.dims)
    vals = {k: np.asarray(ds[k].values)[i] for k, i in zip(names, ij)}
    p = jax.tree.map(lambda v: np.full(n, v, np.float64), params)
    pinned = None
    for k, v in vals.items():
        if k == model.pinned_name:
            pinned = v
        else:
            p = model.set_param(p, k, v)
    if ref is None:
        ref = find_cycle(model, p, pinned, progress=False)
    st_w = ds.status.values[ij]
    x_w = ds.state.values[ij]
    g_w = ds[model.solved].values[ij]
    conv = list(CONVERGED)
    cw, cc = np.isin(st_w, conv), np.isin(np.asarray(ref.status), conv)
    dx = np.max(np.abs(x_w - np.asarray(ref.state)), axis=1)
    same = cw & cc & (dx <= 1e-8)
    # the stride at the warm cycle, with its solved parameter (independent of the sweep)
    pw = model.set_param(p, model.solved, np.where(cw, g_w, 0.0))
    xs = np.where(cw[:, None], x_w, np.asarray(ref.state))
    xn, _, _ = jax.vmap(model.stride)(xs, jax.tree.map(np.asarray, pw))
    resid = np.max(np.abs(np.asarray(xn) - xs), axis=1)
    return {"points": n, "seed": seed, "same_cycle": int(same.sum()),
            "max_state_difference_same_cycle": float(dx[same].max()) if same.any() else None,
            "another_family": int(np.sum(cw & cc & ~same)),
            "another_family_max_state_difference": float(dx[cw & cc & ~same].max())
            if np.any(cw & cc & ~same) else None,
            "converged_only_warm": int(np.sum(cw & ~cc)),
            "converged_only_cold": int(np.sum(~cw & cc)), "neither": int(np.sum(~cw & ~cc)),
            "max_stride_residual_warm": float(resid[cw].max()) if cw.any() else None,
            "statuses_warm_where_cold_converged_only": [status_word(int(c)) for c in
                                                        st_w[~cw & cc]]}


def study_atlas(a) -> dict:
    """The multilevel warm-started atlas (``run_sweep``'s default on a grid) against cold
    solves of the same points in the same process.  Grid ``--n × --n`` over K_hip ∈
    [0.05, 0.5] × θ_CT ∈ [0.3, 0.7], coarse level every ``--coarse``-th index.

    1. Compile run: the multilevel sweep of a 12 × 12 sub-grid (coarse 4) — the same
       executables (64- and 8-lane queue calls) as everything after it.
    2. Warm (timed): the whole grid, multilevel.
    3. Cold (timed): one ``find_cycle`` batch (work-queue driver, 64 lanes, default guess:
       every point independent) on every ``--cold-every``-th K_hip row plus the ``--check``
       random grid points; Newton trials per point compared on these points.
    4. The ``--check`` points: warm cycle against the cold solve (same cycle: max |Δstate| ≤
       1e-8, else counted as another family), and |S(x) − x| at the warm cycles.
    """
    import jax

    from jaxgait.gait import find_cycle

    model, params = running.running_model(), running.default_params()
    K, T = np.linspace(0.05, 0.5, a.n), np.linspace(0.3, 0.7, a.n)
    d = sweep.grid(K_hip=K, theta_ct=T)
    load = {"before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sweep.run_sweep(model, params, sweep.grid(K_hip=K[::max(1, a.n // 12)][:12],
                                                  theta_ct=T[::max(1, a.n // 12)][:12]),
                        os.path.join(tmp, "compile.zarr"), coarse=4, progress=False,
                        predictor=a.predictor)
        t_compile = time.perf_counter() - t0
        print(f"compile run: {t_compile:.1f} s (load {os.getloadavg()[0]:.1f})", flush=True)
        load["warm_start"] = os.getloadavg()
        t0 = time.perf_counter()
        warm = sweep.run_sweep(model, params, d, os.path.join(tmp, "warm.zarr"),
                               coarse=a.coarse, progress=False, predictor=a.predictor)
        t_warm = time.perf_counter() - t0
        load["warm_end"] = os.getloadavg()
        print(f"warm (multilevel): {t_warm:.1f} s (load {load['warm_end'][0]:.1f})", flush=True)
    shape = warm.status.shape
    rows = np.zeros(shape, bool)
    rows[::a.cold_every] = True
    flat = np.unique(np.concatenate([np.flatnonzero(rows.ravel()),
                                     _check_flat(shape, a.check, a.seed)]))
    i, j = np.unravel_index(flat, shape)
    p = jax.tree.map(lambda v: np.full(len(flat), v, np.float64), params)
    p = model.set_param(p, "K_hip", K[i])
    load["cold_start"] = os.getloadavg()
    t0 = time.perf_counter()
    cold = find_cycle(model, p, T[j], chunk_size=64, progress=False)
    t_cold = time.perf_counter() - t0
    load["cold_end"] = os.getloadavg()
    print(f"cold: {len(flat)} points in {t_cold:.1f} s (load {load['cold_end'][0]:.1f})",
          flush=True)
    it_w = warm.iterations.values.ravel()
    it_c = np.asarray(cold.iterations)
    st_c = np.asarray(cold.status)
    starts = {sweep.START_NAMES[k]: {"points": int(np.sum(warm.start.values == k)),
                                     "trials_per_point": round(float(
                                         warm.iterations.values[warm.start.values == k].mean()),
                                         3)}
              for k in range(len(sweep.START_NAMES)) if np.any(warm.start.values == k)}
    res = {
        "grid": f"{a.n} x {a.n}: K_hip in [0.05, 0.5] x theta_ct in [0.3, 0.7]",
        "coarse": a.coarse, "predictor": a.predictor,
        "machine": f"{platform.processor() or platform.machine()}, "
                   f"{os.cpu_count()} cores (shared)",
        "load_average_1_5_15": {k: [round(x, 2) for x in v] for k, v in load.items()},
        "compile_run_s": round(t_compile, 2),
        "warm": _summary(warm, t_warm), "warm_starts": starts,
        "cold": {"points": int(len(flat)), "seconds": round(t_cold, 3),
                 "points_per_second": round(len(flat) / t_cold, 1),
                 "trials_per_point": round(float(it_c.mean()), 3),
                 "converged": int(np.isin(st_c, CONVERGED).sum())},
        "warm_on_the_cold_points": {
            "trials_per_point": round(float(it_w[flat].mean()), 3),
            "converged": int(np.isin(warm.status.values.ravel()[flat], CONVERGED).sum())},
    }
    res["trial_ratio_cold_over_warm_same_points"] = round(
        float(it_c.mean() / it_w[flat].mean()), 3)
    res["trial_ratio_cold_over_warm_whole_grid"] = round(float(it_c.mean() / it_w.mean()), 3)
    res["cold_time_for_the_whole_grid_estimated_s"] = round(t_cold * it_w.size / len(flat), 1)
    both = np.isin(st_c, CONVERGED) & np.isin(warm.status.values.ravel()[flat], CONVERGED)
    dx = np.max(np.abs(warm.state.values.reshape(-1, model.state_size)[flat]
                       - np.asarray(cold.state)), axis=1)
    res["same_points_both_converged"] = int(both.sum())
    res["same_points_another_cycle"] = int(np.sum(both & (dx > 1e-8)))
    sel = np.searchsorted(flat, _check_flat(shape, a.check, a.seed))
    ref = jax.tree.map(lambda v: np.asarray(v)[sel], cold)
    res["random_point_check"] = _check_points(model, params, warm, a.check, a.seed, ref=ref)
    c = res["random_point_check"]
    w, cs = res["warm"], res["cold"]
    print(f"{res['grid']}, coarse {a.coarse}, predictor {a.predictor}")
    print(f"warm: {w['seconds']:.1f} s, {w['points_per_second']:.0f} points/s, "
          f"{w['trials_per_point']:.2f} trials/point; statuses {w['statuses']}")
    print(f"cold: {cs['points']} points, {cs['seconds']:.1f} s, {cs['points_per_second']:.0f} "
          f"points/s, {cs['trials_per_point']:.2f} trials/point (warm on the same points: "
          f"{res['warm_on_the_cold_points']['trials_per_point']:.2f}; ratio "
          f"{res['trial_ratio_cold_over_warm_same_points']})")
    print(f"starts: {starts}")
    print(f"{c['points']} random points against find_cycle: same cycle at {c['same_cycle']} "
          f"(to {c['max_state_difference_same_cycle']}), another family {c['another_family']},"
          f" only warm {c['converged_only_warm']}, only cold {c['converged_only_cold']}, "
          f"neither {c['neither']}; |S(x) − x| at warm cycles ≤ {c['max_stride_residual_warm']}")
    print(f"load averages: {res['load_average_1_5_15']}")
    return res

POLICIES = {"default": {}, "warm_trials=4": {"warm_trials": 4},
            "warm_trials=3": {"warm_trials": 3},
            "warm_trials=8": {"warm_trials": 8}, "warm_trials=10": {"warm_trials": 10},
            "warm_trials=12": {"warm_trials": 12}, "warm_trials=16": {"warm_trials": 16},
            "warm_trials=25": {"warm_trials": 25},
            "propagate": {"stop_hopeless": "propagate"},
            "propagate, warm_trials=4": {"stop_hopeless": "propagate", "warm_trials": 4},
            "no stop_hopeless": {"stop_hopeless": False}}


def study_restarts(a) -> dict:
    """The atlas's restart policies on the same points: the ``--policies`` (names of
    :data:`POLICIES`: ``run_sweep`` keywords) each run on the ``--n × --n`` atlas after one
    compile run, against one cold reference (as ``--study atlas``: every ``--cold-every``-th
    K_hip row plus the ``--check`` points, one ``find_cycle`` batch from the default guess).
    Per policy: trials per point, trials warm vs cold on the reference points, cycles found,
    the cycles the cold reference finds that the atlas misses, the ``--check`` comparison,
    and for the warm starts solved again from the default guess: how the warm start ended
    (its statuses, its trials), whether the retry converged, and how far its cycle lies from
    the warm guess (max |Δ| over the free state and γ)."""
    import jax

    from jaxgait.gait import find_cycle
    # instrumentation: every warm-started pool the sweep's job solves, captured by wrapping the
    # job's private pool call (no public hook exists; see tests/test_source_structure.py)
    from jaxgait.sweep import _job

    model, params = running.running_model(), running.default_params()
    K, T = np.linspace(0.05, 0.5, a.n), np.linspace(0.3, 0.7, a.n)
    d = sweep.grid(K_hip=K, theta_ct=T)
    shape = d.shape
    calls = []
    solve = _job._solve_queue

    def capture(model_, p, pv, guess, sguess, kw, partial, warm=None):
        res = solve(model_, p, pv, guess, sguess, kw, partial, warm)
        if warm is not None and warm.guess is not None:
            i = np.searchsorted(K, np.asarray(p.K_hip))
            j = np.searchsorted(T, np.asarray(pv))
            xw, sw, use = warm.guess
            calls.append({"flat": np.ravel_multi_index((i, j), shape),
                          "x": np.asarray(xw), "s": np.asarray(sw),
                          "use": np.asarray(use), "restarted": res.restarted,
                          "warm_end": res.warm_end})
        return res
    _job._solve_queue = capture
    out = {"grid": f"{a.n} x {a.n}", "load_average_1_5_15": {}}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sweep.run_sweep(model, params, sweep.grid(K_hip=K[::max(1, a.n // 12)][:12],
                                                  theta_ct=T[::max(1, a.n // 12)][:12]),
                        os.path.join(tmp, "compile.zarr"), coarse=4, progress=False)
        out["compile_run_s"] = round(time.perf_counter() - t0, 1)
        rows = np.zeros(shape, bool)
        rows[::a.cold_every] = True
        flat = np.unique(np.concatenate([np.flatnonzero(rows.ravel()),
                                         _check_flat(shape, a.check, a.seed)]))
        i, j = np.unravel_index(flat, shape)
        pc = model.set_param(jax.tree.map(lambda v: np.full(len(flat), v, np.float64),
                                          params), "K_hip", K[i])
        out["load_average_1_5_15"]["cold_start"] = os.getloadavg()
        t0 = time.perf_counter()
        cold = find_cycle(model, pc, T[j], chunk_size=64, progress=False)
        it_c, st_c = np.asarray(cold.iterations), np.asarray(cold.status)
        cc = np.isin(st_c, CONVERGED)
        out["cold"] = {"points": int(len(flat)), "seconds": round(time.perf_counter() - t0, 1),
                       "trials_per_point": round(float(it_c.mean()), 3),
                       "converged": int(cc.sum())}
        sel = np.searchsorted(flat, _check_flat(shape, a.check, a.seed))
        ref = jax.tree.map(lambda v: np.asarray(v)[sel], cold)
        out["policies"] = {}
        for name in a.policies:
            kw = POLICIES[name]
            calls.clear()
            out["load_average_1_5_15"][name] = os.getloadavg()
            t0 = time.perf_counter()
            ds = sweep.run_sweep(model, params, d, os.path.join(tmp, f"{len(out['policies'])}"
                                                                     ".zarr"),
                                 progress=False, **kw)
            secs = time.perf_counter() - t0
            it = ds.iterations.values.ravel()
            st = ds.status.values.ravel()
            conv = np.isin(st, CONVERGED)
            x_all = np.concatenate([ds.state.values.reshape(-1, model.state_size),
                                    ds[model.solved].values.reshape(-1, 1)], 1)
            r = {"run_sweep": kw, "seconds": round(secs, 1),
                 "trials_per_point": round(float(it.mean()), 3),
                 "trials_total": int(it.sum()), "cycles": int(conv.sum()),
                 "same_points_warm_trials_per_point": round(float(it[flat].mean()), 3),
                 "ratio_cold_over_warm_same_points": round(float(it_c.mean()
                                                                 / it[flat].mean()), 3),
                 "same_points_cold_converged_warm_not": int(np.sum(cc & ~conv[flat])),
                 "same_points_warm_converged_cold_not": int(np.sum(~cc & conv[flat])),
                 "by_start": {sweep.START_NAMES[k]: {"points": int(np.sum(ds.start.values
                                                                           == k)),
                                                     "trials": int(it[ds.start.values.ravel()
                                                                      == k].sum())}
                              for k in np.unique(ds.start.values)}}
            # the warm starts solved again from the default guess
            fl = np.concatenate([c["flat"][c["restarted"]] for c in calls])
            xg = np.concatenate([np.concatenate([c["x"], c["s"][:, None]], 1)[c["restarted"]]
                                 for c in calls])
            we = np.concatenate([c["warm_end"][c["restarted"]] for c in calls])
            how = np.array(["not converged within warm_trials" if e[0] < 0 else
                            f"{status_word(int(e[0]))} / stride {status_word(int(e[1]))}"
                            for e in we], dtype=object)
            ended = collections.Counter(how)
            ok = conv[fl]
            dist = np.max(np.abs(xg - x_all[fl]), axis=1)
            retried_trials = it[fl]
            r["restarts"] = {
                "points": int(len(fl)), "trials": int(retried_trials.sum()),
                "warm_trials_spent": int(we[:, 2].sum()),
                "warm_start_ended": {h: {"points": int(m), "retry_converged":
                                         int(np.sum(ok[how == h])),
                                         "trials": int(it[fl][how == h].sum()),
                                         "warm_trials": int(we[how == h, 2].sum())}
                                     for h, m in ended.most_common()},
                "retry_converged": int(ok.sum()),
                "retry_trials_converged": int(retried_trials[ok].sum()),
                "retry_trials_failed": int(retried_trials[~ok].sum()),
                "retry_final_status": {status_word(int(c)): int(np.sum(st[fl] == c))
                                       for c in np.unique(st[fl])},
                "guess_to_retry_cycle_max_abs_quantiles_10_50_90": (
                    [float(q) for q in np.quantile(dist[ok], [0.1, 0.5, 0.9])]
                    if ok.any() else None),
                "retry_cycle_within_1e-2_of_guess": int(np.sum(ok & (dist < 1e-2))),
            }
            r["random_point_check"] = _check_points(model, params, ds, a.check, a.seed,
                                                    ref=ref)
            out["policies"][name] = r
            c = r["random_point_check"]
            print(f"{name}: {secs:.1f} s, {r['trials_per_point']:.3f} trials/pt, same pts "
                  f"{r['same_points_warm_trials_per_point']:.2f} vs {it_c.mean():.2f} "
                  f"({r['ratio_cold_over_warm_same_points']}x), cycles {r['cycles']}, "
                  f"cold-only {r['same_points_cold_converged_warm_not']}; check "
                  f"{c['same_cycle']}/{c['another_family']}/{c['converged_only_warm']}/"
                  f"{c['converged_only_cold']}/{c['neither']}; restarts "
                  f"{r['restarts']['points']} ({r['restarts']['trials']} trials, "
                  f"{r['restarts']['retry_converged']} converged)", flush=True)
            print("   ", json.dumps(r["restarts"]), flush=True)
    _job._solve_queue = solve
    out["load_average_1_5_15"]["end"] = os.getloadavg()
    return out


def _random_bipeds(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(10, 40, n), rng.uniform(0.1, 0.5, n)


def stall_trace(n, seed, theta_ct=0.45):
    """Per-trial best residual of ``n`` random runners (K_leg ~ U(10, 40), K_hip ~ U(0.1,
    0.5), θ_CT = 0.45, default guess): the same ``newton_step`` the work queue drives (the
    queue only pauses and resumes trials, which changes no number), whole trials, vmapped.
    **Returns** ``score (trials, n)``, ``k (trials, n)``, ``done (trials, n)``, ``status``."""
    import jax
    import jax.numpy as jnp

    from jaxgait.gait import NewtonOptions
    from jaxgait.gait import newton_init, newton_step

    kl, kh = _random_bipeds(n, seed)
    model = running.running_model()
    p = running.RunningParams.create(K_leg=kl, K_hip=kh)
    newton = NewtonOptions()
    g, s = jax.vmap(model.default_guess)(p, jnp.full(n, theta_ct))
    init = jax.jit(jax.vmap(lambda x, s0, q: newton_init(model, x, s0, q)))
    step = jax.jit(jax.vmap(lambda c, q: newton_step(model, c, q, newton)))
    c = init(g, s, p)
    rows = {"score": [], "k": [], "done": []}
    for _ in range(newton.max_iterations):
        c = step(c, p)
        for k in rows:
            rows[k].append(np.asarray(getattr(c, k)))
        if rows["done"][-1].all():
            break
    return {k: np.array(v) for k, v in rows.items()} | {"status": np.asarray(c.status)}


def stall_analysis(tr, factors=(0.9, 0.5, 0.1), windows=(3, 5, 8),
                   rejections=(6, 8, 10, 12)) -> dict:
    """Simulate stall tests on a trace (stopping only truncates a lane's trials, so the trace
    says exactly what each would save and lose):

    - ``decrease``: stop a lane at trial k when its best residual has not fallen below
      ``factor`` × its value ``window`` trials earlier;
    - ``rejections``: stop a lane once ``r`` of its trials were rejected (the best residual
      unchanged: a step halved), in total.
    """
    score, done, status = tr["score"], tr["done"], tr["status"]
    T, n = score.shape
    used = done.argmax(axis=0) + 1  # trials used by each lane
    used[~done[-1]] = T
    conv = status == 0
    total = int(used.sum())
    res = {"lanes": n, "trials_total": total, "converged": int(conv.sum()),
           "not_converged": int((~conv).sum()),
           "all_iterations": int(np.sum(used >= T)),
           "trials_of_not_converged": int(used[~conv].sum()),
           "share_of_trials_not_converged": round(float(used[~conv].sum() / total), 3),
           "trials_hist_converged": np.bincount(used[conv], minlength=T + 1).tolist(),
           "trials_hist_not_converged": np.bincount(used[~conv], minlength=T + 1).tolist(),
           "rules": []}

    def row(rule, stop):
        stopped = (stop > 0) & (stop < used)
        saved = np.where(stopped, used - stop, 0)
        res["rules"].append({
            "rule": rule, "converged_lost": int(np.sum(stopped & conv)),
            "not_converged_stopped": int(np.sum(stopped & ~conv)),
            "trials_saved": int(saved.sum()), "share_saved": round(float(saved.sum() / total), 3)})

    for f in factors:
        for m in windows:
            stop = np.zeros(n, int)
            for j in range(n):
                for k in range(m, used[j]):  # after trial k + 1, against trial k + 1 − m
                    if score[k, j] > f * score[k - m, j]:
                        stop[j] = k + 1
                        break
            row(f"best residual not below {f:g} x its value {m} trials earlier", stop)
    rejected = np.zeros_like(done)
    rejected[1:] = (score[1:] == score[:-1]) & ~done[:-1]
    count = np.cumsum(rejected, axis=0)
    for r in rejections:
        hit = count[-1] >= r
        row(f"{r} rejected trials", np.where(hit, np.argmax(count >= r, axis=0) + 1, 0))
    return res


def study_stall(a) -> dict:
    t0 = time.perf_counter()
    if a.stall_trace and os.path.exists(a.stall_trace):
        z = np.load(a.stall_trace)
        tr = {k: z[k] for k in ("score", "k", "done", "status")}
        src = a.stall_trace
    else:
        tr = stall_trace(a.stall_n, a.seed)
        if a.stall_trace:
            np.savez(a.stall_trace, **tr)
        src = f"computed here in {time.perf_counter() - t0:.0f} s with compilation"
    res = {"trace": src, "bipeds": "K_leg ~ U(10, 40), K_hip ~ U(0.1, 0.5), theta_ct 0.45, "
           f"seed {a.seed}, default guess, NewtonOptions()", **stall_analysis(tr)}
    print(f"stall study: {res['lanes']} random runners, {res['trials_total']} trials; "
          f"{res['not_converged']} not converged ({res['all_iterations']} used all "
          f"trials) hold {res['share_of_trials_not_converged']:.0%} of the trials")
    print(f"{'rule':58} {'conv. lost':>10} {'non-conv. stopped':>18} {'trials saved':>13}")
    for r in res["rules"]:
        print(f"{r['rule']:58} {r['converged_lost']:10d} {r['not_converged_stopped']:18d} "
              f"{r['trials_saved']:8d} ({r['share_saved']:.1%})")
    return res


def study_chunks(a) -> dict:
    """Cold sweep throughput versus chunk size (a random sample of runners)."""
    model, params = running.running_model(), running.default_params()
    d = sweep.random_sample(a.points, K_leg=(10, 40), K_hip=(0.1, 0.5), seed=a.seed)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for chunk in a.chunks:
            t0 = time.perf_counter()
            # one point, padded to the chunk's lanes: compiles what the chunk size runs
            sweep.run_sweep(model, params, sweep.random_sample(1, K_leg=(10, 40),
                                                               K_hip=(0.1, 0.5), seed=99),
                            os.path.join(tmp, f"c{chunk}.zarr"), chunk_size=chunk,
                            progress=False)
            t_c = time.perf_counter() - t0
            t0 = time.perf_counter()
            ds = sweep.run_sweep(model, params, d, os.path.join(tmp, f"{chunk}.zarr"),
                                 chunk_size=chunk, progress=False)
            t = time.perf_counter() - t0
            rows.append({"chunk": chunk, "first_chunk_with_compile_s": round(t_c, 1),
                         "seconds": round(t, 2), "points_per_second": round(a.points / t, 1),
                         "converged": int(np.sum(ds.status.values == 0))})
            print(f"chunk {chunk:5d}: {t:7.2f} s, {a.points / t:7.1f} points/s "
                  f"(compile run {t_c:.1f} s)")
    return {"points": a.points, "rows": rows}


def study_dask(a) -> dict:
    """Throughput versus Dask workers (embedded LocalCluster), against one process.  The
    compilation cache is on, so workers after the first run load their kernels from disk;
    each Dask row's time includes the cluster's start and that load."""
    model, params = running.running_model(), running.default_params()
    d = sweep.random_sample(a.points, K_leg=(10, 40), K_hip=(0.1, 0.5), seed=a.seed)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        warm_up = sweep.random_sample(1, K_leg=(10, 40), K_hip=(0.1, 0.5), seed=99)
        sweep.run_sweep(model, params, warm_up, os.path.join(tmp, "w1.zarr"),
                        chunk_size=a.chunk, progress=False)
        sweep.run_sweep(model, params, warm_up, os.path.join(tmp, "w2.zarr"),
                        chunk_size=a.chunk, workers=1, progress=False)  # fills the cache
        t0 = time.perf_counter()
        ref = sweep.run_sweep(model, params, d, os.path.join(tmp, "one.zarr"),
                              chunk_size=a.chunk, progress=False)
        t = time.perf_counter() - t0
        rows.append({"workers": "one process (threads: CPU count)", "seconds": round(t, 2),
                     "points_per_second": round(a.points / t, 1)})
        ref1 = sweep.run_sweep(model, params, d, os.path.join(tmp, "one1.zarr"),
                               chunk_size=a.chunk, threads=1, progress=False)
        for w in a.workers:
            t0 = time.perf_counter()
            ds = sweep.run_sweep(model, params, d, os.path.join(tmp, f"d{w}.zarr"),
                                 chunk_size=a.chunk, workers=w, progress=False)
            t = time.perf_counter() - t0
            same = bool(np.array_equal(ds.state.values, ref1.state.values, equal_nan=True)
                        and np.array_equal(ds.status.values, ref1.status.values))
            rows.append({"workers": w, "seconds": round(t, 2),
                         "points_per_second": round(a.points / t, 1),
                         "store_equals_single_process_threads_1": same})
        del ref
    for r in rows:
        print(f"workers {str(r['workers']):>34}: {r['seconds']:7.2f} s, "
              f"{r['points_per_second']:7.1f} points/s"
              + (f", equal to one process: {r['store_equals_single_process_threads_1']}"
                 if "store_equals_single_process_threads_1" in r else ""))
    return {"points": a.points, "chunk": a.chunk, "rows": rows}


def study_million(a) -> dict:
    """A 10⁶-point random sample of a toy affine map (tests/toy_models.py: closed-form
    cycle, nothing integrated) into a store: the peak RSS of the process against the size of
    the store, and the store checked against the closed form x0 = b0/(1 − a)."""
    import resource
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).parents[1] / "tests"))
    from toy_models import Affine, P

    d = sweep.random_sample(a.million, a=(-0.5, 0.5), b0=(0.0, 2.0), seed=a.seed)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    marks = []

    def mark(info):
        marks.append((time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                      / 1024))

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "m.zarr")
        t0 = time.perf_counter()
        sweep.run_sweep(Affine(), P(a=0.3, q=0.5, b0=1.0, b1=-2.0), d, path,
                        chunk_size=a.million_chunk, driver="while", lanes=a.million_chunk,
                        progress=False, callback=mark)
        t = time.perf_counter() - t0
        rss_sweep = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        ds = sweep.open_sweep(path)  # reads every array into memory
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        size = sum(f.stat().st_size for f in pathlib.Path(path).rglob("*") if f.is_file())
        err = float(np.nanmax(np.abs(ds.state.values[:, 0] - ds.b0.values
                                     / (1 - ds.a.values))))
        n_ok = int(np.sum(ds.status.values == 0))
    res = {"points": a.million, "chunk": a.million_chunk, "driver": "while",
           "seconds": round(t, 1), "points_per_second": round(a.million / t, 1),
           "first_chunk_s (with compilation)": round(marks[0][0] - t0, 1),
           "later_chunks_points_per_second": round((a.million - a.million_chunk)
                                                   / (marks[-1][0] - marks[0][0]), 1)
           if len(marks) > 1 else None,
           "peak_rss_MiB_before": round(rss0, 1),
           "peak_rss_MiB_after_first_chunk": round(marks[0][1], 1),
           "peak_rss_MiB_after_last_chunk": round(marks[-1][1], 1),
           "peak_rss_MiB_after_run_sweep (returns the eager Dataset)": round(rss_sweep, 1),
           "peak_rss_MiB_after_open_sweep (eager Dataset)": round(rss, 1),
           "store_MiB": round(size / 2**20, 1), "converged": n_ok,
           "max_error_vs_closed_form": err}
    print(f"{a.million}-point toy sweep: {t:.1f} s; peak RSS {rss0:.0f} → {marks[0][1]:.0f} "
          f"(first chunk) → {marks[-1][1]:.0f} (last chunk) → {rss_sweep:.0f} MiB (run_sweep "
          f"returned its Dataset) → {rss:.0f} MiB (open_sweep again); store "
          f"{size / 2**20:.1f} MiB; converged {n_ok}; max |x0 − b0/(1 − a)| {err:.2g}")
    return res


_DEVICES = """
import json, os, sys, time
import jaxgait
from jaxgait import running, sweep
import jax
jaxgait.enable_compile_cache()
n, chunk, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
model, params = running.running_model(), running.default_params()
box = dict(K_leg=(10, 40), K_hip=(0.1, 0.5))
t0 = time.perf_counter()
sweep.run_sweep(model, params, sweep.random_sample(chunk, seed=99, **box), out + "c",
                chunk_size=chunk, driver="sharded", progress=False)
t_c = time.perf_counter() - t0
load0 = os.getloadavg()
t0 = time.perf_counter()
ds = sweep.run_sweep(model, params, sweep.random_sample(n, seed=0, **box), out,
                     chunk_size=chunk, driver="sharded", progress=False)
t = time.perf_counter() - t0
print(json.dumps({"devices": jax.local_device_count(), "first_chunk_with_compile_s": t_c,
                  "seconds": t, "trials": int(ds.iterations.sum()),
                  "converged": int((ds.status == 0).sum()), "load": [load0, os.getloadavg()]}))
"""


def study_devices(a) -> dict:
    """Throughput of ``driver="sharded"`` versus the number of local devices: one subprocess
    per count with ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` (CPU host devices
    share this machine's cores), ``--points`` random runners in chunks of ``--chunk`` after a
    compile run of one chunk; the same points for every count (the results are identical,
    tests/sweep)."""
    import subprocess
    import sys

    rows = []
    root = pathlib.Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        for k in a.devices:
            env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={k}",
                       JAX_PLATFORMS="cpu",
                       PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))
            r = subprocess.run([sys.executable, "-c", _DEVICES, str(a.points), str(a.chunk),
                                os.path.join(tmp, f"d{k}.zarr")], env=env, capture_output=True,
                               text=True)
            if r.returncode != 0:
                raise RuntimeError(r.stderr[-2000:])
            row = json.loads(r.stdout.strip().splitlines()[-1])
            row["points_per_second"] = round(a.points / row["seconds"], 1)
            rows.append(row)
            print(f"{row['devices']} devices: {row['seconds']:.1f} s, "
                  f"{row['points_per_second']} points/s (compile run "
                  f"{row['first_chunk_with_compile_s']:.0f} s, load {row['load']})", flush=True)
    base = rows[0]["seconds"]
    for row in rows:
        row["speedup_vs_first"] = round(base / row["seconds"], 3)
    return {"points": a.points, "chunk": a.chunk, "driver": "sharded",
            "machine_cores": os.cpu_count(), "rows": rows}


STUDIES = {"grid": study_grid, "stall": study_stall, "chunks": study_chunks,
           "dask": study_dask, "million": study_million,
           "atlas": study_atlas, "devices": study_devices, "restarts": study_restarts}


def main() -> None:
    ap = parser(__doc__, out="sweep.json", out_help="default: results/sweep.json; each "
                "study's results are added to the file's")
    ap.add_argument("--study", action="append", choices=tuple(STUDIES),
                    help="which studies (repeatable; default: grid)")
    ap.add_argument("--n", type=int, default=20, help="grid: points per axis (100: the atlas)")
    ap.add_argument("--chunk", type=int, default=64, help="sweep chunk size (capped at a row)")
    ap.add_argument("--driver", default="queue", choices=("queue", "while"))
    ap.add_argument("--check", type=int, default=50, help="grid: random points checked")
    ap.add_argument("--cold-every", type=int, default=1,
                    help="grid: the cold sweep on every k-th row only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--coarse", type=int, default=8, help="atlas: coarse level's spacing")
    ap.add_argument("--predictor", default="cubic", choices=("cubic", "linear"),
                    help="atlas: the multilevel guesses (run_sweep's predictor)")
    ap.add_argument("--policies", nargs="+", default=["default"], choices=tuple(POLICIES),
                    help="restarts: the run_sweep restart policies compared")
    ap.add_argument("--stall-n", type=int, default=1024, help="stall: random runners traced")
    ap.add_argument("--stall-trace", default=None, metavar="NPZ",
                    help="stall: load the trace from NPZ if it exists, else save it there")
    ap.add_argument("--points", type=int, default=512, help="chunks/dask: sample size")
    ap.add_argument("--chunks", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--devices", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--million", type=int, default=10**6)
    ap.add_argument("--million-chunk", type=int, default=20000)
    a = ap.parse_args()
    jaxgait.enable_compile_cache()
    out = pathlib.Path(a.out)
    res = json.loads(out.read_text()) if out.exists() else {}
    if "grid" in res and "studies" not in res:  # the file of the grid study alone
        res = {"studies": {"grid": res}}
    res.setdefault("studies", {})
    for old in ("machine", "jaxgait_version", "meta"):  # (this run's: write_result's meta)
        res.pop(old, None)
    for name in a.study or ["grid"]:
        key = f"{name}_{a.n}x{a.n}" if name in ("grid", "atlas", "restarts") else name
        res["studies"][key] = STUDIES[name](a)
        write_result(out, res)


if __name__ == "__main__":
    main()
