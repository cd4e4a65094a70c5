"""Shared pieces of the command line: usage errors, ``--set`` parsing, output-path checks,
JSON conversion, failure reports."""
from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np

from jaxgait import npz_json, writable_dir, writable_files
from jaxgait.models import complex_pairs, failure_lines, get_model, model_names, stable_ranges

__all__ = ["complex_pairs", "stable_ranges"]  # (re-exported: the reports' helpers)


class UsageError(Exception):
    """A bad command line: printed as one line on stderr, exit code 2."""


# ------------------------------------------------------------------ models
def one_line(e) -> str:
    """An exception's message on one line."""
    return " ".join(str(e).split())


def spec_of(name: str):
    """The registered model ``name`` (a usage error naming the registered ones otherwise)."""
    try:
        return get_model(name)
    except ValueError as e:
        raise UsageError(one_line(e)) from None


def pinned_options() -> dict:
    """``{option: spec}``: the options that set a model's pinned coordinate (e.g.
    ``--theta-ct``), each of the model that declares it."""
    out = {}
    for name in model_names():
        spec = get_model(name)
        if spec.pinned_option is not None:
            out.setdefault(spec.pinned_option, spec)
    return out


def option_dest(option: str) -> str:
    """``"--theta-ct"`` → ``"theta_ct"`` (argparse's attribute)."""
    return option.lstrip("-").replace("-", "_")


def add_pinned_options(ap, what: str = "", exclude=()):
    """Add every registered model's pinned-coordinate option to parser ``ap``."""
    for option, spec in pinned_options().items():
        if option in exclude:
            continue
        p = spec.pinned
        ap.add_argument(option, type=float, default=None,
                        help=f"{spec.name}: {p.meaning}{what} (default {p.default:g})")


def pinned_given(args, spec):
    """The value of ``spec``'s pinned option on the command line (``None``: not given, or
    the model has none); a usage error for another model's pinned option."""
    for option, owner in pinned_options().items():
        value = getattr(args, option_dest(option), None)
        if value is None or owner is spec:
            continue
        instead = (f"its {spec.pinned.name} is set by "
                   + (f"{spec.pinned_option}" if spec.pinned_option else
                      f"--set {spec.pinned.name}=...") if spec.pinned is not None
                   else "it pins nothing")
        raise UsageError(f"{option} sets the {owner.title}'s {owner.pinned.meaning}; the "
                         f"{spec.title} has no such option ({instead})")
    return getattr(args, option_dest(spec.pinned_option), None) if spec.pinned_option else None


def check_pinned(spec, value, option: str | None = None):
    """The pinned value (the default when ``value`` is ``None``), range-checked (a usage
    error naming the option)."""
    if spec.pinned is None:
        return None
    v = spec.pinned.default if value is None else value
    if not spec.pinned.contains(v):
        raise UsageError(f"{option or spec.pinned_option or spec.pinned.name} must lie in "
                         f"{spec.pinned.allowed}, got {v:g}")
    return float(v)


# ------------------------------------------------------------------ --set
def parse_sets(items, spec) -> dict[str, float]:
    """``["K_hip=0.3", ...]`` -> ``{"K_hip": 0.3}``, each name a parameter of ``spec`` and each
    value a number inside its allowed range (checked by the model's own classes)."""
    known = {p.name: p for p in spec.parameters}
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
        name, raw = (s.strip() for s in item.split("=", 1))
        if name == spec.solved and name not in known:
            raise UsageError(f"--set {name} has no effect on the {spec.title}: {name} is "
                             f"solved for, {spec.solved_note}")
        if name not in known:
            raise UsageError(f"--set {name}: unknown {spec.name} parameter; known: "
                             f"{', '.join(known)}")
        if name in out:
            raise UsageError(f"--set {name} given twice; give each parameter once")
        try:
            value = float(raw)
        except ValueError:
            raise UsageError(f"--set {name}={raw}: not a number; allowed {name} in "
                             f"{known[name].allowed}") from None
        try:
            spec.check_value(name, value)
        except ValueError as e:
            raise UsageError(f"--set {name}={raw}: {one_line(e)}") from None
        out[name] = value
    return out


def check_params(spec, sets: dict, pinned=None):
    """Build ``spec``'s model from ``sets`` (a usage error with the library's one-line
    message); **returns** the :class:`jaxgait.models.Built`."""
    try:
        return spec.build(sets, pinned)
    except (ValueError, TypeError) as e:
        raise UsageError(one_line(e)) from None


def no_solved_set(spec, sets, command: str, instead: str = ""):
    """Refuse ``--set`` of the solved parameter where the command solves for it."""
    if spec.solved is not None and spec.solved in sets:
        raise UsageError(f"--set {spec.solved} has no effect on `jaxgait {command}`: "
                         f"{spec.solved} is solved for {spec.solved_note}{instead}")


# ------------------------------------------------------------------ output paths
def figure_formats() -> dict[str, str]:
    """Extensions matplotlib can write (``{"png": "Portable Network Graphics", ...}``)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return FigureCanvasBase.get_supported_filetypes()


def check_plot_path(path: str, option: str = "--plot"):
    """Refuse, before any computing, a figure path that cannot be written."""
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    formats = figure_formats()
    if not ext:
        raise UsageError(f"{option} {path}: give the file an extension, one of "
                         f"{', '.join('.' + k for k in formats)}")
    if ext not in formats:
        raise UsageError(f"{option} {path}: unsupported figure format .{ext}; matplotlib writes "
                         f"{', '.join('.' + k for k in formats)}")
    if os.path.isdir(path):
        raise UsageError(f"{option} {path}: is a directory; give a file name")
    _usage(writable_files, path, ("",), option)
    if os.path.exists(path):
        if not os.access(path, os.W_OK):
            raise UsageError(f"{option} {path}: the file exists and is not writable")
        return
    try:  # create it (and remove it again): the only sure test of a location
        with open(path, "xb"):
            pass
        os.remove(path)
    except OSError as e:
        raise UsageError(f"{option} {path}: cannot write there ({e.strerror})") from None


def check_out_dir(path: str, option: str = "--out"):
    """Refuse, before any computing, an output directory that cannot be written (an existing
    directory files can be created in, or a new one in an existing, writable directory:
    tried, not asked of ``os.access``, which says yes to root on ``/proc``)."""
    return _usage(writable_dir, path, option)


def check_out_files(path: str, option: str = "--out") -> str:
    """Refuse, before any computing, a ``FILE.npz`` + ``FILE.json`` result that cannot be
    written there; **returns** ``FILE`` (without ``.npz``)."""
    return _usage(npz_json, path, option)


def _usage(check, *args):
    """``check(*args)`` (one of jaxgait's path checks) with its refusal as a usage error."""
    try:
        return check(*args)
    except (TypeError, ValueError) as e:
        raise UsageError(" ".join(str(e).split())) from None


# ------------------------------------------------------------------ numbers
def check_finite(option: str, value: float):
    if not math.isfinite(value):
        raise UsageError(f"{option} must be a finite number, got {value}")


def jsonable(obj):
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)  # "inf" / "nan": JSON has no infinities
    return obj


# ------------------------------------------------------------------ failures
def failure_text(code, hints: list[str], why: str | None = None) -> list[str]:
    """Lines saying what went wrong (the status in words), why, and what to try."""
    return failure_lines(code, hints, why)


def print_lines(lines, file=None):
    for line in lines:
        print(line, file=file or sys.stdout)


# ------------------------------------------------------------------ long work, Ctrl-C
def working(args, what: str):
    """One line on stderr as the work starts: a cold run spends its first 20–90 s compiling,
    and says so rather than printing nothing; on a terminal a spinner with the elapsed time
    follows until the command writes anything else (a progress bar, its results)."""
    import sys

    print(f"jaxgait {args.command}: {what} — compiling … (a first run compiles for up to a "
          f"minute or two; later runs reuse the compilation cache; Ctrl-C stops)",
          file=sys.stderr, flush=True)
    spinner = getattr(args, "spinner", None)
    if spinner is not None:
        spinner.start()


class Spinner:
    """``compiling … / 12 s`` rewritten in place on a terminal (``stream.isatty()``; never in
    a log or a pipe) every ``interval`` seconds, from :meth:`start` until :meth:`stop` — which
    :class:`StopOnWrite` calls as soon as the command writes anything else."""

    FRAMES = "|/-\\"

    def __init__(self, stream, interval: float = 0.25):
        import threading

        self.stream, self.interval = stream, interval
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = None
        self._width = 0

    def start(self):
        import threading

        if self._thread is not None or self._stop.is_set():
            return
        try:
            tty = self.stream.isatty()
        except (AttributeError, ValueError):
            tty = False
        if tty:
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()

    def _run(self):
        import time

        t0, i = time.monotonic(), 0
        while not self._stop.wait(self.interval):
            with self._lock:
                if self._stop.is_set():
                    return
                text = f"  {self.FRAMES[i % 4]} compiling … {time.monotonic() - t0:.0f} s"
                self.stream.write("\r" + text)
                self.stream.flush()
                self._width = len(text)
            i += 1

    def stop(self):
        """Stop for good and clear the spinner's line (idempotent, any thread)."""
        if self._stop.is_set():
            return
        self._stop.set()
        with self._lock:
            if self._width:
                self.stream.write("\r" + " " * self._width + "\r")
                self.stream.flush()
                self._width = 0


@contextlib.contextmanager
def spinning(args):
    """For the command's duration: ``args.spinner`` (started by :func:`working`), and
    ``sys.stdout``/``sys.stderr`` wrapped so that any write stops it first."""
    out, err = sys.stdout, sys.stderr
    args.spinner = Spinner(err)
    sys.stdout, sys.stderr = StopOnWrite(out, args.spinner), StopOnWrite(err, args.spinner)
    try:
        yield args.spinner
    finally:
        args.spinner.stop()
        sys.stdout, sys.stderr = out, err


class StopOnWrite:
    """A text stream that stops ``spinner`` before its first write (so the spinner never
    shares a line with output or a progress bar); everything else is the wrapped stream's."""

    def __init__(self, inner, spinner: Spinner):
        self._inner, self._spinner = inner, spinner

    def write(self, s):
        if s:
            self._spinner.stop()
        return self._inner.write(s)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def interrupted(args) -> bool:
    """Whether a Ctrl-C came during the last library call (which then returned what it had);
    if so the command has control again: it acknowledges it and keeps what it has."""
    intr = getattr(args, "interrupts", None)
    if intr is None or not intr.requested:
        return False
    intr.acknowledge()
    return True


def stop_if_interrupted(args, kept: str | None = None):
    """After a library call: a Ctrl-C during it ends the command here (exit 130, one line)."""
    if interrupted(args):
        if kept is not None:
            args.interrupts.kept = kept
        raise KeyboardInterrupt


# ------------------------------------------------------------------ shared by sweep, survey, control
def parse_range(item):
    """``NAME=LOW:HIGH`` → ``(name, (low, high))`` (a usage error otherwise)."""
    if "=" not in item or ":" not in item:
        raise UsageError(f"--range expects NAME=LOW:HIGH, got {item!r}")
    name, spec = (s.strip() for s in item.split("=", 1))
    try:
        lo, hi = (float(v) for v in spec.split(":"))
    except ValueError:
        raise UsageError(f"--range {item}: expected NAME=LOW:HIGH with numbers") from None
    return name, (lo, hi)


def model_and_params(args, sets):
    """``(model, params, pinned value)`` of ``args.model`` from ``--set`` values ``sets`` and
    the model's pinned option."""
    spec = spec_of(args.model)
    pinned = check_pinned(spec, pinned_given(args, spec))
    built = check_params(spec, sets, pinned)
    return built.model, built.params, built.pinned


def save_figure(fig, path, dpi=120):
    """Write a matplotlib figure to ``path`` (a usage error, exit 2, if it cannot be written)
    and close it."""
    import matplotlib.pyplot as plt

    try:
        fig.savefig(path, dpi=dpi)
    except OSError as e:
        raise UsageError(f"--plot {path}: could not write the figure ({e.strerror or e})") \
            from None
    finally:
        plt.close(fig)


# ------------------------------------------------------------------ help tables
def format_table(rows) -> str:
    """A model's parameters (:class:`jaxgait.models.Parameter` records) as a text table."""
    w_name = max(len(r.name) for r in rows)
    w_sym = max([len("symbol")] + [len(r.symbol) for r in rows])
    w_rng = max(len(r.allowed) for r in rows)
    lines = [f"  {'name':{w_name}s}  {'symbol':{w_sym}s}  {'default':>8s}  "
             f"{'allowed':{w_rng}s}  meaning"]
    for r in rows:
        d = "—" if r.default is None else f"{r.default:g}"
        lines.append(f"  {r.name:{w_name}s}  {r.symbol:{w_sym}s}  {d:>8s}  "
                     f"{r.allowed:{w_rng}s}  {r.meaning}")
    return "\n".join(lines)
