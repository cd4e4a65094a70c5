"""``jaxgait survey``: McGeer 1989 Table 1's random-start search for a model — random
initial guesses, Newton on all of them, the distinct cycles clustered and printed as a table
(one column per family), the survey saved (npz + JSON) and resumable."""
from __future__ import annotations

import json
import math
import os
import sys
import warnings

from ._common import (UsageError, check_finite, check_out_files, jsonable, model_and_params,
                      no_solved_set, one_line, parse_range, parse_sets, print_lines, spec_of,
                      working)

_OUTPUT_ROWS = (("s", "s", "{:.4f}"), ("tau0", "τ0", "{:.4f}"), ("tau", "τ", "{:.4f}"),
                ("omega_sc_tau0_over_pi", "ω_sc τ0 / π", "{:.3f}"), ("speed", "V", "{:.4f}"),
                ("impulse", "landing impulse", "{:.2e}"),
                ("specific_resistance", "SR", "{:.2e}"))


_parse_range = parse_range


def _model_and_params(args, spec, sets):
    no_solved_set(spec, sets, "survey", f" (give its guesses with --range "
                  f"{spec.solved}=LOW:HIGH)")
    return model_and_params(args, sets)


def check(args):
    """Every refusal that needs no computing (exit 2)."""
    from jaxgait import gait

    if args.starts < 1:
        raise UsageError(f"--starts must be >= 1, got {args.starts}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.batch < 1:
        raise UsageError(f"--batch must be >= 1, got {args.batch}")
    check_finite("--tol", args.tol)
    if not args.tol > 0:
        raise UsageError(f"--tol must be > 0, got {args.tol:g}")
    spec = spec_of(args.model)
    sets = parse_sets(args.set, spec)
    model, params, pinned = _model_and_params(args, spec, sets)
    ranges = {}
    for name, bounds in (_parse_range(r) for r in args.range or []):
        if name in ranges:
            raise UsageError(f"--range {name} given twice; give each name once")
        ranges[name] = bounds
    try:
        gait.check_survey_ranges(model, ranges)
    except ValueError as e:
        raise UsageError(str(e)) from None
    base = check_out_files(args.out)
    try:  # every refusal of the survey, but a saved survey at --out
        gait.check_survey(model, params, pinned, starts=args.starts, seed=args.seed,
                          ranges=ranges, tol=args.tol, batch=args.batch, path=None)
    except (TypeError, ValueError) as e:
        raise UsageError(one_line(e)) from None
    if not args.overwrite:
        try:  # a saved survey of another definition at --out
            gait.check_survey(model, params, pinned, starts=args.starts, seed=args.seed,
                              ranges=ranges, tol=args.tol, batch=args.batch, path=base)
        except (TypeError, ValueError) as e:
            raise UsageError(f"{one_line(e)}, or give --overwrite to replace it") from None
    if args.overwrite:
        for ext in (".npz", ".json"):
            if os.path.exists(base + ext):
                os.remove(base + ext)
    return spec, model, params, pinned, ranges, base


def _table(spec, s):
    symbols = spec.symbols
    cols = s.families
    rows = [("starts", [str(f.count) for f in cols])]
    for j, n in enumerate(s.state_names):
        if j == (0 if s.pinned_name else -1):
            continue
        rows.append((symbols.get(n, n), [f"{f.state[j]:.4f}" for f in cols]))
    if s.solved_name:
        rows.append((symbols.get(s.solved_name, s.solved_name),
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


def _words(spec, s):
    """One sentence per family: what it is, in words (the spec's ``"survey_words"`` hook
    where it has one, else the gait's name)."""
    describe = spec.hooks.get("survey_words", lambda f, survey: f.gait_name)
    out = []
    for i, f in enumerate(s.families, 1):
        what = describe(f, s)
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

    spec, model, params, pinned, ranges, base = check(args)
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
    biped = spec.help.get("survey", f"{spec.title} ({spec.citation})")
    at = f", {s.pinned_name} = {s.pinned_value:g}" if s.pinned_name else ""
    lines = [f"Random-start survey of the {biped}{at}: {s.starts} starts (seed {s.seed}) in "
             + ", ".join(f"{k} ∈ [{lo:g}, {hi:g}]" for k, (lo, hi) in s.ranges.items())]
    lines.append(f"Newton converged to a periodic cycle from {summ['converged']} of "
                 f"{s.starts} starts; statuses: "
                 + ", ".join(f"{k} {v}" for k, v in summ["statuses"].items()))
    lines.append(f"{len(s.families)} distinct cycle(s) (clustered to {s.tol:g}):")
    lines += _words(spec, s)
    if s.families:
        lines.append("")
        lines += _table(spec, s)
    lines.append(f"saved to {base}.npz and {base}.json (jaxgait.gait.Survey.load)")
    print_lines(lines)
    return 0
