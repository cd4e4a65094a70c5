"""``jaxgait survey``: McGeer 1989 Table 1's random-start search for either biped — random
initial guesses, Newton on all of them, the distinct cycles clustered and printed as a table
(one column per family), the survey saved (npz + JSON) and resumable."""
from __future__ import annotations

import json
import math
import os
import sys
import warnings

from ._common import (UsageError, check_finite, check_out_files, jsonable, model_and_params,
                      parse_range, parse_sets, print_lines, working)

_SYMBOLS = {"theta_c": "θ_C", "theta_f": "θ_F", "omega_c": "Ω_C", "omega_f": "Ω_F",
            "ldot_c": "l̇_C", "v_foot": "v_foot", "alpha": "α", "gamma": "γ"}
_OUTPUT_ROWS = (("s", "s", "{:.4f}"), ("tau0", "τ0", "{:.4f}"), ("tau", "τ", "{:.4f}"),
                ("omega_sc_tau0_over_pi", "ω_sc τ0 / π", "{:.3f}"), ("speed", "V", "{:.4f}"),
                ("impulse", "landing impulse", "{:.2e}"),
                ("specific_resistance", "SR", "{:.2e}"))


_parse_range = parse_range


def _model_and_params(args, sets):
    if args.model == "running" and "gamma" in sets:
        raise UsageError("--set gamma has no effect on `jaxgait survey`: the slope is "
                         "solved for (give its guesses with --range gamma=LOW:HIGH)")
    return model_and_params(args, sets)


def check(args):
    """Every refusal that needs no computing (exit 2)."""
    from jaxgait.gait._survey import _check_ranges

    if args.starts < 1:
        raise UsageError(f"--starts must be >= 1, got {args.starts}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.batch < 1:
        raise UsageError(f"--batch must be >= 1, got {args.batch}")
    check_finite("--tol", args.tol)
    if not args.tol > 0:
        raise UsageError(f"--tol must be > 0, got {args.tol:g}")
    sets = parse_sets(args.set, args.model)
    model, params, pinned = _model_and_params(args, sets)
    ranges = dict(_parse_range(r) for r in args.range or [])  # (the last of a name wins)
    try:
        _check_ranges(model, ranges)
    except ValueError as e:
        raise UsageError(str(e)) from None
    base = check_out_files(args.out)
    from jaxgait.gait._survey import check_survey

    try:  # every refusal of the survey (a saved survey of another definition at --out too)
        check_survey(model, params, pinned, starts=args.starts, seed=args.seed, ranges=ranges,
                     tol=args.tol, batch=args.batch, path=None if args.overwrite else base)
    except (TypeError, ValueError) as e:
        msg = " ".join(str(e).split())
        if "another definition" in msg:
            msg += ", or give --overwrite to replace it"
        raise UsageError(msg) from None
    if args.overwrite:
        for ext in (".npz", ".json"):
            if os.path.exists(base + ext):
                os.remove(base + ext)
    return model, params, pinned, ranges, base


def _table(s, model_name):
    cols = s.families
    rows = [("starts", [str(f.count) for f in cols])]
    for j, n in enumerate(s.state_names):
        if j == (0 if s.pinned_name else -1):
            continue
        rows.append((_SYMBOLS.get(n, n), [f"{f.state[j]:.4f}" for f in cols]))
    if s.solved_name:
        rows.append((_SYMBOLS.get(s.solved_name, s.solved_name),
                     [f"{f.solved:.4f}" for f in cols]))
    for key, label, fmt in _OUTPUT_ROWS:
        if cols and key in cols[0].outputs:
            rows.append((label, ["—" if not math.isfinite(f.outputs[key]) else
                                 fmt.format(f.outputs[key]) for f in cols]))
    rows.append(("gait", [f.gait_name for f in cols]))
    short = {"converged": "ok", "negative impulse": "pulling impulse",
             "swing foot touches down before lift-off": "swing clearance"}
    rows.append(("status", [short.get(f.status_word, f.status_word) for f in cols]))
    w = max([10] + [len(c) for _, cs in rows for c in cs]) + 2
    head = max(len(r[0]) for r in rows) + 2
    lines = [f"{'family':>{head}s}" + "".join(f"{i + 1:>{w}d}" for i in range(len(cols)))]
    lines += [f"{name:>{head}s}" + "".join(f"{c:>{w}s}" for c in cs) for name, cs in rows]
    return lines


def _words(s):
    """One sentence per family: what it is, in words."""
    out = []
    for i, f in enumerate(s.families, 1):
        o = f.outputs
        what = f.gait_name
        if "omega_sc_tau0_over_pi" in o and f.gait_name == "forward running":
            k = o["omega_sc_tau0_over_pi"]
            if 0.8 < k < 1.3:
                what = "half-scissor running (ω_sc τ0 ≈ π, the normal running cycle)"
            elif k > 1.3:
                what = (f"long-jump running (ω_sc τ0 ≈ {round(k)}π: the legs go through "
                        f"{(round(k) - 1) // 2} full scissor cycle(s) in flight)")
        elif f.gait_name == "hopping in place" and s.solved_name == "gamma":
            what = (f"vertical bouncing on a steep hill (γ = {f.solved:.4f}; hop heights "
                    f"l̇_C {f.state_min[4]:.3f} … {f.state_max[4]:.3f} among its starts)")
        flag = {"converged": "",
                "negative impulse": " — needs a pulling (negative) landing impulse: not "
                                    "physical",
                "swing foot touches down before lift-off": " — fails swing clearance (the "
                "swing foot is below the ground at take-off): not physical"}
        note = flag.get(f.status_word, f" — {f.status_word}")
        out.append(f"  {i}. {f.count} start(s): {what}{note}")
    return out


def run(args) -> int:
    from jaxgait import gait

    model, params, pinned, ranges, base = check(args)
    working(args, f"surveying {args.starts} random starts")
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="survey interrupted")
            s = gait.survey(model, params, pinned, starts=args.starts, seed=args.seed,
                            ranges=ranges, tol=args.tol, batch=args.batch, path=base,
                            progress=not args.json and sys.stderr.isatty())
    except ValueError as e:
        raise UsageError(" ".join(str(e).split())) from None
    if args.interrupts is not None and args.interrupts.requested:
        args.interrupts.acknowledge()
        args.interrupts.kept = (f"{int(s.done.sum())} of {s.starts} starts are in {base}.npz; "
                                "run the same command again to resume")
        raise KeyboardInterrupt
    summ = s.summary()
    summ["files"] = [base + ".npz", base + ".json"]
    if args.json:
        print(json.dumps(jsonable(summ)))
        return 0
    biped = ("running biped (McGeer 1989)" if args.model == "running"
             else "exact walker (McGeer 1988)")
    at = f", {s.pinned_name} = {s.pinned_value:g}" if s.pinned_name else ""
    lines = [f"Random-start survey of the {biped}{at}: {s.starts} starts (seed {s.seed}) in "
             + ", ".join(f"{k} ∈ [{lo:g}, {hi:g}]" for k, (lo, hi) in s.ranges.items())]
    lines.append(f"Newton converged to a periodic cycle from {summ['converged']} of "
                 f"{s.starts} starts; statuses: "
                 + ", ".join(f"{k} {v}" for k, v in summ["statuses"].items()))
    lines.append(f"{len(s.families)} distinct cycle(s) (clustered to {s.tol:g}):")
    lines += _words(s)
    if s.families:
        lines.append("")
        lines += _table(s, args.model)
    lines.append(f"saved to {base}.npz and {base}.json (jaxgait.gait.Survey.load)")
    print_lines(lines)
    return 0
