"""The numerical options of a continuation run, one frozen dataclass for :func:`trace`,
:func:`trace_batch` and the two-parameter tracers."""
from __future__ import annotations

import dataclasses
import warnings

from . import _checks


@dataclasses.dataclass(frozen=True)
class ContinuationOptions:
    """Step-size control, tolerances, step budget and progress display of a continuation
    (``trace(f, u0, p0, p_min=..., p_max=..., options=ContinuationOptions(ds=0.05,
    max_steps=200))``).  Checked once, at construction: a bad field is a ``ValueError``
    naming it and its allowed range.

    - ``ds``: the initial arclength step, ``0 < ds < inf``;
    - ``max_steps``: the most accepted steps of a branch, an integer ``>= 1``;
    - ``ds_min``, ``ds_max``: the bounds of the adaptive step, ``0 < ds_min <= ds <= ds_max
      < inf``; ``None``: ``1e-4 ds`` and ``10 ds``.  The step grows by 1.5 after a corrector
      that converged in at most 4 Jacobian evaluations and halves on a failure; a branch
      whose step would fall below ``ds_min`` ends with ``"corrector_failed"``;
    - ``newton_tol``: the corrector's tolerance, ``0 < newton_tol < inf``: converged when
      ``max|residual| <= newton_tol``, or after an update with ``max|dx| <= newton_tol (1 +
      max|x|)``;
    - ``max_newton``: the corrector's most Jacobian evaluations per point, an integer
      ``>= 1``;
    - ``locate_tol``: the arclength tolerance of special-point location (test-function sign
      changes, regime changes), ``0 < locate_tol < inf``;
    - ``progress``: show a tqdm progress bar (``True`` / ``False``).
    """

    ds: float
    max_steps: int
    ds_min: float | None = None
    ds_max: float | None = None
    newton_tol: float = 1e-10
    max_newton: int = 10
    locate_tol: float = 1e-10
    progress: bool = False

    def __post_init__(self):
        ds = _checks.positive_float("ds", self.ds)
        _checks.step_limits(ds, self.ds_min, self.ds_max)  # range checks, defaults not stored
        _checks.positive_int("max_steps", self.max_steps)
        _checks.positive_float("newton_tol", self.newton_tol)
        _checks.positive_int("max_newton", self.max_newton)
        _checks.positive_float("locate_tol", self.locate_tol)
        if not isinstance(self.progress, bool):
            raise ValueError(f"progress must be True or False, got {self.progress!r}")


FIELDS = tuple(f.name for f in dataclasses.fields(ContinuationOptions))
_REQUIRED = ("ds", "max_steps")


def _is_default(options: ContinuationOptions, name: str) -> bool:
    field = next(f for f in dataclasses.fields(ContinuationOptions) if f.name == name)
    return field.default is not dataclasses.MISSING and getattr(options, name) == field.default


def resolve(options, legacy: dict, where: str, *, warn: bool = True,
            stacklevel: int = 3) -> ContinuationOptions:
    """The options of a call: ``options`` with the deprecated keywords ``legacy`` (the
    fields of :class:`ContinuationOptions` given one by one) merged in.

    A keyword that is not a field is a ``TypeError`` (as Python's own); ``options`` not a
    :class:`ContinuationOptions`, a field given both ways (``ds``, ``max_steps``, or one whose
    value in ``options`` is not the default), or ``ds``/``max_steps`` given neither way is a
    ``ValueError``.  With ``warn``, any keyword given emits a ``DeprecationWarning`` (at
    ``stacklevel``, the caller of ``where``)."""
    unknown = sorted(set(legacy) - set(FIELDS))
    if unknown:
        raise TypeError(f"{where}() got unexpected keyword argument(s) {unknown}")
    if options is not None and not isinstance(options, ContinuationOptions):
        raise ValueError(f"options must be a continuation.ContinuationOptions, got "
                         f"{type(options).__name__}")
    if legacy and warn:
        given = ", ".join(f"{k}=..." for k in legacy)
        warnings.warn(f"{where}({given}): these keywords are deprecated and will be removed in "
                      f"the next release; pass options=continuation.ContinuationOptions("
                      f"{given}) instead", DeprecationWarning, stacklevel=stacklevel)
    if "progress" in legacy:  # the keyword took any truth value
        legacy = dict(legacy, progress=bool(legacy["progress"]))
    if options is None:
        missing = [k for k in _REQUIRED if k not in legacy]
        if missing:
            raise ValueError(f"{where}() needs options=continuation.ContinuationOptions(ds=..., "
                             f"max_steps=...) (missing: {', '.join(missing)})")
        return ContinuationOptions(**legacy)
    both = [k for k in legacy if not _is_default(options, k)]
    if both:
        raise ValueError(f"{', '.join(both)} given both in options and as keyword(s) to "
                         f"{where}(); give each field once, in options")
    return dataclasses.replace(options, **legacy) if legacy else options


def pop_legacy(kwargs: dict) -> dict:
    """Remove and return the entries of ``kwargs`` that are :class:`ContinuationOptions`
    fields."""
    return {k: kwargs.pop(k) for k in list(kwargs) if k in FIELDS}
