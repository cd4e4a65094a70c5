"""One design's residuals against the figure-2 targets, by first-order tools only (a second
compiled code path: ``gait.steady_cycle(order=1)`` and ``jax.jacfwd`` of the stride at the
cycle, no derivatives with respect to the design).  Default design: the "round numbers" the
identification points to — Table 1's legs (r_gyr = 1/3, c = 0.7, m_T = 0.8, w = 0) with
R = 0.1, K_leg = 11, K_hip = 0.06, θ_CT = 0.6.

Usage: ``python studies/identify_figure2_check.py [--R 0.1 --K_leg 11 …]``; writes
``studies/results/identify_figure2_check.json``.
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
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgait import gait, running, status_word  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from identify_figure2 import figure2_targets  # noqa: E402

RESULTS = pathlib.Path(__file__).parent / "results"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    defaults = dict(R=0.1, r_gyr=1 / 3, c=0.7, w=0.0, K_leg=11.0, K_hip=0.06, m_T=0.8,
                    theta_ct=0.6)
    for k, v in defaults.items():
        ap.add_argument(f"--{k}", type=float, default=v)
    a = vars(ap.parse_args(argv))
    theta = a.pop("theta_ct")
    model = running.running_model()
    p = running.RunningParams.create(**a)
    it = model.for_iterations()

    @jax.jit
    def evaluate(p, theta):
        sol = gait.steady_cycle(model, p, theta, order=1)

        def step(v):
            return it.stride(v[:5], p.replace(gamma=v[5], l_theta=v[6], T_T=v[7]))[0]

        v0 = jnp.concatenate([sol.state, jnp.stack([sol.solved, 0.0, 0.0])])
        return sol, jax.jacfwd(step)(v0)

    t0 = time.perf_counter()
    sol, jw = evaluate(p, theta)
    jw = np.asarray(jw)
    wall = time.perf_counter() - t0
    q = {"grad_S": jw[:, :5], "grad_c_S": jw[:, 6:], "tau0": float(sol.stride.tau0),
         "scissor_period": float(2 * np.pi / running.scissor_frequency(p)),
         "gamma": float(sol.solved)}
    rows, cost = [], 0.0
    for name, t in figure2_targets().items():
        val = np.atleast_1d(np.asarray(q[name], float)).ravel()
        y, s = t.value.ravel(), t.tol.ravel()
        r = (val - y) / s
        for k in range(val.size):
            rows.append(dict(quantity=f"{name}[{k}]" if val.size > 1 else name,
                             target=float(y[k]), tol=float(s[k]), value=float(val[k]),
                             r=float(r[k])))
    fitted = [row for row in rows if row["quantity"] != "grad_c_S[3]"]  # eq 25's 6.0
    cost = 0.5 * sum(row["r"] ** 2 for row in fitted)
    print(f"design {dict(a, theta_ct=theta)}: {status_word(int(sol.status))}, "
          f"γ = {float(sol.solved):.2e}, {wall:.0f} s (compilation included)")
    for row in rows:
        print(f"  {row['quantity']:>18} target {row['target']:8.3f} ±{row['tol']:<7.4g} "
              f"value {row['value']:9.4f}  r {row['r']:+8.2f}")
    mag = np.abs(np.array([row["r"] for row in fitted]))
    print(f"cost without eq 25's 6.0: {cost:.1f}; max |r| {mag.max():.2f}; "
          f"{int((mag <= 1).sum())}/{mag.size} entries within the printed precision")
    z = np.linalg.eigvals(jw[:, :5])
    print("eigenvalues:", ", ".join(f"{abs(x):.3f}∠{np.angle(x):+.3f}" for x in z))
    out = dict(design=dict(a, theta_ct=theta), status=status_word(int(sol.status)),
               rows=rows, cost_without_6_0=cost, max_abs_r=float(mag.max()),
               within=int((mag <= 1).sum()), fitted=int(mag.size), seconds=wall,
               eigenvalues=[[abs(x), float(np.angle(x))] for x in z])
    with open(RESULTS / "identify_figure2_check.json", "w") as fh:
        json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
