"""The ``jaxgait`` console script's entry point, kept outside the package on purpose.

Importing :mod:`jaxgait` imports JAX (1–3 s, longer on a loaded machine).  A Ctrl-C in that
window used to end in a raw ``KeyboardInterrupt`` traceback from inside JAX's import (and an
import interrupted half-way can crash the interpreter as it exits).  This module imports
nothing heavy: it holds a Ctrl-C (or a SIGTERM) back until the library has loaded, then prints
one line and exits 130 (the shell's code for SIGINT; 143 for SIGTERM), as an interrupt at any
later moment does (:mod:`jaxgait.cli._interrupt`).
"""
import signal
import sys

EXIT_CODE = 130
#: the signals held back, and the exit code of each (128 + the signal number)
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _install(handler) -> dict:
    """``handler`` for SIGINT and SIGTERM; **returns** the previous handlers (none outside the
    main thread, where Python cannot install any)."""
    previous = {}
    try:
        for sig in EXIT_CODES:
            previous[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread: nothing to hold back
        pass
    return previous


def _restore(previous: dict):
    for sig, old in previous.items():
        signal.signal(sig, old)


def main(argv=None) -> int:
    requested = []
    previous = _install(lambda signum, _: requested.append(signum))
    try:
        from jaxgait.cli import main as _main
    finally:
        _restore(previous)
    if requested:
        print("jaxgait: interrupted while loading the library (JAX); nothing was computed",
              file=sys.stderr, flush=True)
        return EXIT_CODES.get(requested[0], EXIT_CODE)

    def terminate(signum, frame):  # until the command installs its own handling
        requested.append(signum)
        raise KeyboardInterrupt

    previous = {}
    try:
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, terminate)
    except ValueError:
        pass
    try:
        return _main(argv)
    except KeyboardInterrupt:  # between the import and the command's own handling
        print("jaxgait: interrupted before the command started; nothing was computed",
              file=sys.stderr, flush=True)
        return EXIT_CODES.get(requested[0] if requested else signal.SIGINT, EXIT_CODE)
    finally:
        _restore(previous)


if __name__ == "__main__":
    sys.exit(main())
