"""After ``identify_figure2.py``: re-solve the identified figure-2 candidates with the gait
layer's batched driver (``running.find_cycle``, first order — an independent compiled solve:
its ∇S must equal the identification's), their root loci in θ_CT and K_leg (figures 5–6
style), and the best candidate's cycle for a figure-2-style plot.

Usage: ``python studies/identify_figure2_post.py [--minima 3] [--points 9]``.  Reads
``studies/results/identify_figure2.npz``; writes ``identify_figure2_post.npz`` /
``.json`` (loci, trajectory) that ``notebooks/identify_figure2.py`` plots without compiling
anything of the runner.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("JAX_ENABLE_X64", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxgait import design, running, status_word  # noqa: E402

RESULTS = pathlib.Path(__file__).parent / "results"


def params_of(res, i):
    d = res.design(i)
    theta = d.pop("theta_ct")
    return running.RunningParams.create(**d), theta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="figure2")
    ap.add_argument("--minima", type=int, default=3)
    ap.add_argument("--points", type=int, default=9)
    a = ap.parse_args(argv)
    res = design.IdentificationResult.load(str(RESULTS / f"identify_{a.study}.npz"))
    minima = res.minima(rtol=1e-2)[: a.minima]
    t0 = time.perf_counter()
    # one batch: each candidate at its design point, then θ_CT and K_leg sweeps about it
    rows, tags = [], []
    for k, mi in enumerate(minima):
        p, th = params_of(res, mi["index"])
        rows.append((p, th, res.state[mi["index"]]))
        tags.append((k, "point", th))
        for v in np.linspace(th - 0.08, th + 0.08, a.points):
            rows.append((p, float(v), res.state[mi["index"]]))
            tags.append((k, "theta_ct", float(v)))
        for v in np.linspace(0.8, 1.2, a.points) * float(p.K_leg):
            rows.append((p.replace(K_leg=float(v)), th, res.state[mi["index"]]))
            tags.append((k, "K_leg", float(v)))
    params = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]),
                          *[r[0] for r in rows])
    theta = np.array([r[1] for r in rows])
    guess = np.stack([r[2] for r in rows])
    guess[:, 0] = theta
    sol = running.find_cycle(params, theta, guess=guess, progress=False)
    solve_s = time.perf_counter() - t0
    st = np.asarray(sol.status)
    z = np.asarray(sol.modes.eigenvalues)
    lab = np.asarray(sol.modes.labels)
    out = dict(study=a.study, solve_s=solve_s, candidates=[])
    arrays = {}
    for k, mi in enumerate(minima):
        sel = [j for j, t in enumerate(tags) if t[0] == k]
        point = [j for j in sel if tags[j][1] == "point"][0]
        jac_check = float(np.max(np.abs(np.asarray(sol.jacobian[point])
                                        - res.jacobian[mi["index"]])))
        out["candidates"].append(dict(index=mi["index"], theta=mi["theta"], cost=mi["cost"],
                                      max_abs_residual=mi["max_abs_residual"],
                                      status=status_word(int(st[point])),
                                      max_abs_jacobian_difference=jac_check,
                                      gamma=float(np.asarray(sol.solved[point]))))
        for kind in ("theta_ct", "K_leg"):
            js = [j for j in sel if tags[j][1] == kind]
            arrays[f"c{k}_{kind}_p"] = np.array([tags[j][2] for j in js])
            arrays[f"c{k}_{kind}_z"] = z[js]
            arrays[f"c{k}_{kind}_labels"] = lab[js]
            arrays[f"c{k}_{kind}_status"] = st[js]
        print(f"candidate {k} (start {mi['index']}): re-solved {status_word(int(st[point]))}, "
              f"max |∇S(find_cycle) − ∇S(identify)| = {jac_check:.2e}, "
              f"γ = {float(np.asarray(sol.solved[point])):.2e}")
    # the best candidate's cycle, figure 2 style
    if minima:
        p, th = params_of(res, minima[0]["index"])
        t1 = time.perf_counter()
        traj = running.stride_trajectory(res.state[minima[0]["index"]], p)
        out["trajectory_s"] = time.perf_counter() - t1
        for key, v in vars(traj).items():
            if key == "params":
                out["trajectory_params"] = p.as_dict()
            elif isinstance(v, np.ndarray):
                arrays[f"traj_{key}"] = v
            else:
                out[f"traj_{key}"] = float(v)
    np.savez(RESULTS / f"identify_{a.study}_post.npz", **arrays)
    with open(RESULTS / f"identify_{a.study}_post.json", "w") as fh:
        json.dump(out, fh, indent=2, default=float)
    print(f"{len(rows)} cycles re-solved in {solve_s:.0f} s (compilation included); wrote "
          f"{RESULTS}/identify_{a.study}_post.npz/json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
