"""Test functions and the location of their sign changes along a branch."""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from ._branch import SpecialPoint

FOLD = "fold"


@dataclasses.dataclass(frozen=True)
class TestFunction:
    """A monitored test function with optional host-side checks.

    A plain callable in ``test_functions`` is the same as ``TestFunction(fn)``.

    **Arguments:**

    - `fn`: ``fn(u, p, extras, *args) -> scalar`` (JAX-traceable; evaluated inside the jitted
      corrector at every point).  A sign change between consecutive points marks a special point.
    - `validate`: optional host-side ``validate(u, p, extras) -> bool`` called at the located
      point (numpy arguments); points for which it is ``False`` are discarded (e.g. the spurious
      Neimark-Sacker crossings of real reciprocal pairs).
    - `skip_at_fold`: discard a sign change in an interval where the fold test (the
      ``p``-component of the tangent) also changes sign, i.e. the zero is the fold itself.
    """

    __test__ = False  # not a pytest class

    fn: Callable
    validate: Callable | None = None
    skip_at_fold: bool = False


def as_test_functions(test_functions: Any) -> tuple:
    """Normalise the user ``test_functions`` to a hashable tuple of ``(name, TestFunction)``."""
    if test_functions is None:
        return ()
    if not isinstance(test_functions, dict):
        raise ValueError(
            "test_functions must be a dict {name: fn(u, p, extras) -> scalar}, got "
            f"{type(test_functions).__name__}"
        )
    out = []
    for name, fn in test_functions.items():
        if not isinstance(name, str) or name == FOLD:
            raise ValueError(
                f"test_functions keys must be str other than the reserved {FOLD!r}, got {name!r}"
            )
        if not isinstance(fn, TestFunction):
            if not callable(fn):
                raise ValueError(f"test_functions[{name!r}] must be callable, got {fn!r}")
            fn = TestFunction(fn)
        out.append((name, fn))
    return tuple(out)


def test_value(out: dict, name: str) -> float:
    """The value of test `name` in a corrector output (``fold`` is the tangent's p-component)."""
    if name == FOLD:
        return float(out["t"][-1])
    return float(out["tests"][name])


def _changes_sign(a: float, b: float) -> bool:
    return bool(np.isfinite(a) and np.isfinite(b) and a != 0.0 and (a > 0.0) != (b > 0.0))


def _interpolate(oa: dict, ob: dict, a: float, b: float, s: float) -> np.ndarray:
    """Linear interpolation between the bracket ends (a better Newton start than the tangent
    predictor once the bracket is small, e.g. close to singular points)."""
    xa, xb = np.asarray(oa["x"]), np.asarray(ob["x"])
    return xa + (s - a) / (b - a) * (xb - xa)


def locate(
    point_at: Callable[[float], dict],
    name: str,
    out_a: dict,
    out_b: dict,
    s_b: float,
    value: Callable[[dict], float],
    tol: float,
    max_iter: int = 100,
) -> tuple[dict, float, float]:
    """Locate a sign change of ``value`` along the branch by the Illinois (regula falsi) method.

    **Arguments:**

    - `point_at`: ``(s, guess) -> corrector output`` of the point at arclength ``s`` from the
      interval start, Newton started from ``guess``.
    - `name`: unused except for error messages.
    - `out_a`, `out_b`: corrector outputs at ``s = 0`` and ``s = s_b`` (opposite signs).
    - `s_b`: arclength of the interval end.
    - `value`: maps a corrector output to the scalar whose sign changes.
    - `tol`: stop when the bracket is narrower than `tol` in arclength.

    **Returns:** ``(out, s, bracket)``: the bracket end with the smaller ``|value|``, its
    arclength and the final bracket width.
    """
    a, b = 0.0, float(s_b)
    fa, fb = value(out_a), value(out_b)
    ga, gb = fa, fb  # Illinois-modified values used in the secant formula
    oa, ob = out_a, out_b
    side = 0
    for _ in range(max_iter):
        if abs(b - a) <= tol:
            break
        s = b - gb * (b - a) / (gb - ga)
        if not (min(a, b) < s < max(a, b)):
            s = 0.5 * (a + b)
        o = point_at(s, _interpolate(oa, ob, a, b, s))
        if not bool(o["converged"]):
            s = 0.5 * (a + b)
            o = point_at(s, _interpolate(oa, ob, a, b, s))
            if not bool(o["converged"]):
                break
        fs = value(o)
        if not np.isfinite(fs):
            break
        if fs == 0.0:
            a = b = s
            oa = ob = o
            fa = fb = 0.0
            break
        if (fs > 0.0) == (fb > 0.0):
            b, fb, gb, ob = s, fs, fs, o
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, fa, ga, oa = s, fs, fs, o
            if side == +1:
                gb *= 0.5
            side = +1
    bracket = abs(b - a)
    if abs(fa) <= abs(fb):
        return oa, a, bracket
    return ob, b, bracket


def find_special_points(
    point_at: Callable[[float], dict],
    out_a: dict,
    out_b: dict,
    s_b: float,
    index: int,
    tests: tuple,
    tol: float,
) -> list[SpecialPoint]:
    """All special points in one branch interval, sorted by arclength.

    **Arguments:**

    - `point_at`: ``(s, guess) -> corrector output`` along the interval (``s = 0`` is point
      `index`).
    - `out_a`, `out_b`: outputs at the interval ends; `s_b` the end's arclength.
    - `index`: branch index of the interval start.
    - `tests`: tuple of ``(name, TestFunction)`` (the fold test is always monitored).
    - `tol`: location tolerance in arclength.

    **Returns:** list of :class:`SpecialPoint`.
    """
    found = []
    fold_changed = _changes_sign(test_value(out_a, FOLD), test_value(out_b, FOLD))
    names = [(FOLD, None)] + list(tests)
    for name, tf in names:
        va, vb = test_value(out_a, name), test_value(out_b, name)
        if not _changes_sign(va, vb):
            continue
        if tf is not None and tf.skip_at_fold and fold_changed:
            continue
        out, s, bracket = locate(point_at, name, out_a, out_b, s_b,
                                 lambda o, n=name: test_value(o, n), tol)
        x = np.asarray(out["x"])
        sp = SpecialPoint(
            kind=name,
            p=float(x[-1]),
            u=x[:-1].copy(),
            index=int(index),
            test_value=test_value(out, name),
            extras=out["extras"],
            tangent=np.asarray(out["t"]).copy(),
            bracket=float(bracket),
        )
        if tf is not None and tf.validate is not None:
            if not bool(tf.validate(sp.u, sp.p, sp.extras)):
                continue
        found.append((s, sp))
    found.sort(key=lambda item: item[0])
    return [sp for _, sp in found]
