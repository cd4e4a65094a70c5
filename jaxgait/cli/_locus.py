"""``jaxgait locus``: trace a family of steady cycles of either biped in one parameter, write the
branch and two figures (root locus, cycle outputs), and summarise where the gait is stable."""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os

import numpy as np

from ._common import (UsageError, check_finite, check_out_dir, check_params, failure_text,
                      interrupted, parse_sets, print_lines, stable_ranges,
                      stop_if_interrupted, working)


def check(args):
    """Every refusal that needs no computing (exit 2)."""
    check_finite("--from", args.p_from)
    check_finite("--to", args.p_to)
    if args.p_from == args.p_to:
        raise UsageError(f"--from and --to must differ (both {args.p_from:g})")
    if args.steps < 1:
        raise UsageError(f"--steps must be >= 1, got {args.steps}")
    sets = parse_sets(args.set, args.model)
    if args.param in sets:
        raise UsageError(f"--set {args.param} has no effect: the locus varies {args.param} from "
                         f"--from to --to")
    if args.model == "running":
        from jaxgait.running import CONTINUABLE

        if args.param not in CONTINUABLE:
            raise UsageError(f"--param {args.param}: not a running parameter; one of "
                             f"{', '.join(CONTINUABLE)}")
        if args.param == "theta_ct":
            if args.theta_ct is not None:
                raise UsageError("--theta-ct has no effect with --param theta_ct (the locus "
                                 "varies θ_CT from --from to --to)")
            for opt, v in (("--from", args.p_from), ("--to", args.p_to)):
                if not (0.0 < v < math.pi / 2):
                    raise UsageError(f"{opt}: theta_ct must lie in (0, π/2), got {v:g}")
        else:
            for opt, v in (("--from", args.p_from), ("--to", args.p_to)):
                try:
                    check_params("running", {**sets, args.param: v})
                except UsageError as e:
                    raise UsageError(f"{opt}: {e}") from None
        theta_ct = 0.45 if args.theta_ct is None else args.theta_ct
        if not (0.0 < theta_ct < math.pi / 2):
            raise UsageError(f"--theta-ct must lie in (0, π/2), got {theta_ct:g}")
        args.theta_ct = theta_ct
        params = check_params("running", sets)
    else:
        from jaxgait.walking import PARAMETER_NAMES

        if args.theta_ct is not None:
            raise UsageError("--theta-ct is the running biped's take-off angle; the walker has "
                             "none (start the family at another step angle: --set alpha0=...)")
        allowed = ("gamma",) + tuple(PARAMETER_NAMES)
        if args.param not in allowed:
            raise UsageError(f"--param {args.param}: not a walking locus parameter; one of "
                             f"{', '.join(allowed)}")
        for opt, v in (("--from", args.p_from), ("--to", args.p_to)):
            if args.param == "gamma":
                if not abs(v) < math.pi / 2:
                    raise UsageError(f"{opt}: gamma must lie in (-π/2, π/2), got {v:g}")
            else:
                try:
                    check_params("walking", {**sets, args.param: v})
                except UsageError as e:
                    raise UsageError(f"{opt}: {e}") from None
        params = check_params("walking", sets)
    check_out_dir(args.out)
    return sets, params


def run(args) -> int:
    sets, params = check(args)
    working(args, "solving the starting cycle, then tracing the family")
    if args.model == "running":
        return _running(args, sets, params)
    return _walking(args, sets, params)


def _save_figures(out, p, eigenvalues, labels, outputs, param, mode_names=None):
    import matplotlib.pyplot as plt

    from jaxgait.plotting import plot_cycle_outputs, plot_root_locus

    f1 = plot_root_locus(p, eigenvalues, labels, param_name=param, mode_names=mode_names)
    f1.savefig(os.path.join(out, "root_locus.png"), dpi=120)
    f2 = plot_cycle_outputs(p, outputs, param_name=param)
    f2.savefig(os.path.join(out, "cycle_outputs.png"), dpi=120)
    plt.close(f1)
    plt.close(f2)


def _special_points(branch, param):
    """The branch's special points in its order; those of one step at the same parameter
    (to 1e-8: e.g. a Neimark–Sacker crossing that is the stability boundary, located
    separately, their order otherwise a matter of rounding) by kind, so the text is
    deterministic."""
    runs = itertools.groupby(getattr(branch, "special_points", ()),
                             key=lambda sp: (sp.index, round(float(sp.p), 8)))
    return [{"kind": sp.kind, param: float(sp.p)}
            for _, run in runs for sp in sorted(run, key=lambda sp: sp.kind)]


def _summary_text(biped, args, summary, ranges, margin, out, points_line, extra=()):
    lines = [points_line] + list(extra)
    for sp in summary["special_points"]:
        lines.append(f"  {sp['kind'].replace('_', ' ')} at {args.param} = {sp[args.param]:.5g}")
    if ranges:
        lines.append(f"passive {biped} is stable ({summary['_verdict']}) for "
                     + ", ".join(f"{a:.4g} ≤ {args.param} ≤ {b:.4g}" for a, b in ranges))
    else:
        lines.append(f"no stable cycles in this range (smallest max|z| = {np.min(margin):.4f})")
    lines.append(f"wrote {', '.join(summary['files'])} to {out}/")
    return lines


def _emit(args, summary, text):
    summary.pop("_verdict", None)
    if args.json:
        print(json.dumps(summary))
    else:
        print_lines(text)


# ------------------------------------------------------------------ running
def _running(args, sets, params) -> int:
    from jaxgait import status_word
    from jaxgait.running import FRICTION_OPTIONS, find_cycle, trace_family

    from ._cycle import _running_hints

    # the starting cycle, solved here so that a failure is reported like `jaxgait cycle`'s
    theta0 = args.p_from if args.param == "theta_ct" else args.theta_ct
    start_params = params if args.param == "theta_ct" else params.replace(
        **{args.param: args.p_from})
    opts = FRICTION_OPTIONS if args.param == "mu" else None
    start = find_cycle(start_params, theta_ct=theta0, progress=False, stride_options=opts)
    stop_if_interrupted(args)
    if status_word(start.status) != "converged":
        where = f"{args.param} = {args.p_from:g}"
        print_lines([f"Running biped (McGeer 1989): no cycle to start the family from "
                     f"({where})"] + failure_text(int(start.status), _running_hints(
                         theta0, {args.param: args.p_from} if args.param != "theta_ct" else {})))
        return 1
    try:
        fam = trace_family(args.param, args.p_from, args.p_to, params, theta_ct=args.theta_ct,
                           start=start, max_steps=args.steps, progress=True)
    except ValueError as e:
        stop_if_interrupted(args)
        raise UsageError(" ".join(str(e).split())) from None
    stopped = interrupted(args)  # the family traced so far is kept
    out = fam.save(args.out)
    outputs = dict(fam.outputs)
    outputs["gamma"] = fam.gamma
    _save_figures(out, fam.p, fam.eigenvalues, fam.labels, outputs, args.param)
    labels = np.asarray(fam.labels)
    margin = np.where(labels != 0, np.abs(fam.eigenvalues), 0.0).max(axis=1)
    ranges = stable_ranges(fam.p, margin)
    summary = {
        "biped": "running",
        "param": args.param, "from": float(fam.p[0]), "to": float(fam.p[-1]),
        "points": int(len(fam.p)), "end": fam.end,
        "special_points": _special_points(fam.branch, args.param),
        "stable_ranges": ranges,
        "files": sorted(os.listdir(out)),
        "_verdict": "all modes but speed inside the unit circle",
    }
    text = _summary_text(
        "running", args, summary, ranges, margin, out,
        f"Root locus of the running biped versus {args.param}: {len(fam.p)} cycles from "
        f"{args.param} = {fam.p[0]:.4g} to {fam.p[-1]:.4g}", [f"the family ends: {fam.end}"])
    if stopped:
        summary["interrupted"] = True
    _emit(args, summary, text)
    if stopped:
        return _interrupted_exit(args, len(fam.p), fam.p, out)
    return 0


def _interrupted_exit(args, n, p, where, extra=""):
    import sys

    print(args.interrupts.line(
        f"kept the {n} cycle{'s' if n != 1 else ''} traced so far "
        f"({args.param} = {float(np.min(p)):.4g} … "
        f"{float(np.max(p)):.4g}) in {where}{extra}"), file=sys.stderr)
    return args.interrupts.exit_code


# ------------------------------------------------------------------ walking
def _walking(args, sets, params) -> int:
    import jax
    import jax.numpy as jnp

    import continuation
    from jaxgait.walking import steady_cycle, walking_cycle_report, walking_locus_problem

    from ._cycle import _code_of, _walking_hints, _walking_why

    walker, alpha0 = params
    base = dict(sets)
    if args.param != "gamma":
        base[args.param] = args.p_from
        walker = walker.replace(**{args.param: args.p_from})
    rep = walking_cycle_report(base)  # the starting cycle (same compiled solve as the locus)
    stop_if_interrupted(args)
    if rep["status"] != "converged":
        code = _code_of(rep["status"])
        lines = (failure_text(code, _walking_hints(base), _walking_why(code))
                 if code is not None else [f"status: {rep['status']} — no steady cycle found"])
        print_lines([f"Walking biped (McGeer 1988): no cycle to start the family from "
                     f"(α0 = {alpha0:g})"] + lines)
        return 1
    try:
        F, u0, p0 = walking_locus_problem(args.param, base)
    except ValueError as e:
        raise UsageError(" ".join(str(e).split())) from None
    lo, hi = sorted((args.p_from, args.p_to))
    p0 = float(p0)
    if not (lo - 1e-12 <= p0 <= hi + 1e-12):  # known only from the cycle: exit 1
        print_lines([f"Walking biped (McGeer 1988): no family to trace in [{lo:g}, {hi:g}]",
                     f"why: the starting cycle (α0 = {alpha0:g}) has {args.param} = "
                     f"{p0:.5g}, outside the range",
                     "what to try: widen the range, or start at another step angle "
                     "(--set alpha0=...)"])
        return 1
    span = hi - lo
    # the starting cycle (α0 fixed) can lie anywhere in the range: trace both ways from it
    # (toward --to first), then join the two halves into one branch running from --from to --to
    toward_to = 1 if args.p_to >= args.p_from else -1
    halves = {}
    for direction in (toward_to, -toward_to):
        end = hi if direction > 0 else lo
        if abs(end - p0) <= 1e-12 * max(1.0, span):
            continue  # the start is at this end already
        halves[direction] = continuation.trace(
            F, u0, p0, ds=span / 40, ds_max=span / 10, max_steps=args.steps, p_min=lo,
            p_max=hi, direction=direction, progress=True)
        if args.interrupts.requested:
            break
    br = _join_branches(halves.get(-toward_to), halves.get(toward_to))
    if interrupted(args):
        # keep the branch traced so far; its eigenvalues and figures would need another
        # compilation, so they are left out
        os.makedirs(args.out, exist_ok=True)
        path = os.path.join(args.out, "branch.npz")
        br.save(path)
        return _interrupted_exit(args, len(br), br.p, path,
                                 " (no figures: rerun to finish)")
    alphas = np.asarray(br.u)[:, 0]

    def cycle_at(a, pv):
        prm = walker if args.param == "gamma" else walker.replace(**{args.param: pv})
        return steady_cycle(prm, a)

    cyc = jax.jit(jax.vmap(cycle_at))(jnp.asarray(alphas), jnp.asarray(br.p))
    z = np.asarray(cyc.eigenvalues)
    order = np.argsort(-np.abs(z[0]))
    z = z[:, order]
    labels = np.tile(np.arange(z.shape[1]), (z.shape[0], 1))
    os.makedirs(args.out, exist_ok=True)
    br.save(os.path.join(args.out, "branch.npz"))
    names = tuple(f"z{k + 1}" for k in range(z.shape[1]))
    outs = {"tau0": np.asarray(cyc.tau0), "gamma": np.asarray(cyc.gamma)}
    _save_figures(args.out, br.p, z, labels, outs, args.param, mode_names=names)
    margin = np.abs(z).max(axis=1)
    p = np.asarray(br.p)
    ranges = stable_ranges(p, margin)
    covered, coverage = _coverage(args.param, p, lo, hi, halves)
    summary = {"biped": "walking", "model": "walking", "param": args.param,
               "from": float(p[0]), "to": float(p[-1]), "points": int(len(p)),
               "end": br.stop_reason, "start": p0, "covered": covered,
               "alpha0": [float(alphas[0]), float(alphas[-1])],
               "max_abs_z": [float(margin[0]), float(margin[-1])],
               "special_points": _special_points(br, args.param),
               "stable_ranges": ranges,
               "files": sorted(os.listdir(args.out)),
               "_verdict": "all modes inside the unit circle"}
    text = _summary_text(
        "walking", args, summary, ranges, margin, args.out,
        f"Root locus of the walking biped versus {args.param}: {len(p)} cycles "
        f"({args.param} {p[0]:.4g} → {p[-1]:.4g}, α0 {alphas[0]:.4g} → {alphas[-1]:.4g}), "
        f"traced both ways from the starting cycle at {args.param} = {p0:.4g}", [coverage])
    _emit(args, summary, text)
    return 0


def _join_branches(low, high):
    """One :class:`continuation.Branch` from two traced from the same start, ``low`` toward
    smaller and ``high`` toward larger parameter values (either may be ``None``): ``low``
    reversed, then ``high`` without its (shared) start point.  Tangents, the fold test and
    special points of the reversed half are re-oriented and re-indexed; ``stop_reason``
    names both ends (``"p_min | p_max"``: low end | high end)."""
    import jax

    import continuation

    if low is None or high is None:
        br = high if low is None else low
        return br if low is None else _reverse(br)
    m = len(low) - 1  # the reversed low half has indices 0 … m, the start at m
    rl = _reverse(low)

    def cat(a, b):
        return np.concatenate([np.asarray(a), np.asarray(b)[1:]])

    sps = list(rl.special_points) + [
        dataclasses.replace(sp, index=sp.index + m) for sp in high.special_points]
    return continuation.Branch(
        u=cat(rl.u, high.u), p=cat(rl.p, high.p), tangents=cat(rl.tangents, high.tangents),
        ds=cat(rl.ds, high.ds), newton_iterations=cat(rl.newton_iterations,
                                                      high.newton_iterations),
        extras=None if rl.extras is None else jax.tree.map(cat, rl.extras, high.extras),
        test_values={k: cat(v, high.test_values[k]) for k, v in rl.test_values.items()},
        special_points=sps, stop_reason=f"{low.stop_reason} | {high.stop_reason}",
        message=f"low end: {low.message or low.stop_reason}; high end: "
                f"{high.message or high.stop_reason}")


def _reverse(br):
    """``br`` run backwards (points, tangents and fold test flipped; special points
    re-indexed; ``ds[k]`` still the step that produced point k)."""
    import jax

    import continuation

    n = len(br)
    rev = lambda a: np.asarray(a)[::-1]  # noqa: E731
    ds = np.concatenate([[0.0], rev(br.ds)[:-1]]) if n else np.asarray(br.ds)
    sps = [dataclasses.replace(sp, index=n - 2 - sp.index,
                               tangent=None if sp.tangent is None else -np.asarray(sp.tangent))
           for sp in reversed(br.special_points)]
    return continuation.Branch(
        u=rev(br.u), p=rev(br.p), tangents=-rev(br.tangents), ds=ds,
        newton_iterations=rev(br.newton_iterations),
        extras=None if br.extras is None else jax.tree.map(rev, br.extras),
        test_values={k: (-rev(v) if k == "fold" else rev(v)) for k, v in br.test_values.items()},
        special_points=sps, stop_reason=br.stop_reason, message=br.message)


def _coverage(param, p, lo, hi, halves):
    """``([p_low, p_high], line)``: the part of ``[lo, hi]`` the branch covers, and why an end
    was not reached."""
    a, b = float(np.min(p)), float(np.max(p))
    tol = 1e-9 * max(1.0, hi - lo)
    missed = []
    for end, value, reached, direction in (("low", lo, a <= lo + tol, -1),
                                           ("high", hi, b >= hi - tol, 1)):
        if not reached:
            half = halves.get(direction)
            why = half.stop_reason.replace("_", " ") if half is not None else "not traced"
            missed.append(f"the {end} end {param} = {value:g} was not reached ({why})")
    line = (f"covered {param} = {a:.4g} … {b:.4g} of the range {lo:g} … {hi:g}"
            + (": the whole range" if not missed else "; " + "; ".join(missed)))
    return [a, b], line
