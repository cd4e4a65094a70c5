"""Shared pieces of the command line: usage errors, ``--set`` parsing, output-path checks,
JSON conversion, failure reports."""
from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np

from jaxgait._validate import npz_json, writable_dir, writable_files


class UsageError(Exception):
    """A bad command line: printed as one line on stderr, exit code 2."""


# ------------------------------------------------------------------ --set
def parse_sets(items, model: str) -> dict[str, float]:
    """``["K_hip=0.3", ...]`` -> ``{"K_hip": 0.3}``, each name known to ``model`` and each value
    a number inside its allowed range (checked by the library's own parameter classes)."""
    from ._tables import params_for

    known = {p.name: p for p in params_for(model)}
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
        name, raw = (s.strip() for s in item.split("=", 1))
        if name == "gamma" and model == "walking":
            raise UsageError("--set gamma has no effect on the walker: the slope is solved for, "
                             "given the step angle alpha0 (--set alpha0=...); to prescribe the "
                             "slope, trace `jaxgait locus --model walking --param gamma`")
        if name not in known:
            raise UsageError(f"--set {name}: unknown {model} parameter; known: "
                             f"{', '.join(known)}")
        try:
            value = float(raw)
        except ValueError:
            raise UsageError(f"--set {name}={raw}: not a number; allowed {name} in "
                             f"{known[name].allowed}") from None
        _check_value(model, name, value, raw, known[name].allowed)
        out[name] = value
    return out


def _check_value(model, name, value, raw, allowed):
    try:
        check_params(model, {name: value})
    except UsageError as e:
        msg = str(e)
        if "lie in" not in msg and "must be <" not in msg:
            msg += f" (allowed {name} in {allowed})"
        raise UsageError(f"--set {name}={raw}: {msg}") from None


def check_params(model: str, sets: dict):
    """Build the model's parameters from ``sets`` (raises :class:`UsageError` with the
    library's one-line message); returns them (``RunningParams`` or ``(WalkerParams, α0)``)."""
    try:
        if model == "running":
            from jaxgait.running import RunningParams

            return RunningParams.create(**sets)
        from jaxgait.walking import WalkerParams

        from ._tables import WALKER_RANGES, range_string

        fields = {k: v for k, v in sets.items() if k != "alpha0"}
        alpha0 = sets.get("alpha0", 0.3)
        lo, hi, _, _ = WALKER_RANGES["alpha0"]
        if not (lo < alpha0 < hi):
            raise ValueError(f"alpha0 must lie in {range_string(*WALKER_RANGES['alpha0'])}, "
                             f"got {alpha0!r}")
        return WalkerParams(**fields), alpha0
    except (ValueError, TypeError) as e:
        raise UsageError(" ".join(str(e).split())) from None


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
    """``check(*args)`` (a :mod:`jaxgait._validate` check) with its refusal as a usage
    error."""
    try:
        return check(*args)
    except (TypeError, ValueError) as e:
        raise UsageError(" ".join(str(e).split())) from None


# ------------------------------------------------------------------ numbers
def check_finite(option: str, value: float):
    if not math.isfinite(value):
        raise UsageError(f"{option} must be a finite number, got {value}")


def complex_pairs(z):
    return [[float(np.real(v)), float(np.imag(v))] for v in np.ravel(z)]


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


def stable_ranges(p, deciding_abs):
    """``[(p_a, p_b), ...]`` where ``deciding_abs`` (N,) (the largest |z| of the modes that
    decide stability) is below 1: each interval with ``p_a ≤ p_b``, in increasing order
    (whichever way the branch ran)."""
    stable = np.asarray(deciding_abs) < 1.0
    ranges, start = [], None
    for i, s in enumerate(stable):
        if s and start is None:
            start = i
        if (not s or i == len(stable) - 1) and start is not None:
            end = i if s else i - 1
            a, b = float(p[start]), float(p[end])
            ranges.append((min(a, b), max(a, b)))
            start = None
    return sorted(ranges)


# ------------------------------------------------------------------ failures
def failure_text(code, hints: list[str], why: str | None = None) -> list[str]:
    """Lines saying what went wrong (the status in words), why, and what to try."""
    from jaxgait import status_kind, status_message, status_word

    word, message = status_word(code), status_message(code)
    if why is None:
        why = message.split(":", 1)[1].strip() if ":" in message else None
    if status_kind(code) == "flag":
        lines = [f"status: {word} — the solve converged, but the cycle is not physical"]
    elif "cycle" in word:
        lines = [f"status: {word}"]
    else:
        lines = [f"status: {word} — no steady cycle found"]
    if why:
        lines.append(f"why: {why}")
    for i, h in enumerate(hints):
        lines.append(("what to try: " if i == 0 else "         or: ") + h)
    return lines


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


def model_and_params(args, sets, alpha0_hint="--set alpha0=..."):
    """The gait model, its parameters and the pinned value from ``--model``, ``--set`` and
    ``--theta-ct`` (running: θ_CT; walking: α0, from ``--set alpha0``)."""
    if args.model == "running":
        from jaxgait.running import running_model

        params = check_params("running", sets)
        theta = 0.45 if args.theta_ct is None else args.theta_ct
        if not (0.0 < theta < math.pi / 2):
            raise UsageError(f"--theta-ct must lie in (0, π/2), got {theta:g}")
        return running_model(params), params, theta
    if args.theta_ct is not None:
        raise UsageError("--theta-ct is the running biped's take-off angle; the walker's step "
                         f"angle is alpha0 ({alpha0_hint})")
    from jaxgait.walking import ExactWalker, ExactWalkerParams

    walker, alpha0 = check_params("walking", sets)
    return ExactWalker(), ExactWalkerParams(walker=walker, gamma=0.0), alpha0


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
