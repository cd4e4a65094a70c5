"""Ctrl-C (SIGINT) and SIGTERM for the command line: one behaviour at every moment.

SIGTERM (what ``kill``, ``timeout`` and batch schedulers send before SIGKILL) is handled
exactly as Ctrl-C — the same stopping points, the same one line, what was computed kept —
and ends the command with 143 (128 + 15) where Ctrl-C ends it with 130 (128 + 2), the
codes a shell reports for a process those signals ended.

The library already stops cleanly where it can (``find_cycle`` returns the cycles solved,
the rest ``INTERRUPTED``; ``continuation.trace`` returns the branch so far), but a Ctrl-C can
also arrive while the main thread (or a worker it waits for) is inside an XLA compilation,
which cannot be stopped and only returns after 20–90 s.  So:

- the Python handler records the request and raises ``KeyboardInterrupt`` (the library's
  own stopping points take it from there) — once; later signals are only recorded while the
  command keeps what it has (:meth:`Interrupts.protect`);
- the command checks :attr:`Interrupts.requested` after each library call and, if set,
  acknowledges it (:meth:`Interrupts.acknowledge`), writes what was computed, prints one line
  and exits 130 (the shell's code for SIGINT);
- a watchdog thread sees the signal at once (``signal.set_wakeup_fd``: the C-level handler
  writes a byte even while the main thread is inside a compiler call) and, if the command has
  not acknowledged it within :data:`GRACE_S` (a compilation in progress), or at a second
  Ctrl-C before it has, prints the one line and ends the process with 130 (143 for a
  SIGTERM) — nothing was computed yet that could be kept.
"""
from __future__ import annotations

import os
import select
import signal
import socket
import sys
import threading
import time

#: seconds the command has, after a Ctrl-C, to regain control before the watchdog ends it
GRACE_S = 3.0
#: the signals handled, and the exit code of a command each one stopped (128 + the signal)
SIGNALS = (signal.SIGINT, signal.SIGTERM)
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
EXIT_CODE = EXIT_CODES[signal.SIGINT]


class Interrupts:
    """Context manager installing the handling above (a no-op outside the main thread)."""

    def __init__(self, command: str):
        self.command = command
        self.requested = False
        #: the first signal received (``signal.SIGINT`` or ``signal.SIGTERM``), or ``None``
        self.signum = None
        self._ack = threading.Event()
        self._protected = False
        self._signals = 0
        self._simulated = 0  # re-deliveries by interrupt_main (not the user's Ctrl-C)
        self._redeliver = False
        self._redeliver_request = threading.Event()
        self._active = False
        #: what the command has kept, for the line printed when it stops
        self.kept = "nothing was computed yet that could be kept; nothing written"

    # ------------------------------------------------------------------ the command's side
    def acknowledge(self):
        """The command has control after a Ctrl-C: no forced exit; further ones are only
        recorded while it writes what it has."""
        self._ack.set()
        self._protected = True

    def protect(self):
        """From here on a Ctrl-C is only recorded (the command is writing its results)."""
        self._protected = True

    @property
    def exit_code(self) -> int:
        """130 after a Ctrl-C (or none yet), 143 after a SIGTERM."""
        return EXIT_CODES.get(self.signum, EXIT_CODE)

    def line(self, what: str) -> str:
        by = " (SIGTERM)" if self.signum == signal.SIGTERM else ""
        return f"jaxgait {self.command}: interrupted{by} — {what}"

    # ------------------------------------------------------------------ installation
    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        self._r, self._w = socket.socketpair()
        self._r.setblocking(False)
        self._w.setblocking(False)
        try:
            self._old_fd = signal.set_wakeup_fd(self._w.fileno(), warn_on_full_buffer=False)
        except (ValueError, OSError):  # pragma: no cover - not the main interpreter
            self._r.close()
            self._w.close()
            return self
        self._old_handlers = {sig: signal.signal(sig, self._handler) for sig in SIGNALS}
        self._old_hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True,
                                        name="jaxgait-sigint-watchdog")
        self._thread.start()
        self._active = True
        return self

    def __exit__(self, *exc):
        if not self._active:
            return False
        self._stop.set()
        for sig, old in self._old_handlers.items():
            signal.signal(sig, old)
        sys.unraisablehook = self._old_hook
        signal.set_wakeup_fd(self._old_fd)
        self._thread.join(1.0)
        self._r.close()
        self._w.close()
        self._active = False
        return False

    def _handler(self, signum, frame):
        first = not self.requested or self._redeliver
        if self.signum is None and not self._redeliver:
            self.signum = signal.Signals(signum)
        self.requested = True
        self._redeliver = False
        if first and not self._protected:
            raise KeyboardInterrupt

    def _unraisable(self, unraisable):
        """A KeyboardInterrupt raised where Python cannot propagate it (a garbage-collector
        callback of jaxlib, a ``__del__``) is swallowed with an "Exception ignored" traceback:
        raise it again at the main thread's next step instead, silently."""
        if (issubclass(unraisable.exc_type, KeyboardInterrupt) and self.requested
                and not self._protected):
            # not from here (the handler would run at once, inside this hook): the watchdog
            # thread asks for it, and the main thread takes it at its next step
            self._redeliver = True
            self._redeliver_request.set()
            return
        self._old_hook(unraisable)

    def _watch(self):
        deadline = None
        while not self._stop.is_set():
            ready, _, _ = select.select([self._r], [], [], 0.05)
            if ready:
                try:
                    data = self._r.recv(64)
                except (BlockingIOError, OSError):
                    data = b""
                self._signals += sum(1 for b in data if b in SIGNALS)
                taken = min(self._simulated, max(self._signals - 1, 0))
                self._simulated -= taken
                self._signals -= taken
                if self._signals and deadline is None:
                    deadline = time.monotonic() + GRACE_S
            if self._redeliver_request.is_set():
                import _thread

                self._redeliver_request.clear()
                self._simulated += 1
                _thread.interrupt_main()
            if deadline is None or self._ack.is_set():
                continue
            if self._signals >= 2 or time.monotonic() >= deadline:
                self._force_exit()

    def _force_exit(self):
        try:
            sys.stdout.flush()
        except Exception:  # noqa: BLE001 - exiting anyway
            pass
        msg = self.line("stopped during a compilation or a call that cannot be cut short; "
                        "nothing computed yet was kept, nothing written")
        try:
            sys.stderr.write("\n" + msg + "\n")
            sys.stderr.flush()
        except Exception:  # noqa: BLE001
            pass
        os._exit(self.exit_code)
