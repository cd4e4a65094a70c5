"""SIGTERM as Ctrl-C for long Python drivers (the command line has its own handling,
:mod:`jaxgait.cli._interrupt`, built on the same idea)."""
from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["sigterm_as_interrupt"]


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, a SIGTERM (what ``kill``, ``timeout`` and batch schedulers send
    before SIGKILL) raises ``KeyboardInterrupt`` as a Ctrl-C does, so the library's stopping
    points keep what was computed: :func:`~jaxgait.gait.find_cycle` returns the cycles
    solved, a family its branch so far, :func:`~jaxgait.sweep.run_sweep` its finished chunks
    (the same call resumes), :func:`~jaxgait.design.optimise` its history.  A no-op outside
    the main thread (where Python cannot install signal handlers).

    **Yields** a list, empty until a SIGTERM arrives (then ``[signal.SIGTERM]``): a driver
    that caught the interrupt can tell the two apart, e.g. to exit with 143 (128 + 15), as
    the command line does, rather than 130::

        with jaxgait.sigterm_as_interrupt() as got:
            ds = jaxgait.sweep.run_sweep(model, params, definition, "atlas.zarr")
        if got:
            sys.exit(143)
    """
    got: list = []

    def handler(signum, frame):
        first = not got
        got.append(signal.Signals(signum))
        if first:  # once: a second SIGTERM does not interrupt the keeping of the results
            raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield got
    finally:
        signal.signal(signal.SIGTERM, previous)
