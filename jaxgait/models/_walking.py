"""The walking biped of McGeer 1988 described for the registry: its parameters (the step
angle α0, pinned, and the :class:`jaxgait.walking.WalkerParams` fields), γ solved, the exact
walker as its gait-layer model, and its own cycle and locus reports (the linearised-stance
analysis of the paper, or the exact walker with ``--exact``)."""
from __future__ import annotations

import dataclasses
import functools
import math
import os

import numpy as np

from ._drawing import WALKER_DRAWING
from ._generic import check_locus as _generic_check_locus
from ._generic import save_figures, special_points, summary_text
from ._report import (CycleReport, LocusReport, LocusRequest, eigen_lines, failure_lines,
                      stable_ranges, stride_output, with_values)
from ._spec import Controls, ModelSpec, Parameter

_HEAD = "Walking biped (McGeer 1988)"


def _parameters() -> tuple:
    from jaxgait.walking import parameter_table

    return tuple(Parameter(n, sym, float(d), *rng, meaning)
                 for n, d, rng, sym, meaning in parameter_table())


def _make(values):
    from jaxgait.walking import ExactWalker, ExactWalkerParams, WalkerParams

    walker = WalkerParams(**{k: v for k, v in values.items() if k != "alpha0"})
    return ExactWalker(), ExactWalkerParams(walker=walker, gamma=0.0)


def _code_of(word):
    """The status code whose word is ``word`` (``None`` if no status has it)."""
    from jaxgait import all_statuses, status_word

    for info in all_statuses():
        if status_word(int(info.member)) == word:
            return int(info.member)
    return None


def walking_hints(values: dict, pinned=None) -> list:
    """What to try after a failed solve of the walker."""
    defaults = {p.name: p.default for p in _parameters()}
    hints = [f"another step angle: --set alpha0=... (now {values.get('alpha0', 0.3):g}; the "
             "cycle exists only for some)"]
    for name, value in values.items():
        d = defaults.get(name)
        if name != "alpha0" and d is not None and d != value:
            hints.append(f"follow the family from a known cycle: jaxgait locus --model walking "
                         f"--param {name} --from {d:g} --to {value:g}")
            break
    hints.append("parameters nearer the defaults (see jaxgait cycle --model walking --help)")
    return hints


def _why(code):
    from jaxgait import Status

    if code == int(Status.NO_CYCLE):
        return ("the steady-cycle equations (eq 21) have no root with π < ω_F·τ0 < 3π/2 "
                "(the synthetic-wheel-like cycle) for these parameters and step angle")
    return None


def _failure(code, word, values):
    return (failure_lines(code, walking_hints(values), _why(code))
            if code is not None else [f"status: {word} — no steady cycle found"])


# ------------------------------------------------------------------ cycle
def check_cycle(values: dict, pinned, options: dict, plot: bool):
    """Refusals of ``cycle`` that need no computing (``ValueError``)."""
    if options.get("exact") and float(values.get("delta_l", 0.0)) != 0.0:
        raise ValueError("--exact: the exact walker does not model delta_l; leave "
                         "delta_l at 0 or drop --exact")


def cycle(values: dict, pinned, options: dict) -> CycleReport:
    """The walker's steady cycle (:func:`jaxgait.walking.walking_cycle_report`: the
    linearised stance, or the exact walker with ``options["exact"]``)."""
    import jaxgait.walking as walking
    from jaxgait import status_kind, status_message

    exact = bool(options.get("exact"))
    rep = walking.walking_cycle_report(values, exact=exact)
    word = rep["status"]
    code = _code_of(word)
    model = rep.get("model", "exact" if exact else "linearised")
    stance = "exact nonlinear walker" if exact else "linearised stance"
    header = (f"{_HEAD}, {stance}, α0 = {rep['alpha0']:g}"
              + with_values({k: v for k, v in values.items() if k != "alpha0"}))
    if word != "converged":
        result = {"biped": "walking", "status": word, "model": model,
                  "message": status_message(code) if code is not None else word,
                  "kind": status_kind(code) if code is not None else "fatal",
                  "alpha0": rep["alpha0"], "params": rep["params"]}
        return CycleReport(result, [header] + _failure(code, word, values), False)
    eig, modes = _modes(walking, rep, exact)
    # a walker on a given slope has no neutral mode: every |z| decides stability (the exact
    # walker's "speed" mode included, which the gait layer's max_magnitude leaves out)
    max_abs_z = max(math.hypot(*z) for z in eig)
    params = walking.WalkerParams(**rep["params"])
    start = np.asarray(walking.start_angles(params, rep["alpha0"]))
    R = float(params.R)
    # hip advance over a step: the stance leg rolls its foot from −α0 to the next step's
    # trailing-leg angle (α0 when Δl = 0)
    a, b = -float(start[0]), float(start[1])
    s = R * (a + b) + (1.0 - R) * (math.sin(a) + math.sin(b))
    result = {"biped": "walking", "status": word, "message": status_message(code),
              "model": model, "alpha0": rep["alpha0"],
              "state": {"alpha": rep["alpha0"], "omega_c": rep["omega"][0],
                        "omega_f": rep["omega"][1]},
              "gamma": rep["gamma"], "tau0": rep["tau0"], "s": s,
              "speed": s / rep["tau0"], "omega": rep["omega"], "omega_F": rep["omega_F"],
              "eigenvalues": eig, "modes": modes, "stable": bool(max_abs_z < 1.0),
              "max_abs_z": max_abs_z, "params": rep["params"]}
    extra = {k: v for k, v in rep.items() if k not in result}
    result.update(extra)  # anything else the library reports
    return CycleReport(result, [header] + _cycle_text(result), True)


def _modes(walking, rep, exact):
    """Eigenvalues and their mode names: the report's own names if it gives them; else the
    exact walker's documented order (speed mode first, then swing modes); else z1, z2, … by
    decreasing |z|."""
    eig = rep["eigenvalues"]
    if rep.get("modes") and len(rep["modes"]) == len(eig):
        return eig, list(rep["modes"])
    if exact and hasattr(walking, "EXACT_MODE_NAMES"):
        return eig, ["speed"] + ["swing"] * (len(eig) - 1)
    eig = sorted(eig, key=lambda z: -math.hypot(*z))
    return eig, [f"z{k + 1}" for k in range(len(eig))]


def _cycle_text(r):
    lines = [f"status: {r['status']}", "start-of-step state:"]
    for k, sym in zip(r["state"], ("α0", "Ω_C", "Ω_F")):
        lines.append(f"  {sym:4s} = {r['state'][k]: .6f}")
    lines.append(f"slope γ = {r['gamma']:.3e}   step s = {r['s']:.4f}   "
                 f"speed V = {r['speed']:.4f}")
    line = f"τ0 = {r['tau0']:.4f}"
    if r.get("omega_F") is not None:
        wt = r["omega_F"] * r["tau0"]
        line += f";  ω_F·τ0 = {wt:.4f} (= {wt / math.pi:.3f} π)"
    lines.append(line)
    lines += eigen_lines(r["modes"], r["eigenvalues"])
    lines.append("stability: " + ("all modes inside the unit circle (stable)" if r["stable"]
                                  else f"unstable (max |z| = {r['max_abs_z']:.4f})"))
    return lines


# ------------------------------------------------------------------ locus
def check_locus(spec, request: LocusRequest):
    """The generic refusals, and the slope's range (|γ| < π/2)."""
    _generic_check_locus(spec, request)
    if request.param == "gamma":
        for opt, v in (("--from", request.start), ("--to", request.end)):
            if not abs(v) < math.pi / 2:
                raise ValueError(f"{opt}: gamma must lie in (-π/2, π/2), got {v:g}")


def locus(request: LocusRequest) -> LocusReport:
    """The walker's family (linearised stance, eq 21) by :func:`continuation.trace` of
    :func:`jaxgait.walking.walking_locus_problem`, traced both ways from the cycle at the
    step angle α0 and joined into one branch from ``start`` to ``end``."""
    from jaxgait.walking import WalkerParams, walking_cycle_report, walking_locus_problem

    values, param = request.values, request.param
    walker = WalkerParams(**{k: v for k, v in values.items() if k != "alpha0"})
    alpha0 = values.get("alpha0", 0.3)
    base = dict(values)
    if param != "gamma":
        base[param] = request.start
        walker = walker.replace(**{param: request.start})
    rep = walking_cycle_report(base)  # the starting cycle (same compiled solve as the locus)
    request.stop_if_interrupted()
    if rep["status"] != "converged":
        code = _code_of(rep["status"])
        return LocusReport(None, [f"{_HEAD}: no cycle to start the family from "
                                  f"(α0 = {alpha0:g})"] + _failure(code, rep["status"], base), 1)
    F, u0, p0 = walking_locus_problem(param, base)
    lo, hi = sorted((request.start, request.end))
    p0 = float(p0)
    if not (lo - 1e-12 <= p0 <= hi + 1e-12):  # known only from the cycle: exit 1
        return LocusReport(None, [
            f"{_HEAD}: no family to trace in [{lo:g}, {hi:g}]",
            f"why: the starting cycle (α0 = {alpha0:g}) has {param} = {p0:.5g}, outside the "
            "range",
            "what to try: widen the range, or start at another step angle (--set alpha0=...)"],
            1)
    halves = _trace_both_ways(request, F, u0, p0, lo, hi)
    toward_to = 1 if request.end >= request.start else -1
    # the half away from --to reversed, then the half toward it: --from → --to
    br = join_branches(halves.get(-toward_to), halves.get(toward_to))
    if request.interrupted():
        # keep the branch traced so far; its eigenvalues and figures would need another
        # compilation, so they are left out
        os.makedirs(request.out, exist_ok=True)
        path = os.path.join(request.out, "branch.npz")
        br.save(path)
        return LocusReport(None, [], 0, (len(br), float(np.min(br.p)), float(np.max(br.p)),
                                         path, " (no figures: rerun to finish)"))
    return _branch_report(request, walker, br, p0, lo, hi, halves)


def _trace_both_ways(request, F, u0, p0, lo, hi) -> dict:
    """``{+1: branch toward hi, -1: branch toward lo}``: the starting cycle (α0 fixed) can lie
    anywhere in the range, so the family is traced both ways from it (toward ``end``
    first; an end the start lies at is left out; a Ctrl-C stops after the half it came in)."""
    import continuation

    span = hi - lo
    toward_to = 1 if request.end >= request.start else -1
    halves = {}
    for direction in (toward_to, -toward_to):
        end = hi if direction > 0 else lo
        if abs(end - p0) <= 1e-12 * max(1.0, span):
            continue  # the start is at this end already
        halves[direction] = continuation.trace(
            F, u0, p0, p_min=lo, p_max=hi, direction=direction,
            options=continuation.ContinuationOptions(ds=span / 40, ds_max=span / 10,
                                                     max_steps=request.steps, progress=True))
        if request.requested():
            break
    return halves


@functools.cache
def _branch_cycles(param):
    """``jit(vmap(linear_steady_cycle))`` over a branch's points ``(α0, value of param)``, the
    walker an argument; one call per locus, so compiled as the library compiles its
    single-problem programs (``jaxgait._compile``: its run takes milliseconds, its compile
    seconds)."""
    import jax

    from jaxgait import _compile
    from jaxgait.walking import linear_steady_cycle

    def cycle_at(a, pv, walker):
        prm = walker if param == "gamma" else walker.replace(**{param: pv})
        return linear_steady_cycle(prm, a)

    return _compile.jit(jax.vmap(cycle_at, in_axes=(0, 0, None)), lanes=1)


def _branch_report(request, walker, br, p0, lo, hi, halves) -> LocusReport:
    """The joined branch's eigenvalues (:func:`jaxgait.walking.linear_steady_cycle` at each point),
    saved with its figures, and its summary."""
    import jax

    from jaxgait.gait import lane_bucket

    param, out = request.param, request.out
    alphas = np.asarray(br.u)[:, 0]
    # padded to a lane bucket (copies of the last point), so that loci of different lengths
    # share one compiled program
    n = len(alphas)
    pad = np.minimum(np.arange(lane_bucket(n, 1 << 30)), n - 1)
    cyc = _branch_cycles(param)(alphas[pad], np.asarray(br.p, np.float64)[pad], walker)
    cyc = jax.tree.map(lambda a: np.asarray(a)[:n], cyc)
    z = np.asarray(cyc.eigenvalues)
    z = z[:, np.argsort(-np.abs(z[0]))]
    labels = np.tile(np.arange(z.shape[1]), (z.shape[0], 1))
    os.makedirs(out, exist_ok=True)
    br.save(os.path.join(out, "branch.npz"))
    names = tuple(f"z{k + 1}" for k in range(z.shape[1]))
    outs = {"tau0": np.asarray(cyc.tau0), "gamma": np.asarray(cyc.gamma)}
    save_figures(out, br.p, z, labels, outs, param, mode_names=names)
    margin = np.abs(z).max(axis=1)
    p = np.asarray(br.p)
    ranges = stable_ranges(p, margin)
    covered, coverage = _coverage(param, p, lo, hi, halves)
    summary = {"biped": "walking", "model": "walking", "param": param,
               "from": float(p[0]), "to": float(p[-1]), "points": int(len(p)),
               "end": br.stop_reason, "start": p0, "covered": covered,
               "alpha0": [float(alphas[0]), float(alphas[-1])],
               "max_abs_z": [float(margin[0]), float(margin[-1])],
               "special_points": special_points(br, param),
               "stable_ranges": ranges,
               "files": sorted(os.listdir(out)),
               "_verdict": "all modes inside the unit circle"}
    text = summary_text(
        "walking", param, summary, ranges, margin, out,
        f"Root locus of the walking biped versus {param}: {len(p)} cycles "
        f"({param} {p[0]:.4g} → {p[-1]:.4g}, α0 {alphas[0]:.4g} → {alphas[-1]:.4g}), "
        f"traced both ways from the starting cycle at {param} = {p0:.4g}", [coverage])
    return LocusReport(summary, text, 0)


def join_branches(low, high):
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


def _refuse_delta_l(values):
    if float(values.get("delta_l", 0.0)) != 0.0:
        raise ValueError("the exact walker does not model delta_l; leave it at 0")


def _spec() -> ModelSpec:
    from jaxgait.walking import PARAMETER_NAMES

    params = _parameters()
    return ModelSpec(
        name="walking", title="walking biped", citation="McGeer 1988",
        parameters=params, make=_make, pinned=params[0], pinned_option=None,
        solved="gamma", solved_note="given the step angle alpha0 (--set alpha0=...); to "
                                    "prescribe the slope, trace `jaxgait locus --model "
                                    "walking --param gamma`",
        quantities={"tau": stride_output("tau", "step period τ")},
        controls=Controls(default=None, mode="swing", note="T_C, T_H; default both",
                          refuse=_refuse_delta_l, title="exact walker (McGeer 1988)",
                          symbols={"alpha": "α", "omega_c": "Ω_CT", "omega_f": "Ω_FT"}),
        locus_parameters=("gamma",) + tuple(PARAMETER_NAMES), hints=walking_hints,
        help={"cycle_head": "parameters of the walking biped (McGeer 1988), --set NAME=VALUE:",
              "cycle": "the slope gamma is solved for, given the step angle alpha0.  --exact "
                       "needs delta_l = 0.",
              "locus": "--param (walking): gamma (the slope; the family starts from the "
                       "cycle at the step angle alpha0, whose slope must lie in [--from, "
                       f"--to]) or one of {', '.join(PARAMETER_NAMES)}.  Writes branch.npz, "
                       "root_locus.png and cycle_outputs.png into --out.  Parameter ranges: "
                       "jaxgait cycle --model walking --help",
              "survey": "exact walker (McGeer 1988)"},
        cycle_flags={"--exact": "the exact nonlinear walker"},
        symbols={"alpha": "α", "omega_c": "Ω_C", "omega_f": "Ω_F", "gamma": "γ"},
        hooks={"check_cycle": check_cycle, "cycle": cycle, "check_locus": check_locus,
               "locus": locus},
        drawing=WALKER_DRAWING)


SPEC = _spec()
