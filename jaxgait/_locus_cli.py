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
        return _walking_locus(args, sets)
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


def _walking_locus(args, sets) -> int:
    """Walking (McGeer 1988): continue the steady cycle in ``--param`` (γ or a parameter)."""
    import jax
    import jax.numpy as jnp

    import continuation

    from .plotting import plot_cycle_outputs, plot_root_locus
    from .walking import steady_cycle, walking_locus_problem
    from .walking._report import _params_from

    F, u0, p0 = walking_locus_problem(args.param, sets)
    params, _ = _params_from(dict(sets))
    lo, hi = sorted((args.p_from, args.p_to))
    p0 = float(p0)
    if not (lo <= p0 <= hi):
        raise ValueError(f"the starting cycle has {args.param} = {p0:.5g}, outside "
                         f"[{lo:g}, {hi:g}]; widen the range or set alpha0")
    span = hi - lo
    direction = 1 if args.p_to >= p0 else -1
    br = continuation.trace(F, u0, p0, ds=span / 40, ds_max=span / 10, max_steps=args.steps,
                            p_min=lo, p_max=hi, direction=direction, progress=True)
    alphas = br.u[:, 0]

    def cycle_at(a, pv):
        prm = params if args.param == "gamma" else params.replace(**{args.param: pv})
        return steady_cycle(prm, a)

    cyc = jax.jit(jax.vmap(cycle_at))(jnp.asarray(alphas), jnp.asarray(br.p))
    z = np.asarray(cyc.eigenvalues)
    order = np.argsort(-np.abs(z[0]))
    z = z[:, order]
    labels = np.tile(np.arange(z.shape[1]), (z.shape[0], 1))
    os.makedirs(args.out, exist_ok=True)
    br.save(os.path.join(args.out, "branch.npz"))
    names = tuple(f"z{k + 1}" for k in range(z.shape[1]))
    f1 = plot_root_locus(br.p, z, labels, param_name=args.param, mode_names=names)
    f1.savefig(os.path.join(args.out, "root_locus.png"), dpi=120)
    outs = {"tau0": np.asarray(cyc.tau0), "gamma": np.asarray(cyc.gamma)}
    f2 = plot_cycle_outputs(br.p, outs, param_name=args.param)
    f2.axes[0].figure.savefig(os.path.join(args.out, "cycle_outputs.png"), dpi=120)
    summary = {"model": "walking", "param": args.param, "points": int(len(br.p)),
               "end": br.stop_reason, "alpha0": [float(alphas[0]), float(alphas[-1])],
               "max_abs_z": [float(np.abs(z[0]).max()), float(np.abs(z[-1]).max())],
               "files": sorted(os.listdir(args.out))}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"Root locus of the walking biped versus {args.param}: {len(br.p)} cycles "
              f"({args.param} {br.p[0]:.4g} → {br.p[-1]:.4g}, α0 {alphas[0]:.4g} → "
              f"{alphas[-1]:.4g}); stopped: {br.stop_reason}")
        print(f"wrote {', '.join(summary['files'])} to {args.out}/")
    return 0
