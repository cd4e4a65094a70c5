"""The ``jaxgait`` command line: a thin layer over the public API, for every registered model
(:mod:`jaxgait.models`: the built-ins and those of installed packages' ``jaxgait.models``
entry points).

    jaxgait cycle [--model NAME] [--set NAME=VALUE ...] [--PINNED V]
                  [--SWITCH] [--json] [--plot FILE]
    jaxgait locus [--model NAME] --param NAME --from A --to B [--set ...]
                  [--PINNED V] [--steps N] [--out DIR] [--json]
    jaxgait sweep [--model NAME] (--grid NAME=LOW:HIGH:N ... | --lhs N | --random N
                  --range NAME=LOW:HIGH ...) [--set ...] --out STORE.zarr [--cold] [--json]
                  [--workers N | --scheduler ADDRESS] [--plot FILE]
    jaxgait sweep --verify STORE [--json]   (check a store: exit 0 intact, 1 damaged)
    jaxgait survey [--model NAME] [--starts 40] [--seed 0] [--range NAME=LOW:HIGH]
                   [--set ...] [--PINNED V] [--out FILE] [--json]
    jaxgait lqr [--model NAME] [--set ...] [--controls C1,C2] [--q W] [--r W]
                [--matrices cycle|eq24] [--json]
    jaxgait transient [--model ...] [--set ...] [--loop open|closed] [--mode MODE|closed:I]
                [--amplitude A] [--phase PHI] [--strides N] [--json] [--plot FILE]
    jaxgait basin [--model ...] [--set ...] [--loop open|closed] [--mode MODE] [--span A]
                [--grid G] [--strides N] [--json] [--plot FILE]
    jaxgait optimise [--model NAME] [--spec FILE.toml|.json]
                (--minimise Q | --maximise Q) --bound NAME=LOW:HIGH ... [--equal Q=V]
                [--at-most Q=V] [--at-least Q=V] [--set ...] [--starts N] [--steps N]
                [--seed S] [--out FILE] [--json]
    jaxgait animate [--model NAME] [--set ...] [--PINNED V] [--strides N]
                [--perturb MODE:AMPLITUDE] --out FILE.gif|.mp4 [--fps F]
                [--frames-per-stride K] [--dpi D] [--json]
    jaxgait --version

--PINNED V: a model's pinned coordinate, where the model gives it its own option;
--SWITCH: a model's own cycle switches (see each model's ``jaxgait cycle --model NAME --help``).
Statuses are printed in words.  Exit codes: 0 a converged cycle (or family; for sweep: the
store is complete, its failed points are data), 1 no cycle (the solve failed: the status,
why, and what to try are printed), 2 a usage error (one line on
stderr: a bad option, an unknown ``--set`` name or a value outside its allowed range, an
option that has no effect for the chosen model, an output path that cannot be written),
130 interrupted (Ctrl-C, at any moment: what was computed is kept and one line says so), 143
terminated (SIGTERM, as sent by kill, timeout and batch schedulers: handled as Ctrl-C).
``jaxgait cycle --model NAME --help`` lists a model's parameters.
The command turns on JAX's persistent compilation cache (:func:`jaxgait.enable_compile_cache`;
``JAXGAIT_NO_COMPILE_CACHE=1`` disables it, ``JAXGAIT_COMPILE_CACHE=DIR`` moves it) and
compiles with XLA's CPU fusion emitters off, faster (:func:`jaxgait.enable_fast_compile`;
``JAXGAIT_NO_FAST_COMPILE=1`` disables it).
"""
from __future__ import annotations

import argparse
import sys
import textwrap

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2)."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _others(model: str) -> str:
    from jaxgait.models import model_names

    others = [n for n in model_names() if n != model]
    return (f"  Other models: {', '.join(others)} (jaxgait cycle --model NAME --help)."
            if others else "")


def _cycle_epilog(model: str) -> str:
    from jaxgait.models import get_model

    from ._common import format_table

    spec = get_model(model)
    head = spec.help.get("cycle_head", f"parameters of the {spec.title} ({spec.citation}), "
                                       "--set NAME=VALUE:")
    tail = spec.help.get("cycle", "") + _others(model)
    return f"{head}\n{format_table(spec.parameters)}\n\n{textwrap.fill(tail.strip(), 88)}"


def _locus_epilog(model: str) -> str:
    from jaxgait.models import get_model, locus_parameters

    spec = get_model(model)
    text = spec.help.get("locus", f"--param ({spec.name}): one of "
                                  f"{', '.join(locus_parameters(spec))}.")
    return textwrap.fill(text, 88)


def model_option(ap, what: str = ""):
    """``--model`` with the registered models as its choices."""
    from jaxgait.models import DEFAULT_MODEL, model_names

    ap.add_argument("--model", choices=model_names(), default=DEFAULT_MODEL,
                    help=f"which model (default: {DEFAULT_MODEL}){what}")


def _drawing() -> str:
    """The models that draw their cycle (``--plot``)."""
    from jaxgait.models import get_model, model_names

    return ", ".join(n for n in model_names() if "cycle_figure" in get_model(n).hooks) or "none"


def _cycle_switches(ap):
    """Every registered model's own ``cycle`` switches (e.g. a choice of equations)."""
    from jaxgait.models import get_model, model_names

    seen = set()
    for name in model_names():
        for flag, text in get_model(name).cycle_flags.items():
            if flag not in seen:
                seen.add(flag)
                ap.add_argument(flag, action="store_true", help=f"{name}: {text}")


def build_parser(model: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; ``model`` chooses which parameter table ``--help`` shows (default:
    the registry's default model)."""
    from jaxgait import __version__
    from jaxgait.models import DEFAULT_MODEL

    from ._common import add_pinned_options

    model = model or DEFAULT_MODEL
    text = (__doc__.replace(":func:`jaxgait.enable_compile_cache`", "jaxgait.enable_compile_cache()")
            .replace(":func:`jaxgait.enable_fast_compile`", "jaxgait.enable_fast_compile()")
            .replace(":mod:`jaxgait.models`", "jaxgait.models")
            .replace("``", ""))
    ap = _Parser(prog="jaxgait", description=text, allow_abbrev=False,
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"jaxgait {__version__}")
    sub = ap.add_subparsers(dest="command", required=True,
                            metavar="{cycle,locus,sweep,survey,lqr,transient,basin,optimise,"
                                    "animate}",
                            parser_class=_Parser)
    fmt = argparse.RawDescriptionHelpFormatter
    c = sub.add_parser("cycle", help="find the steady cycle of a model and its stability",
                       description="Find the steady cycle of a model and its stability.",
                       epilog=_cycle_epilog(model), formatter_class=fmt, allow_abbrev=False)
    model_option(c)
    c.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="change a parameter (repeatable), e.g. --set K_hip=0.3; see below")
    add_pinned_options(c)
    _cycle_switches(c)
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--plot", metavar="FILE",
                   help=f"{_drawing()}: draw the cycle; the extension picks the format "
                        "(.png, .pdf, .svg, …)")
    lo = sub.add_parser("locus", help="trace a cycle family and its root locus in a parameter",
                        description="Trace a family of steady cycles and its root locus.",
                        epilog=_locus_epilog(model), formatter_class=fmt, allow_abbrev=False)
    model_option(lo)
    lo.add_argument("--param", required=True, help="parameter to vary (e.g. K_hip, theta_ct)")
    lo.add_argument("--from", dest="p_from", type=float, required=True, metavar="A",
                    help="start value (the family starts from the cycle there)")
    lo.add_argument("--to", dest="p_to", type=float, required=True, metavar="B",
                    help="end value")
    lo.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="change another parameter (repeatable)")
    add_pinned_options(lo)
    lo.add_argument("--steps", type=int, default=200, help="maximum continuation steps")
    lo.add_argument("--out", default="locus_out",
                    help="output directory (created if missing; its parent must exist)")
    lo.add_argument("--json", action="store_true", help="print a JSON summary")
    _add_sweep(sub, fmt)
    from ._control import add_parsers as _add_control_parsers

    _add_control_parsers(sub, fmt)
    _add_survey(sub, fmt)
    from ._optimise import add_parser as _add_optimise_parser

    _add_optimise_parser(sub, fmt)
    from ._animate import add_parser as _add_animate_parser

    _add_animate_parser(sub, fmt)
    return ap


def _add_sweep(sub, fmt):
    from ._common import add_pinned_options

    sw = sub.add_parser("sweep", help="steady cycles over a grid or sample of parameters, "
                        "into a resumable zarr store",
                        description="Solve the steady cycles of a model over a grid, a Latin "
                        "hypercube or a random sample of its parameters (and its pinned "
                        "coordinate) into a zarr store, chunk by chunk.  "
                        "Interrupted (Ctrl-C, kill), the same command resumes where it "
                        "stopped, and computes again any chunk found damaged (every chunk "
                        "carries a checksum).  Read the store with "
                        "jaxgait.sweep.open_sweep(STORE) (an xarray Dataset); check it with "
                        "--verify STORE.", formatter_class=fmt, allow_abbrev=False)
    model_option(sw, "; its gait-layer model is swept")
    sw.add_argument("--grid", action="append", metavar="NAME=LOW:HIGH:N",
                    help="a grid axis (repeatable; or NAME=V1,V2,...); the first axis is the "
                         "one a warm-started grid steps along")
    sw.add_argument("--lhs", type=int, metavar="N", help="N points of a Latin hypercube")
    sw.add_argument("--random", type=int, metavar="N", help="N uniform random points")
    sw.add_argument("--range", action="append", metavar="NAME=LOW:HIGH",
                    help="a sampled parameter's range (with --lhs / --random; repeatable)")
    sw.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    sw.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="change a parameter that is not swept (repeatable)")
    add_pinned_options(sw, " where it is not swept")
    sw.add_argument("--chunk-size", type=int, default=64,
                    help="points per chunk: one solve call, one unit of resumption")
    sw.add_argument("--cold", action="store_true",
                    help="solve every grid point from the default guess (no warm start)")
    sw.add_argument("--driver", choices=("queue", "while", "sharded"), default="queue",
                    help="queue (default), while, or sharded (the batch over all local "
                         "devices)")
    sw.add_argument("--workers", type=int, default=None, metavar="N",
                    help="solve the chunks on N Dask worker processes (an embedded "
                         "LocalCluster)")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="solve the chunks on an existing Dask cluster (tcp://host:8786); "
                         "the store must be on a file system its workers share")
    sw.add_argument("--out", metavar="STORE",
                    help="the zarr store (a directory; its parent must exist); required "
                         "unless --verify")
    sw.add_argument("--verify", metavar="STORE", default=None,
                    help="check the store STORE without computing: every finished chunk's "
                         "files present and checksums matching; prints what is good and what "
                         "is damaged (chunk indices, arrays); exit 0 intact, 1 damaged (or "
                         "a store written before checksums), 2 not a store")
    sw.add_argument("--overwrite", action="store_true",
                    help="replace a store of another sweep at --out")
    sw.add_argument("--json", action="store_true", help="print a JSON summary")
    sw.add_argument("--plot", metavar="FILE", default=None,
                    help="draw the stability atlas (max |z| over the two swept parameters, "
                         "failures labelled, the |z| = 1 boundary, a grid's flip and fold "
                         "curves) to FILE (.png, .pdf, ...)")
    sw.add_argument("--no-bifurcations", action="store_true",
                    help="with --plot: skip tracing the flip and fold curves (their first "
                         "trace compiles second derivatives of the stride: minutes)")


def _add_survey(sub, fmt):
    from ._common import add_pinned_options

    sv = sub.add_parser("survey", help="random-start search for a model's distinct cycles "
                        "(McGeer 1989 Table 1)",
                        description="Draw random initial guesses (the model's own "
                        "ranges: Table 1's for McGeer's runner), run Newton from all of them, "
                        "cluster the distinct cycles and print them as a table, one column per family (count, "
                        "state, γ, s, τ0, ω_sc τ0, gait, status in words: a pulling landing "
                        "impulse or failed swing clearance is reported).  The survey is saved "
                        "(npz + JSON) after every batch; the same command resumes it.",
                        formatter_class=fmt, allow_abbrev=False)
    model_option(sv, "; its gait-layer model is surveyed")
    sv.add_argument("--starts", type=int, default=40, help="random starts M (default 40, as "
                    "Table 1)")
    sv.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    sv.add_argument("--range", action="append", metavar="NAME=LOW:HIGH",
                    help="range of a guessed unknown (a free state entry or gamma; "
                         "repeatable); default: the model's own")
    sv.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="change a parameter (repeatable)")
    add_pinned_options(sv, ", pinned")
    sv.add_argument("--tol", type=float, default=1e-6,
                    help="clustering tolerance on max|Δ(state, γ)| (default 1e-6)")
    sv.add_argument("--batch", type=int, default=256,
                    help="starts per solve call: one unit of saving and resumption")
    sv.add_argument("--out", default="survey", metavar="FILE",
                    help="where to save (FILE.npz + FILE.json; default survey)")
    sv.add_argument("--overwrite", action="store_true",
                    help="replace a saved survey of another definition at --out")
    sv.add_argument("--json", action="store_true", help="print one JSON object")


def _model_in(argv) -> str:
    """The ``--model`` on the command line (for ``--help``), else the default model."""
    from jaxgait.models import DEFAULT_MODEL, model_names

    names = model_names()
    for i, a in enumerate(argv):
        if a == "--model" and i + 1 < len(argv):
            return argv[i + 1] if argv[i + 1] in names else DEFAULT_MODEL
        if a.startswith("--model="):
            v = a.split("=", 1)[1]
            return v if v in names else DEFAULT_MODEL
    return DEFAULT_MODEL


def main(argv=None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    from ._common import UsageError

    argv = list(sys.argv[1:] if argv is None else argv)
    ap = build_parser(_model_in(argv))
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # --help, --version (0) and usage errors (2)
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    try:
        from jaxgait import enable_compile_cache, enable_fast_compile

        enable_compile_cache()
        enable_fast_compile()
    except Exception:  # pragma: no cover - the cache is an optimisation only
        pass
    import warnings

    from ._common import spinning
    from ._interrupt import Interrupts

    with Interrupts(args.command) as intr, warnings.catch_warnings(), spinning(args):
        # the library's "interrupted: k of n cycles computed" warning: the command says it
        warnings.filterwarnings("ignore", message="interrupted:")
        args.interrupts = intr
        try:
            if args.command == "cycle":
                from ._cycle import run
            elif args.command == "sweep":
                from ._sweep import run
            elif args.command in ("lqr", "transient", "basin"):
                from ._control import run
            elif args.command == "survey":
                from ._survey import run
            elif args.command == "optimise":
                from ._optimise import run
            elif args.command == "animate":
                from ._animate import run
            else:
                from ._locus import run
            return run(args)
        except UsageError as e:
            print(f"jaxgait {args.command}: error: {e}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            intr.acknowledge()
            print(intr.line(intr.kept), file=sys.stderr)
            return intr.exit_code
