"""``jaxgait locus``: trace a family of steady cycles of a registered model in one
parameter, write the branch and two figures (root locus, cycle outputs), and summarise where
the gait is stable (:func:`jaxgait.models.locus_report`)."""
from __future__ import annotations

import json
import sys

from ._common import (UsageError, check_finite, check_out_dir, check_params, check_pinned,
                      interrupted, one_line, parse_sets, pinned_given, print_lines, spec_of,
                      stop_if_interrupted, working)


def check(args):
    """Every refusal that needs no computing (exit 2); **returns** ``(spec, request)``."""
    from jaxgait.models import LocusRequest, check_locus

    check_finite("--from", args.p_from)
    check_finite("--to", args.p_to)
    if args.p_from == args.p_to:
        raise UsageError(f"--from and --to must differ (both {args.p_from:g})")
    if args.steps < 1:
        raise UsageError(f"--steps must be >= 1, got {args.steps}")
    spec = spec_of(args.model)
    given = pinned_given(args, spec)
    sets = parse_sets(args.set, spec)
    if args.param in sets:
        raise UsageError(f"--set {args.param} has no effect: the locus varies {args.param} from "
                         f"--from to --to")
    if (spec.pinned is not None and args.param == spec.pinned.name and given is not None):
        raise UsageError(f"{spec.pinned_option} has no effect with --param {args.param} (the "
                         f"locus varies {spec.pinned.symbol} from --from to --to)")
    pinned = check_pinned(spec, given) if spec.pinned_option is not None else None
    request = LocusRequest(
        param=args.param, start=args.p_from, end=args.p_to, values=sets, pinned=pinned,
        steps=args.steps, out=args.out, interrupted=lambda: interrupted(args),
        stop_if_interrupted=lambda: stop_if_interrupted(args),
        requested=lambda: bool(args.interrupts is not None and args.interrupts.requested))
    try:
        check_locus(spec, request)
    except (TypeError, ValueError) as e:
        raise UsageError(one_line(e)) from None
    check_params(spec, sets, pinned)
    check_out_dir(args.out)
    return spec, request


def run(args) -> int:
    from jaxgait.models import locus_report

    spec, request = check(args)
    working(args, "solving the starting cycle, then tracing the family")
    try:
        report = locus_report(spec, request)
    except ValueError as e:
        stop_if_interrupted(args)
        raise UsageError(one_line(e)) from None
    if report.summary is not None:
        summary = dict(report.summary)
        summary.pop("_verdict", None)
        if args.json:
            print(json.dumps(summary))
        else:
            print_lines(report.text)
    elif report.text:
        print_lines(report.text)
    if report.kept is not None:
        n, p_low, p_high, where, extra = report.kept
        print(args.interrupts.line(
            f"kept the {n} cycle{'s' if n != 1 else ''} traced so far "
            f"({args.param} = {p_low:.4g} … {p_high:.4g}) in {where}{extra}"), file=sys.stderr)
        return args.interrupts.exit_code
    return report.code
