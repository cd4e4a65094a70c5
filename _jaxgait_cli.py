"""The ``jaxgait`` console script's entry point, kept outside the package on purpose.

Importing :mod:`jaxgait` imports JAX (1–3 s, longer on a loaded machine).  A Ctrl-C in that
window used to end in a raw ``KeyboardInterrupt`` traceback from inside JAX's import (and an
import interrupted half-way can crash the interpreter as it exits).  This module imports
nothing heavy: it holds a Ctrl-C back until the library has loaded, then prints one line and
exits 130 (the shell's code for SIGINT), as an interrupt at any later moment does
(:mod:`jaxgait.cli._interrupt`).
"""
import signal
import sys

EXIT_CODE = 130


def main(argv=None) -> int:
    requested = []
    try:
        previous = signal.signal(signal.SIGINT, lambda *_: requested.append(True))
    except ValueError:  # not the main thread: nothing to hold back
        previous = None
    try:
        from jaxgait.cli import main as _main
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if requested:
        print("jaxgait: interrupted while loading the library (JAX); nothing was computed",
              file=sys.stderr, flush=True)
        return EXIT_CODE
    try:
        return _main(argv)
    except KeyboardInterrupt:  # between the import and the command's own handling
        print("jaxgait: interrupted before the command started; nothing was computed",
              file=sys.stderr, flush=True)
        return EXIT_CODE


if __name__ == "__main__":
    sys.exit(main())
