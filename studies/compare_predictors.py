"""Predictors of a multilevel grid's guesses compared on the same points of a solved atlas:
multilinear (O(h²)), cubic stencil (O(h⁴) at the refined midpoints), and the first-order
(tangent) predictor from the implicit derivatives dz*/dp at the cell's corners
(:func:`jaxgait.gait.steady_cycle`'s jvp: dz* = −F_z⁻¹ F_p dp), blended Hermite-style
(½ [Σ w_c z_c + Σ w_c (z_c + z'_c (p − p_c))], which cancels the h² term of either half).

Input: an atlas's ``.npz`` (``state (n, n, 6)``, ``gamma``, ``st``: statuses, from
``profile_atlas.py``'s store or any 100 × 100 atlas).  At ``--m`` random points of levels 2
and 3 where the point, its multilinear corners and its cubic stencil all converged, each
predictor's guess error (max |Δstate|, |Δγ|) against the atlas's cycle, and the Newton
trials of ``find_cycle`` (queue driver, 64 lanes) from each guess.  Writes
``studies/results/predictors.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxgait
from jaxgait import running
from jaxgait.gait import find_cycle, steady_cycle
from jaxgait.sweep import CONVERGED, cell_corners, cell_stencil, grid_levels


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz")
    ap.add_argument("--m", type=int, default=192)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(pathlib.Path(__file__).parent / "results"
                                         / "predictors.json"))
    a = ap.parse_args()
    jaxgait.enable_compile_cache()
    f = np.load(a.npz)
    n = f["state"].shape[0]
    shape = (n, n)
    K, T = np.linspace(0.05, 0.5, n), np.linspace(0.3, 0.7, n)
    axes = [K, T]
    X = f["state"].reshape(n * n, -1)
    G = f["gamma"].ravel()
    ok = np.isin(f["st"], CONVERGED)
    lev, sp = grid_levels(shape, 8)
    model, params = running.running_model(), running.default_params()
    rng = np.random.default_rng(a.seed)
    picks = {}
    for L in (2, 3):
        flat = np.flatnonzero((lev == L) & ok)
        c1, w1 = cell_corners(shape, axes, flat, L, sp)
        c3, w3 = cell_stencil(shape, axes, flat, L, sp)
        good = np.all(ok[c1] | (w1 == 0), 1) & np.all(ok[c3] | (w3 == 0), 1)
        sel = rng.choice(np.flatnonzero(good), size=min(a.m, int(good.sum())), replace=False)
        picks[L] = (flat[sel], c1[sel], w1[sel], c3[sel], w3[sel])
    corners = np.unique(np.concatenate([np.where(picks[L][2] > 0, picks[L][1], -1).ravel()
                                        for L in picks]))
    corners = corners[corners >= 0]
    ci, cj = np.unravel_index(corners, shape)

    def tangent(kh, th, x, g):
        def cyc(v):
            s = steady_cycle(model, model.set_param(params, "K_hip", v[0]), v[1], guess=x,
                             solved_guess=g, order=1)
            return jnp.concatenate([s.state, s.solved[None]])
        return jax.jacfwd(cyc)(jnp.stack([kh, th]))  # (n + 1, 2): d(x, γ)/d(K_hip, θ_CT)

    t0 = time.perf_counter()
    fn, step, parts = jax.jit(jax.vmap(tangent)), 36, []  # one compiled batch size
    for b in range(0, len(corners), step):
        idx = np.arange(b, b + step) % len(corners)
        parts.append(np.asarray(fn(K[ci[idx]], T[cj[idx]], X[corners[idx]],
                                   G[corners[idx]]))[:min(step, len(corners) - b)])
    dz = np.concatenate(parts)
    t_tan = time.perf_counter() - t0
    print(f"tangents at {len(corners)} corners: {t_tan:.1f} s (with compilation)", flush=True)
    at = {int(c): k for k, c in enumerate(corners)}
    Z = np.concatenate([X, G[:, None]], 1)
    res = {"atlas": a.npz, "points_per_level": a.m, "seed": a.seed,
           "tangent_corners": int(len(corners)), "tangent_seconds_with_compile": round(t_tan, 1),
           "load_1_5_15": list(np.round(os.getloadavg(), 2)), "levels": {}}
    for L, (flat, c1, w1, c3, w3) in picks.items():
        pi, pj = np.unravel_index(flat, shape)
        p = np.stack([K[pi], T[pj]], 1)
        lin = np.einsum("mc,mcn->mn", w1, Z[c1])
        cub = np.einsum("mc,mcn->mn", w3, Z[c3])
        blend = np.zeros_like(lin)
        for k in range(c1.shape[1]):
            ii, jj = np.unravel_index(c1[:, k], shape)
            dp = p - np.stack([K[ii], T[jj]], 1)
            d = np.stack([dz[at[int(c)]] if w > 0 else np.zeros_like(dz[0])
                          for c, w in zip(c1[:, k], w1[:, k])])
            blend += w1[:, k, None] * (Z[c1[:, k]] + np.einsum("mnj,mj->mn", d, dp))
        herm = 0.5 * (lin + blend)
        true = Z[flat]
        out = {}
        pb = jax.tree.map(lambda v: np.full(len(flat), v, np.float64), params)
        pb = model.set_param(pb, "K_hip", p[:, 0])
        for name, g in (("multilinear", lin), ("cubic stencil", cub),
                        ("tangent (corner tangents only)", blend),
                        ("tangent Hermite blend", herm)):
            err = np.max(np.abs(g[:, :-1] - true[:, :-1]), 1)
            t0 = time.perf_counter()
            sol = find_cycle(model, pb, p[:, 1], guess=g[:, :-1], solved_guess=g[:, -1],
                             chunk_size=64, progress=False)
            dt = time.perf_counter() - t0
            it = np.asarray(sol.iterations)
            same = np.isin(np.asarray(sol.status), CONVERGED) & (
                np.max(np.abs(np.asarray(sol.state) - true[:, :-1]), 1) <= 1e-8)
            out[name] = {"guess_error_state_median": float(np.median(err)),
                         "guess_error_state_max": float(err.max()),
                         "guess_error_gamma_median": float(np.median(np.abs(g[:, -1]
                                                                            - true[:, -1]))),
                         "trials_per_point": round(float(it.mean()), 3),
                         "trials_hist": np.bincount(it, minlength=8).tolist(),
                         "same_cycle_as_atlas": int(same.sum()), "seconds": round(dt, 2)}
            print(L, name, out[name], flush=True)
        res["levels"][f"level {L} (coarser spacing {int(sp[L - 1].max())})"] = {
            "points": int(len(flat)), "predictors": out}
    pathlib.Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    print("wrote", a.out)


if __name__ == "__main__":
    main()
