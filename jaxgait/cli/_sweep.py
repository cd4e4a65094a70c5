"""``jaxgait sweep``: a grid, Latin hypercube or random sample of a model's steady cycles
into a resumable zarr store (:mod:`jaxgait.sweep`), and a summary of what it holds."""
from __future__ import annotations

import json
import sys
import warnings

import numpy as np

from jaxgait import fits_in_memory, writable_dir

from ._common import (UsageError, check_plot_path, jsonable, model_and_params, option_dest,
                      parse_range, parse_sets, pinned_given, pinned_options, save_figure,
                      spec_of, working)


def _parse_grid(item):
    if "=" not in item:
        raise UsageError(f"--grid expects NAME=LOW:HIGH:N or NAME=V1,V2,..., got {item!r}")
    name, spec = (s.strip() for s in item.split("=", 1))
    try:
        if ":" in spec:
            lo, hi, n = spec.split(":")
            n = int(n)
            if n < 1:
                raise UsageError(f"--grid {name}: N must be >= 1, got {n}")
            try:
                fits_in_memory(8 * n, f"--grid {name}: {n:,} values")
            except ValueError as e:
                raise UsageError(str(e)) from None
            return name, np.linspace(float(lo), float(hi), n)
        return name, np.array([float(v) for v in spec.split(",")])
    except ValueError:
        raise UsageError(f"--grid {item}: expected NAME=LOW:HIGH:N or NAME=V1,V2,... with "
                         "numbers") from None


def _named(option, pairs):
    """``{name: value}`` of ``--grid`` or ``--range`` items, each name once (a usage error
    otherwise: the second would silently replace the first)."""
    out = {}
    for name, value in pairs:
        if name in out:
            raise UsageError(f"{option} {name} is given twice; give each swept parameter once")
        out[name] = value
    return out


def _in_cli_words(e) -> UsageError:
    """The library's refusal in the command line's words (``--overwrite``, not
    ``overwrite=True``)."""
    return UsageError(" ".join(str(e).split()).replace("overwrite=True", "--overwrite"))


def _say_damage(repaired: list):
    """Within ``warnings.catch_warnings()``: run_sweep's :class:`DamagedStoreWarning` (damaged
    chunks found, computed again) printed as one line on stderr, its chunks appended to
    ``repaired``; any other warning shown as before."""
    from jaxgait.sweep import DamagedStoreWarning

    shown = warnings.showwarning

    def show(message, category, *rest, **kw):
        if isinstance(message, DamagedStoreWarning):
            repaired.extend(int(c) for c in message.chunks)
            print(f"jaxgait sweep: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kw)

    warnings.simplefilter("always", DamagedStoreWarning)
    warnings.showwarning = show


_parse_range = parse_range


def check(args):
    """Every refusal that needs no computing (exit 2); **returns** the sweep's arguments and
    its :class:`~jaxgait.sweep.SweepPlan` (what ``run_sweep`` will do)."""
    from jaxgait import sweep

    if args.out is None:
        raise UsageError("--out STORE is required (the zarr store to fill; or --verify STORE "
                         "to check one)")
    kinds = [k for k, v in (("--grid", args.grid), ("--lhs", args.lhs),
                            ("--random", args.random)) if v]
    if len(kinds) != 1:
        raise UsageError("give exactly one of --grid NAME=LOW:HIGH:N (repeatable), --lhs N or "
                         "--random N (with --range NAME=LOW:HIGH)")
    if args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("give --workers N (an embedded cluster) or --scheduler ADDRESS (an "
                         "existing one), not both")
    spec = spec_of(args.model)
    sets = parse_sets(args.set, spec)
    try:
        if args.grid:
            if args.range:
                raise UsageError("--range goes with --lhs or --random; --grid gives its own "
                                 "values")
            axes = _named("--grid", (_parse_grid(g) for g in args.grid))
            definition = sweep.grid(axes)
        else:
            if not args.range:
                raise UsageError(f"{kinds[0]} needs --range NAME=LOW:HIGH (repeatable)")
            n = args.lhs or args.random
            fn = sweep.latin_hypercube if args.lhs else sweep.random_sample
            definition = fn(n, _named("--range", (_parse_range(r) for r in args.range)),
                            seed=args.seed)
    except ValueError as e:
        raise UsageError(str(e)) from None
    for name in definition.names:
        if name in sets:
            raise UsageError(f"--set {name} has no effect: the sweep varies {name}")
    if args.plot is not None:
        if len(definition.names) != 2:
            raise UsageError(f"--plot draws two swept parameters; this sweep varies "
                             f"{len(definition.names)} ({', '.join(definition.names)})")
        check_plot_path(args.plot)
    model, params, pinned = model_and_params(args, sets)
    try:
        sweep.check_names(model, definition)
        sweep.check_store_path(args.out)
        writable_dir(args.out, "--out")
    except (TypeError, ValueError) as e:
        raise _in_cli_words(e) from None
    if model.pinned_name in definition.names:
        if spec.pinned_option is not None and pinned_given(args, spec) is not None:
            raise UsageError(f"{spec.pinned_option} has no effect: the sweep varies "
                             f"{model.pinned_name}")
        pinned = None
    try:  # every refusal of run_sweep (the points' parameters, memory, a store of another
        # sweep at --out), before the "compiling …" line
        plan = sweep.plan_sweep(model, params, definition, args.out, _options(args, pinned))
    except (TypeError, ValueError) as e:
        raise _in_cli_words(e) from None
    return definition, model, params, pinned, plan


def _options(args, pinned):
    """The sweep's options (:class:`~jaxgait.sweep.SweepOptions`) from the command line."""
    from jaxgait.sweep import SweepOptions

    return SweepOptions(pinned_value=pinned, chunk_size=args.chunk_size,
                        warm_start=False if args.cold else None, driver=args.driver,
                        workers=args.workers, scheduler=args.scheduler,
                        overwrite=args.overwrite)


def verify(args) -> int:
    """``--verify STORE``: the store checked, nothing computed; **returns** 0 intact, 1
    damaged (or not verifiable: a store written before checksums)."""
    from jaxgait.sweep import DamagedMetadataError, verify_sweep

    others = [flag for flag, v in (
        ("--grid", args.grid), ("--lhs", args.lhs), ("--random", args.random),
        ("--range", args.range), ("--set", args.set), ("--out", args.out),
        ("--plot", args.plot), ("--overwrite", args.overwrite), ("--cold", args.cold),
        ("--workers", args.workers), ("--scheduler", args.scheduler),
        *((o, getattr(args, option_dest(o), None)) for o in pinned_options()))
        if v not in (None, False, [])]
    if others:
        raise UsageError(f"--verify STORE checks a store and computes nothing: "
                         f"{', '.join(others)} cannot go with it")
    try:
        report = verify_sweep(args.verify)
    except DamagedMetadataError as e:  # damage, not a usage error: reported, exit 1
        if args.json:
            print(json.dumps({"store": args.verify, "intact": False,
                              "damaged_metadata": e.problems}))
        else:
            print(e)
        return 1
    except ValueError as e:
        raise UsageError(f"--verify: {e}") from None
    if args.json:
        print(json.dumps(jsonable(report.summary())))
    else:
        print("\n".join(report.lines()))
    return 0 if report.intact else 1


def run(args) -> int:
    from jaxgait import Status, status_kind, status_word, sweep

    if args.verify is not None:
        return verify(args)
    definition, model, params, pinned, plan = check(args)
    working(args, f"sweeping {plan.words()}")
    repaired = []
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="sweep interrupted")
            _say_damage(repaired)
            ds = sweep.execute_sweep(plan, progress=not args.json and sys.stderr.isatty())
    except ValueError as e:
        raise _in_cli_words(e) from None
    st = ds.status.values.ravel()
    counts = {status_word(int(c)): int(np.sum(st == c)) for c in np.unique(st)}
    converged = np.isin(st, [c for c in np.unique(st) if status_kind(int(c)) in ("ok",)])
    stable = int(np.sum(converged & (ds.max_magnitude.values.ravel() < 1.0)))
    summary = {"store": args.out, "points": int(st.size), "points_done": ds.attrs["points_done"],
               "complete": ds.attrs["complete"], "converged": int(converged.sum()),
               "stable": stable, "statuses": counts,
               "newton_trials_per_point": float(ds.iterations.values.ravel()
                                                [st != Status.INTERRUPTED].mean())
               if np.any(st != Status.INTERRUPTED)
               else None,
               "dimensions": {k: int(v) for k, v in ds.sizes.items()
                              if k not in ("state_name", "mode")},
               "damaged_chunks_recomputed": repaired}
    if args.interrupts is not None and args.interrupts.requested:
        args.interrupts.acknowledge()
        args.interrupts.kept = (f"{summary['points_done']} of {summary['points']} points are "
                                f"in {args.out}; run the same command again to resume")
        raise KeyboardInterrupt
    if args.plot is not None:
        curves = None
        if definition.kind == "grid" and not args.no_bifurcations:
            working(args, "tracing the flip and fold curves through the atlas")
            try:
                curves = sweep.bifurcation_curves(model, params, ds, pinned_value=pinned)
            except ValueError as e:  # e.g. no family to seed from: the atlas without them
                warnings.warn(f"flip and fold curves not drawn: {e}", stacklevel=1)
            if curves is not None:
                summary["bifurcation_curves"] = {
                    k: sum(c.kind == k for c in curves) for k in ("flip", "fold")}
        fig = sweep.plot_atlas(ds, curves=curves)
        save_figure(fig, args.plot, dpi=120)
        summary["figure"] = args.plot
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        dims = " × ".join(f"{k} {v}" for k, v in summary["dimensions"].items())
        print(f"sweep of {summary['points']} points ({dims}) in {args.out}")
        print(f"converged: {summary['converged']} (stable: {stable}); statuses: "
              + ", ".join(f"{k} {v}" for k, v in counts.items()))
        print(f"Newton trials per point: {summary['newton_trials_per_point']:.2f}")
        print(f"open it with: jaxgait.sweep.open_sweep({args.out!r})")
        if args.plot is not None:
            print(f"figure written to {args.plot}")
    return 0
