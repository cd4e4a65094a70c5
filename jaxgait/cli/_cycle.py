"""``jaxgait cycle``: one steady cycle of a registered model and its stability, in words or
JSON.

Every model gives ``status`` (words), and for a converged cycle its ``state``,
``eigenvalues`` with their ``modes``, ``stable`` and ``max_abs_z``, the solved parameter
where it has one; then the model's own quantities (its spec's report,
:func:`jaxgait.models.cycle_report`).  A failed solve gives its status, why and what to try,
and no eigenvalues.
"""
from __future__ import annotations

import json
import sys

from ._common import (UsageError, check_pinned, check_plot_path, jsonable, no_solved_set,
                      one_line, parse_sets, pinned_given, print_lines, save_figure, spec_of,
                      stop_if_interrupted, working)


def _options(args, spec) -> dict:
    """The model's own switches from the command line (a usage error for another model's)."""
    from jaxgait.models import get_model, model_names

    options = {}
    for name in model_names():
        for flag in get_model(name).cycle_flags:
            given = bool(getattr(args, flag.lstrip("-").replace("-", "_"), False))
            if flag in spec.cycle_flags:
                options[flag.lstrip("-").replace("-", "_")] = given
            elif given:
                raise UsageError(f"{flag} selects {get_model(name).cycle_flags[flag]}; it "
                                 f"applies to --model {name} only")
    return options


def check(args):
    """Every refusal that needs no computing (exit 2)."""
    from jaxgait.models import check_cycle

    spec = spec_of(args.model)
    options = _options(args, spec)
    pinned = check_pinned(spec, pinned_given(args, spec))
    if args.plot and "cycle_figure" not in spec.hooks:
        raise UsageError(f"--plot draws a model's cycle; the {spec.title} has no cycle figure")
    sets = parse_sets(args.set, spec)
    no_solved_set(spec, sets, "cycle", f"; to prescribe it, trace `jaxgait locus --model "
                  f"{spec.name} --param {spec.solved}`")
    try:
        spec.build(sets, pinned)
        check_cycle(spec, sets, pinned, options, plot=bool(args.plot))
    except (TypeError, ValueError) as e:
        raise UsageError(one_line(e)) from None
    if args.plot:
        check_plot_path(args.plot)
    return spec, sets, pinned, options


def run(args) -> int:
    from jaxgait.models import cycle_figure, cycle_report

    spec, sets, pinned, options = check(args)
    working(args, "solving the steady cycle")
    try:
        report = cycle_report(spec, sets, pinned, options)
    except ValueError as e:
        raise UsageError(one_line(e)) from None
    stop_if_interrupted(args)
    result = report.result
    if args.json:
        print(json.dumps(jsonable(result)))
    else:
        print_lines(report.text)
    if args.plot:
        args.interrupts.kept = "the cycle was printed; the figure was not written"
        if report.ok:
            save_figure(cycle_figure(spec, report), args.plot, dpi=120)
            if not args.json:
                print(f"figure written to {args.plot}")
        else:
            print(f"not plotting: no cycle ({result['status']})", file=sys.stderr)
    return 0 if report.ok else 1
