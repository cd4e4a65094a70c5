"""``jaxgait locus``: trace a cycle family, write the branch and the two figures."""
from __future__ import annotations

import json
import os

import numpy as np


def _stable_ranges(p, eigenvalues, labels):
    nonspeed = np.where(labels != 0, np.abs(eigenvalues), 0.0).max(axis=1)
    stable = nonspeed < 1.0
    ranges, start = [], None
    for i, s in enumerate(stable):
        if s and start is None:
            start = i
        if (not s or i == len(stable) - 1) and start is not None:
            end = i if s else i - 1
            ranges.append((float(p[start]), float(p[end])))
            start = None
    return ranges, nonspeed


def run_locus(args, sets) -> int:
    from .plotting import plot_cycle_outputs, plot_root_locus

    if args.model == "walking":
        from .walking import walking_locus  # provided by the walking model

        return walking_locus(args, sets)
    from .running import RunningParams
    from .running._family import trace_family

    params = RunningParams.create(**sets)
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    fam = trace_family(args.param, args.p_from, args.p_to, params, theta_ct=args.theta_ct,
                       max_steps=args.steps, progress=True)
    out = fam.save(args.out)
    f1 = plot_root_locus(fam.p, fam.eigenvalues, fam.labels, param_name=args.param)
    f1.savefig(os.path.join(out, "root_locus.png"), dpi=120)
    outputs = dict(fam.outputs)
    outputs["gamma"] = fam.gamma
    f2 = plot_cycle_outputs(fam.p, outputs, param_name=args.param)
    f2.savefig(os.path.join(out, "cycle_outputs.png"), dpi=120)
    ranges, margin = _stable_ranges(fam.p, fam.eigenvalues, fam.labels)
    summary = {
        "param": args.param, "from": float(fam.p[0]), "to": float(fam.p[-1]),
        "points": int(len(fam.p)), "end": fam.end,
        "special_points": [{"kind": sp.kind, args.param: float(sp.p)}
                           for sp in fam.branch.special_points],
        "stable_ranges": ranges,
        "files": sorted(os.listdir(out)),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"Root locus of the running biped versus {args.param}: {len(fam.p)} cycles from "
              f"{args.param} = {fam.p[0]:.4g} to {fam.p[-1]:.4g}")
        print(f"the family ends: {fam.end}")
        for sp in fam.branch.special_points:
            print(f"  {sp.kind.replace('_', ' ')} at {args.param} = {sp.p:.5g}")
        if ranges:
            print("passive running is stable (all modes but speed inside the unit circle) for "
                  + ", ".join(f"{a:.4g} ≤ {args.param} ≤ {b:.4g}" for a, b in ranges))
        else:
            print(f"no stable cycles in this range (smallest max|z| = {margin.min():.4f})")
        print(f"wrote {', '.join(summary['files'])} to {out}/")
    return 0
