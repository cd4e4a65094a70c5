"""Benchmark: McGeer 1989 Table 1's random-start survey at full size, and foot placement.

Survey: ``--starts`` random initial guesses (Table 1's ranges, ``RunningModel.survey_ranges``;
γ guessed 0 as in §4) for the Table 1 biped at θ_CT = 0.45, Newton on all of them through
``jaxgait.gait.find_cycle``, every converged cycle re-strided, the distinct solutions
clustered (``jaxgait.gait.survey``).  Printed: the table in Table 1's layout (one column per
family: count, state, γ, s, τ0, ω_sc τ0 / π, status), the largest spread inside a family and
the smallest distance between families (the clustering tolerance must lie between them), and
the wall time (compilation included).

Placement: stepping-stone runs on the K_hip = 0.35 biped (passively stable) across a random
course (``--stones``, gaps D0 (1 + ``--spread`` ξ)), by Newton placement with l_θ and the LQR
stabilisation by T_T, by the linear estimate alone, and open loop: placement errors and the
number of stones reached.

Usage: ``python benchmarks/bench_survey.py [--starts 400] [--seed 0] [--stones 30]``.
Writes ``benchmarks/results/survey.json`` (``--out``) and the survey's npz + JSON next to it.
"""
from __future__ import annotations

import pathlib
import time

import numpy as np
from _harness import parser, write_result

import jaxgait
from jaxgait import control, gait, running, status_word


def _table(s):
    fams = s.families
    rows = [("cases", [str(f.count) for f in fams])]
    for j, n in enumerate(s.state_names[1:], start=1):
        rows.append((n, [f"{f.state[j]:.4f}" for f in fams]))
    rows.append(("gamma", [f"{f.solved:.4f}" for f in fams]))
    for key, fmt in (("s", "{:.4f}"), ("tau0", "{:.4f}"), ("omega_sc_tau0_over_pi", "{:.3f}"),
                     ("impulse", "{:.2e}")):
        rows.append((key, [fmt.format(f.outputs[key]) for f in fams]))
    rows.append(("gait", [f.gait_name for f in fams]))
    rows.append(("status", [f.status_word[:18] for f in fams]))
    w = max(12, *(len(c) for _, cs in rows for c in cs)) + 1
    return "\n".join(f"{name:>22s} " + "".join(f"{c:>{w}s}" for c in cs) for name, cs in rows)


def _distances(s):
    reps = [f.members[0] for f in s.families]
    keys = np.array([s.keys[f.members[np.argmin(s.residual[f.members])]] for f in s.families])
    d = [np.nanmax(np.abs(keys[i] - keys[j])) for i in range(len(reps))
         for j in range(i + 1, len(reps)) if s.families[i].gait == s.families[j].gait]
    return (max(f.spread for f in s.families), min(d) if d else float("nan"))


def run_survey(starts, seed, out_dir):
    model, params = running.running_model(), running.default_params()
    t0 = time.perf_counter()
    s = gait.survey(model, params, 0.45, starts=starts, seed=seed,
                    path=str(out_dir / f"survey_{starts}_{seed}"), progress=True)
    seconds = time.perf_counter() - t0
    spread, gap = _distances(s)
    print(f"\nSurvey: {s.converged.sum()} of {starts} starts converged to periodic cycles "
          f"(seed {seed}, {seconds:.0f} s with compilation), {len(s.families)} families:")
    print(_table(s))
    print(f"largest spread inside a family {spread:.2e}; smallest distance between families "
          f"{gap:.2e}; clustering tolerance {s.tol:.0e}")
    summ = s.summary()
    summ.update(seconds=round(seconds, 1), largest_spread=spread, smallest_gap=gap)
    return summ


def run_placement(n_stones, spread, seed):
    p = running.default_params().replace(K_hip=0.35)
    cyc = running.find_cycle(p, 0.45, progress=False)
    d0 = float(cyc.stride.s)
    stones = control.random_stones(d0, n_stones, spread=spread, seed=seed)
    out = {"biped": "K_hip = 0.35, Table 1 otherwise", "D0": d0, "stones": n_stones,
           "spread": spread, "seed": seed, "runs": {}}
    print(f"\nStepping stones: {n_stones} stones, gaps D0 (1 + {spread} ξ), D0 = {d0:.4f}")
    for name, kw in (("newton + T_T LQR", dict(method="newton", stabilise="T_T")),
                     ("newton, no stabilisation", dict(method="newton", stabilise=None)),
                     ("linear + T_T LQR", dict(method="linear", stabilise="T_T")),
                     ("open loop", dict(method="open", stabilise=None))):
        t0 = time.perf_counter()
        r = control.stepping_stones(p, stones, cycle=cyc, progress=False, **kw)
        reached = int(np.isfinite(r.placement_error).sum())
        first_fail = next((status_word(int(c)) for c in r.status
                           if status_word(int(c)) not in ("converged", "negative impulse",
                                                          "swing foot touches down before "
                                                          "lift-off")), None)
        row = {"stones_reached": reached, "max_abs_error": r.max_error,
               "errors": r.placement_error.tolist(), "statuses": r.status_counts(),
               "ended_by": first_fail, "max_abs_delta_l_theta":
               float(np.nanmax(np.abs(r.u[:, 0] - r.nominal_u[0]))) if reached else None,
               "seconds": round(time.perf_counter() - t0, 2)}
        out["runs"][name] = row
        print(f"  {name:26s} reached {reached:3d}/{n_stones}  max |error| {r.max_error:.2e}"
              f"  ended by {first_fail}  statuses {r.status_counts()}")
    return out


def main(argv=None):
    ap = parser(__doc__, out="survey.json")
    ap.add_argument("--starts", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stones", type=int, default=30)
    ap.add_argument("--spread", type=float, default=0.002)
    args = ap.parse_args(argv)
    jaxgait.enable_compile_cache()
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"survey": run_survey(args.starts, args.seed, out.parent),
              "placement": run_placement(args.stones, args.spread, args.seed)}
    write_result(out, result)


if __name__ == "__main__":
    main()
