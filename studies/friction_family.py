"""Study: the running biped's family in the friction coefficient μ across the whole range of
the stick/slip transitions (McGeer 1989 §11), the located regime changes checked against
theory, and the data of ``notebooks/friction.ipynb``.

At take-off F_leg = 0 and the sticking force becomes normal to the leg, |F_y/F_x| → cot θ_CT,
so the forward slip just before take-off ("… F" at the end of the slip sequence) exists
exactly for μ < cot θ_CT (= 2.0702 at the pinned θ_CT = 0.45): the located change to "F S"
must sit there (tolerance 1e-4: the stride map is discretised, dt = 0.01 in stance, and the
switch is located to 1e-10 in arclength).  Each change is a ``regime_change`` special point
and the branch, traced from μ = 0.25 to 2.3 at ds = 0.05, reaches the end of the range without
crawling (≤ 20 points).  Above the range, the cycles at μ = 3, 10, 100, 1000 (one batched
``find_cycle``) must be the zero-slip cycle to within 1e-6.

(Out of the unit tests and of the notebooks' run: ~2.5–5 minutes of compilation and tracing
on 2 cores for this one family.  ``tests/running/test_friction.py`` checks the cycles at
μ = 0.25 … 1000 themselves.)

Usage: ``python studies/friction_family.py``; prints a table, writes
``studies/results/friction_family.json`` and the family (``GaitFamily.save``) to
``studies/results/friction_family/``, which the notebook loads; exits 1 if a check fails.
"""
from __future__ import annotations

import json
import pathlib
import sys
import time

import numpy as np

import jaxgait
from jaxgait.running import RunningParams, find_cycle, slip_sequence_string, trace_family

RESULTS = pathlib.Path(__file__).parent / "results"
#: μ above the transitions: the Coulomb cycle there is the zero-slip one
HIGH_MU = (3.0, 10.0, 100.0, 1000.0)


def main() -> int:
    jaxgait.enable_compile_cache()
    jaxgait.enable_fast_compile()
    t0 = time.perf_counter()
    fam = trace_family("mu", 0.25, 2.3, max_steps=80, ds=0.05)
    wall = time.perf_counter() - t0
    seqs = [slip_sequence_string(q) for q in fam.outputs["slip_sequence"]]
    changes = [sp for sp in fam.branch.special_points if sp.kind == "regime_change"]
    mu_theory = 1.0 / np.tan(0.45)
    print(f"{'point':>5} {'mu':>10} {'slip sequence':>16} {'max |z|':>8}")
    for i, (mu, s, m) in enumerate(zip(fam.p, seqs, fam.max_magnitude)):
        print(f"{i:>5} {mu:>10.6f} {s:>16} {m:8.4f}")
    print("regime changes:")
    for sp in changes:
        print(f"  at mu = {sp.p:.8f}: {sp.extras['regime_from']} -> {sp.extras['regime_to']}")
    last = changes[-1].p if changes else float("nan")
    zero_slip = find_cycle()
    high = find_cycle(RunningParams.create(mu=np.array(HIGH_MU)))
    dist = np.abs(np.asarray(high.state)[:, :5] - np.asarray(zero_slip.state)).max(axis=1)
    high_words = jaxgait.status_words(high.status)
    checks = {
        "reaches the end of the range": fam.stop_reason == "p_max",
        "at most 20 points": len(fam.p) <= 20,
        "starts '… S F', ends 'F S'": seqs[0].endswith("S F") and seqs[-1] == "F S",
        "last change is to 'F S'": bool(changes) and str(changes[-1].extras["regime_to"]) == "F S",
        "change located at cot(theta_CT) within 1e-4": abs(last - mu_theory) < 1e-4,
        "mu >= 3 converged, within 1e-6 of zero slip": (all(w == "converged" for w in high_words)
                                                        and bool(np.all(dist < 1e-6))),
    }
    checks = {k: bool(v) for k, v in checks.items()}
    for k, v in checks.items():
        print(f"  [{'ok' if v else 'FAIL'}] {k}")
    print(f"change to 'F S' at mu = {last:.8f}, cot(0.45) = {mu_theory:.8f}, "
          f"difference {last - mu_theory:.2e}; family wall {wall:.1f} s (compilation included)")
    print("mu >= 3:", dict(zip(HIGH_MU, high_words)), "distance to zero slip", dist)
    fam.save(str(RESULTS / "friction_family"))
    (RESULTS / "friction_family.json").write_text(json.dumps({
        "mu": fam.p.tolist(), "slip_sequences": seqs,
        "changes": [{"mu": float(sp.p), "from": str(sp.extras["regime_from"]),
                     "to": str(sp.extras["regime_to"])} for sp in changes],
        "cot_theta_ct": mu_theory,
        "high_mu": {"mu": list(HIGH_MU), "status": high_words,
                    "distance_to_zero_slip": dist.tolist()},
        "checks": checks, "wall_s": wall}, indent=2))
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
