"""Study: the running biped's family in the friction coefficient μ across the stick/slip
transitions (McGeer 1989 §11), with the located regime changes checked against theory.

At take-off F_leg = 0 and the sticking force becomes normal to the leg, |F_y/F_x| → cot θ_CT,
so the forward slip just before take-off ("… F" at the end of the slip sequence) exists
exactly for μ < cot θ_CT (= 2.0702 at the pinned θ_CT = 0.45): the located change to "F S"
must sit there (tolerance 1e-4: the stride map is discretised, dt = 0.01 in stance, and the
switch is located to 1e-10 in arclength).  Each change is a ``regime_change`` special point
and the branch reaches the end of the range without crawling (≤ 15 points).

(Moved out of the unit tests: ~5 minutes of compilation and tracing on 2 cores.)

Usage: ``python benchmarks/bench_friction_family.py``; prints a table, writes
``benchmarks/results/friction_family.json``, exits 1 if a check fails.
"""
from __future__ import annotations

import json
import pathlib
import sys
import time

import numpy as np

import jaxgait
from jaxgait.running import slip_sequence_string, trace_family


def main() -> int:
    jaxgait.enable_compile_cache()
    t0 = time.perf_counter()
    fam = trace_family("mu", 2.0, 2.15, max_steps=15, ds=0.02)
    wall = time.perf_counter() - t0
    seqs = [slip_sequence_string(q) for q in fam.outputs["slip_sequence"]]
    changes = [sp for sp in fam.branch.special_points if sp.kind == "regime_change"]
    mu_theory = 1.0 / np.tan(0.45)
    print(f"{'point':>5} {'mu':>10} {'slip sequence':>16}")
    for i, (mu, s) in enumerate(zip(fam.p, seqs)):
        print(f"{i:>5} {mu:>10.6f} {s:>16}")
    print("regime changes:")
    for sp in changes:
        print(f"  at mu = {sp.p:.8f}: {sp.extras['regime_from']} -> {sp.extras['regime_to']}")
    last = changes[-1].p if changes else float("nan")
    checks = {
        "reaches the end of the range": fam.stop_reason == "p_max",
        "at most 15 points": len(fam.p) <= 15,
        "starts 'F B S F', ends 'F S'": seqs[0] == "F B S F" and seqs[-1] == "F S",
        "last change is to 'F S'": bool(changes) and str(changes[-1].extras["regime_to"]) == "F S",
        "change located at cot(theta_CT) within 1e-4": abs(last - mu_theory) < 1e-4,
    }
    for k, v in checks.items():
        print(f"  [{'ok' if v else 'FAIL'}] {k}")
    print(f"change to 'F S' at mu = {last:.8f}, cot(0.45) = {mu_theory:.8f}, "
          f"difference {last - mu_theory:.2e}; wall {wall:.1f} s (compilation included)")
    out = pathlib.Path(__file__).parent / "results" / "friction_family.json"
    out.write_text(json.dumps({
        "mu": fam.p.tolist(), "slip_sequences": seqs,
        "changes": [{"mu": float(sp.p), "from": str(sp.extras["regime_from"]),
                     "to": str(sp.extras["regime_to"])} for sp in changes],
        "cot_theta_ct": mu_theory, "checks": checks, "wall_s": wall}, indent=2))
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
