"""Two-parameter continuation of folds, flips and Neimark-Sacker points (minimally augmented).

The codimension-one point is continued in ``(p, q)`` as the branch of the augmented system
``G(u, p; q) = [F(u, p, q); psi(u, p, q)] = 0`` with unknowns ``(u, p)`` and ``q`` the
continuation parameter, traced by the same :func:`trace` core.  ``psi`` is the bordered
test function: with a matrix ``M(u, p, q)`` that is singular exactly at the bifurcation,

``[[M, b], [c^T, 0]] [v; s] = [0; 1]``,   ``psi = s``,

where ``b``/``c`` are the left/right singular vectors of the smallest singular value of ``M`` at the
start point (fixed along the curve).  ``s`` vanishes exactly where ``M`` is singular and is
regular there (unlike ``det M``).  ``M`` is

- fold of ``F(u, p, q) = 0``: ``F_u``;
- flip of a map ``g``: ``g_u + I``;
- Neimark-Sacker of a map ``g``: ``C2(g_u) - I`` with ``C2`` the second compound (bialternate)
  matrix, whose eigenvalues are ``l_i l_j, i < j`` (it is also singular at real reciprocal
  pairs, "neutral saddles": the traced curve continues through them; check the multipliers).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks
from ._branch import Branch, SpecialPoint
from ._fixed_point import compound2
from ._options import ContinuationOptions, pop_legacy, resolve
from ._palc import trace

_KINDS = ("fold", "flip", "neimark_sacker")


def _matrix(kind: str, fu):
    n = fu.shape[0]
    if kind == "fold":
        return fu
    gu = fu + jnp.eye(n, dtype=fu.dtype)  # F = g - u
    if kind == "flip":
        return gu + jnp.eye(n, dtype=fu.dtype)
    c2 = compound2(gu)
    return c2 - jnp.eye(c2.shape[0], dtype=fu.dtype)


@dataclasses.dataclass(frozen=True, eq=False)
class _Augmented:
    """``G(U, q, *args)`` with ``U = (u, p)``: the residual and the bordered test function."""

    kind: str
    residual: Callable  # F(u, p, q, *args)
    b: Any
    c: Any

    def psi(self, u, p, q, *args):
        fu = jax.jacfwd(self.residual)(u, p, q, *args)
        m = _matrix(self.kind, fu)
        k = m.shape[0]
        bord = jnp.concatenate(
            [
                jnp.concatenate([m, self.b[:, None]], axis=1),
                jnp.concatenate([self.c, jnp.zeros((1,), m.dtype)])[None, :],
            ],
            axis=0,
        )
        rhs = jnp.zeros((k + 1,), m.dtype).at[-1].set(1.0)
        return jnp.linalg.solve(bord, rhs)[-1]

    def __call__(self, big_u, q, *args):
        u, p = big_u[:-1], big_u[-1]
        f = self.residual(u, p, q, *args)
        return jnp.concatenate([f, jnp.reshape(self.psi(u, p, q, *args), (1,))])


@dataclasses.dataclass(frozen=True, eq=False)
class _MapResidual:
    g: Callable

    def __call__(self, u, p, q, *args):
        return self.g(u, p, q, *args) - u


@dataclasses.dataclass(frozen=True, eq=False)
class _SplitExtras:
    fn: Callable

    def __call__(self, big_u, q, *args):
        return self.fn(big_u[:-1], big_u[-1], q, *args)


def trace_codim1(
    kind: str,
    fn: Callable,
    point,
    q0,
    *,
    q_min: float,
    q_max: float,
    ds: float | None = None,
    max_steps: int | None = None,
    direction: int = 1,
    options: ContinuationOptions | None = None,
    extras_fn: Callable | None = None,
    args: tuple = (),
    **trace_kwargs,
) -> Branch:
    """Continue a fold, flip or Neimark-Sacker point in two parameters ``(p, q)``.

    **Arguments:**

    - `kind`: ``"fold"``, ``"flip"`` or ``"neimark_sacker"``.
    - `fn`: for ``"fold"`` the residual ``F(u, p, q, *args) -> (n,)``; for ``"flip"`` and
      ``"neimark_sacker"`` the map ``g(u, p, q, *args) -> (n,)`` (fixed points ``g(u) = u``).
    - `point`: a :class:`SpecialPoint` (from a branch traced at ``q = q0``) or a tuple
      ``(u, p)`` close to the bifurcation; it is refined by Newton at ``q0``.
    - `q0`: the second parameter at `point`.
    - `q_min`, `q_max`: window of ``q``; `direction` orients ``q``.
    - `options`: a :class:`ContinuationOptions` as in :func:`trace`; or its fields as keywords
      (`ds`, `max_steps` and, among `trace_kwargs`, ``ds_min``, ``ds_max``, ``newton_tol``,
      ``max_newton``, ``locate_tol``, ``progress``), merged into it (a field given both ways
      is a ``ValueError``).
    - `extras_fn`: optional ``extras_fn(u, p, q, *args)`` stored per point.
    - `trace_kwargs`: further :func:`trace` keywords (``status_fn``, ``callback``,
      ``test_functions``); functions given there receive the augmented state ``U = (u, p)``
      and ``q``.

    **Returns:** a :class:`Branch` of the augmented problem: ``branch.u[:, :-1]`` is ``u``,
    ``branch.u[:, -1]`` is ``p`` and ``branch.p`` is ``q``.  ``extras["psi"]`` is absent; the
    test function is the last residual component and is zero on the curve.
    """
    legacy = dict({k: v for k, v in (("ds", ds), ("max_steps", max_steps)) if v is not None},
                  **pop_legacy(trace_kwargs))
    options = resolve(options, legacy, "trace_codim1", warn=False)
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
    if not callable(fn):
        raise ValueError(f"fn must be callable, got {fn!r}")
    if isinstance(point, SpecialPoint):
        u_star, p_star = point.u, point.p
    else:
        try:
            u_star, p_star = point
        except (TypeError, ValueError):
            raise ValueError("point must be a SpecialPoint or a tuple (u, p)") from None
    u_star = _checks.vector("point.u", u_star)
    p_star = _checks.finite_float("point.p", p_star)
    q0 = _checks.finite_float("q0", q0)
    _checks.bounds(q_min, q_max, q0, names=("q_min", "q_max", "q0"))
    args = tuple(args)
    residual = fn if kind == "fold" else _MapResidual(fn)
    n = u_star.shape[0]
    if kind == "neimark_sacker" and n < 2:
        raise ValueError(f"neimark_sacker needs a state of dimension n >= 2, got n = {n}")
    fu = np.asarray(jax.jacfwd(residual)(jnp.asarray(u_star), jnp.asarray(p_star), q0, *args))
    if fu.shape != (n, n) or not np.all(np.isfinite(fu)):
        raise ValueError(f"fn must return a finite array of shape ({n},) at point")
    m = np.asarray(_matrix(kind, jnp.asarray(fu)))
    left, _, right_t = np.linalg.svd(m)
    aug = _Augmented(kind, residual, jnp.asarray(left[:, -1]), jnp.asarray(right_t[-1]))
    big_u0 = np.concatenate([u_star, [p_star]])
    return trace(aug, big_u0, q0, p_min=q_min, p_max=q_max, direction=direction,
                 options=options, extras_fn=None if extras_fn is None else _SplitExtras(extras_fn),
                 args=args, **trace_kwargs)


def trace_fold(f: Callable, point, q0, **kwargs) -> Branch:
    """Fold curve of ``f(u, p, q) = 0`` in ``(p, q)``: :func:`trace_codim1` with ``"fold"``."""
    return trace_codim1("fold", f, point, q0, **kwargs)


def trace_flip(g: Callable, point, q0, **kwargs) -> Branch:
    """Flip (period-doubling) curve of the map ``g(u, p, q)``: :func:`trace_codim1` ``"flip"``."""
    return trace_codim1("flip", g, point, q0, **kwargs)


def trace_neimark_sacker(g: Callable, point, q0, **kwargs) -> Branch:
    """Neimark-Sacker curve of the map ``g(u, p, q)``: :func:`trace_codim1` ``"neimark_sacker"``."""
    return trace_codim1("neimark_sacker", g, point, q0, **kwargs)
