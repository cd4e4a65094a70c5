"""Deprecated aliases (one release): old public names that warn and lead to their front door.

A package whose old name was replaced keeps it for one release in a table ``{old: (new
object, "its front door's dotted name")}`` read by the package's module-level
``__getattr__`` (:func:`module_getattr`): reading the old name (``W.steady_cycle`` or
``from jaxgait.walking import steady_cycle``) emits a ``DeprecationWarning`` that points at
the caller's line and names the replacement, and returns the front door itself, so the old
call computes exactly what the new one does.  An old name whose *signature* differs
(``running.solve_cycle`` took no model) is a thin function that warns with :func:`warn` when
called and calls its front door.
"""
from __future__ import annotations

import warnings

#: every message reads "jaxgait.<old> is deprecated and will be removed in the next release;
#: use <new>" (pyproject's pytest filterwarnings turns exactly these into errors: a caller in
#: the repository must use the front door)
PHRASE = "is deprecated and will be removed in the next release"


def message(old: str, new: str) -> str:
    return f"{old} {PHRASE}; use {new}"


def warn(old: str, new: str, stacklevel: int = 3) -> None:
    """``DeprecationWarning`` "``old`` is deprecated …; use ``new``" (``stacklevel`` 3: the
    caller of the function that calls this)."""
    warnings.warn(message(old, new), DeprecationWarning, stacklevel=stacklevel)


def module_getattr(module: str, table: dict):
    """A module-level ``__getattr__`` for ``module`` serving the deprecated names of
    ``table`` (``{old: (object, "front door's dotted name")}``)."""

    def __getattr__(name):
        if name in table:
            obj, new = table[name]
            warnings.warn(message(f"{module}.{name}", new), DeprecationWarning, stacklevel=2)
            return obj
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__
