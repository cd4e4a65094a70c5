"""Fixed points of maps ``u -> g(u, p)``: residual, multipliers and bifurcation test functions."""
from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ._events import TestFunction

#: a located Neimark-Sacker point must have a complex pair with ``||lambda| - 1| <= NS_TOL``
NS_MODULUS_TOL = 1e-6
#: ... and ``|Im lambda| > NS_IMAG_TOL`` (otherwise it is a real reciprocal pair, a neutral saddle)
NS_IMAG_TOL = 1e-8


def compound2(a):
    """Second compound matrix (2x2 minors) of a square matrix: eigenvalues ``l_i l_j, i < j``.

    **Arguments:**

    - `a`: ``(n, n)`` array, ``n >= 2``.

    **Returns:** ``(m, m)`` array with ``m = n (n - 1) / 2``.
    """
    n = a.shape[0]
    i, j = np.triu_indices(n, k=1)
    ii, jj = i[:, None], j[:, None]
    ri, rj = i[None, :], j[None, :]
    return a[ii, ri] * a[jj, rj] - a[ii, rj] * a[jj, ri]


def branch_point_test(u, p, extras, *args):
    """``det(g_u - I) = prod(lambda - 1)`` from the multipliers in `extras`."""
    lam = extras["multipliers"]
    return jnp.real(jnp.prod(lam - 1.0))


def flip_test(u, p, extras, *args):
    """``det(g_u + I) = prod(lambda + 1)``: changes sign when a real multiplier crosses -1."""
    lam = extras["multipliers"]
    return jnp.real(jnp.prod(lam + 1.0))


def neimark_sacker_test(u, p, extras, *args):
    """Bialternate-product test ``prod_{i<j} (lambda_i lambda_j - 1)`` (1 for n = 1)."""
    lam = extras["multipliers"]
    n = lam.shape[0]
    if n < 2:
        return jnp.asarray(1.0)
    i, j = np.triu_indices(n, k=1)
    return jnp.real(jnp.prod(lam[i] * lam[j] - 1.0))


def stability_boundary_test(u, p, extras, *args):
    """``max |lambda| - 1``: changes sign where the fixed point gains or loses stability."""
    lam = extras["multipliers"]
    return jnp.max(jnp.abs(lam)) - 1.0


def is_neimark_sacker(u, p, extras) -> bool:
    """Host check: a complex multiplier pair of modulus 1 (within :data:`NS_MODULUS_TOL`)."""
    lam = np.asarray(extras["multipliers"])
    ok = (np.abs(lam.imag) > NS_IMAG_TOL) & (np.abs(np.abs(lam) - 1.0) <= NS_MODULUS_TOL)
    return bool(np.any(ok))


@dataclasses.dataclass(frozen=True)
class Multipliers:
    """``extras_fn`` of a fixed-point problem: ``{"multipliers": eigvals(dg/du)}`` (complex).

    Called directly it differentiates `g`; inside the corrector, :meth:`from_jacobian` reuses
    the residual Jacobian ``F_u = g_u - I`` that Newton already computed.
    """

    g: Callable

    def __call__(self, u, p, *args):
        jac = jax.jacfwd(self.g)(u, p, *args)
        return {"multipliers": jnp.linalg.eigvals(jac)}

    def from_jacobian(self, u, p, jf, *args):
        n = u.shape[0]
        return {"multipliers": jnp.linalg.eigvals(jf[:, :n] + jnp.eye(n, dtype=jf.dtype))}


@dataclasses.dataclass(frozen=True)
class FixedPointResidual:
    """``F(u, p, *args) = g(u, p, *args) - u``."""

    g: Callable

    def __call__(self, u, p, *args):
        return self.g(u, p, *args) - u


def fixed_point_tests(stability_boundary: bool = False) -> dict:
    """The map bifurcation test functions on ``extras["multipliers"]`` (see
    :func:`fixed_point_problem`), for problems that compute the multipliers themselves; with
    `stability_boundary` also ``"stability_boundary"`` (``max |lambda| - 1``).  A multiplier
    set to 0 contributes a constant factor to every test (how a caller excludes a neutral
    multiplier that is 1 along the whole branch)."""
    tests = {
        "branch_point": TestFunction(branch_point_test, skip_at_fold=True),
        "flip": TestFunction(flip_test),
        "neimark_sacker": TestFunction(neimark_sacker_test, validate=is_neimark_sacker),
    }
    if stability_boundary:
        tests["stability_boundary"] = TestFunction(stability_boundary_test)
    return tests


def fixed_point_problem(g: Callable):
    """Turn a map ``u_next = g(u, p, *args)`` into its fixed-point continuation problem.

    **Arguments:**

    - `g`: JAX map ``g(u, p, *args) -> (n,)``.

    **Returns:** ``(F, extras_fn, test_functions)`` for :func:`trace`: ``F = g - u``; extras
    ``{"multipliers": eigvals(dg/du)}`` (complex); tests ``"branch_point"``
    (``det(g_u - I)``, ignored where the tangent also folds, so folds are reported once as
    ``"fold"``), ``"flip"`` (``det(g_u + I)``) and ``"neimark_sacker"`` (bialternate product,
    kept only when the located point has a complex pair of modulus 1 within
    :data:`NS_MODULUS_TOL`).  The returned objects compare equal for the same `g`, so repeated
    calls reuse compilations.
    """
    return FixedPointResidual(g), Multipliers(g), fixed_point_tests()
