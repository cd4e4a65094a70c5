"""Differentiable measures of a cycle for design losses (any :class:`~jaxgait.gait.GaitModel`).

Stability of a cycle is the spectral radius of ∇S over the modes that count (McGeer 1989 §6,
eq 6: the neutral speed mode of a conservative runner, eigenvalue 1 along the family tangent,
does not).  The true ``max |z|`` is not a smooth function of the design: it has kinks where
the largest eigenvalue changes, and eigenvalue derivatives are infinite where a complex pair
meets the real axis.  For losses the module offers a smooth surrogate,

    ρ_k = ‖A^k‖_F^(1/k),     A = ∇S with the neutral eigenvalues deflated to 0,

(Gelfand's formula: ρ(A) ≤ ‖A^k‖^(1/k) → ρ(A) as k → ∞).  It is a polynomial in the entries of
A, hence smooth everywhere — at eigenvalue collisions and where the largest eigenvalue changes
— and an *upper bound* of the true radius, so a constraint ``ρ_k ≤ 0.95`` guarantees
``max |z| ≤ 0.95``.  The price is conservatism for non-normal ∇S (the bound exceeds ρ by up to
``cond(V)^(1/k)``); ``k = 32`` by default; the true value is reported beside it.

The deflation ``A = ∇S − Σ λ_n v_n w_nᵀ / (w_nᵀ v_n)`` over the neutral modes differentiates only
the neutral eigenpairs (right and left, one differentiated Newton step each on the bordered
eigen-equations: exact first derivatives wherever the neutral eigenvalue is simple), so the
derivative is finite also where other eigenvalues collide.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def max_abs_z(sol):
    """True ``max |z|`` over the modes that count (not smooth; for reporting and for
    constraints checked after a step).  Same as ``sol.modes.max_magnitude``."""
    return sol.modes.max_magnitude


def _eigenpair(A, lam0, v0):
    """A simple real eigenpair ``(λ, v)`` of ``A`` near ``(λ0, v0)`` (held constant), exact to
    first order in ``A``: one Newton step on ``[(A − λI)v; v0ᵀv − 1] = 0`` from ``(λ0, v0)``
    with its matrix ``[[A − λ0 I, −v0], [v0ᵀ, 0]]`` held constant (non-singular for a simple
    eigenvalue), differentiated through — the same device as the event times' correction."""
    n = A.shape[0]
    sg = jax.lax.stop_gradient
    A0 = sg(A)
    J = jnp.block([[A0 - lam0 * jnp.eye(n, dtype=A.dtype), -v0[:, None]],
                   [v0[None, :], jnp.zeros((1, 1), A.dtype)]])
    F = jnp.concatenate([(A - lam0 * jnp.eye(n, dtype=A.dtype)) @ v0, (v0 @ v0 - 1.0)[None]])
    step = jnp.linalg.solve(J, F)
    return lam0 - step[n], v0 - step[:n]


def deflated_jacobian(sol):
    """∇S with the neutral eigenvalue(s) moved to 0 (one cycle): ``A − λ v wᵀ/(wᵀ v)`` for each
    neutral mode (``sol.modes.neutral``), its eigenvalue taken real (the speed mode's is: 1 for
    a conservative runner) and ``(λ, v)``, ``w`` from :func:`_eigenpair` on ∇S and ∇Sᵀ — so
    only the neutral pair is differentiated, and a collision of *other* eigenvalues (where
    their derivatives are infinite) does not reach the derivative."""
    A = sol.jacobian
    m = sol.modes
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    sg = jax.lax.stop_gradient
    # the j-th neutral mode (stable order); slots beyond their count deflate nothing and are
    # given harmless inputs (M = I, λ0 = 0: non-singular bordered systems), so no NaN reaches
    # a derivative through the mask
    order = jnp.argsort(~m.neutral, stable=True)
    count = jnp.sum(m.neutral)
    for j in range(n):
        i = order[j]
        active = j < count
        lam0 = sg(jnp.where(active, jnp.real(m.eigenvalues[i]), 0.0))
        v0 = jnp.real(m.eigenvectors[:, i])
        v0 = sg(jnp.where(active, v0 / jnp.linalg.norm(v0), eye[0]))
        M = jnp.where(active, A, eye)
        # left eigenvector at λ0: null vector of (M − λ0 I)ᵀ, bordered (values only)
        B = jnp.block([[sg(M).T - lam0 * eye, v0[:, None]], [v0[None, :], jnp.zeros((1, 1))]])
        w0 = jnp.linalg.solve(B, jnp.zeros(n + 1).at[n].set(1.0))[:n]
        w0 = sg(w0 / jnp.linalg.norm(w0))
        lam, v = _eigenpair(M, lam0, v0)
        _, w = _eigenpair(M.T, lam0, w0)
        A = A - active * (lam * jnp.outer(v, w) / jnp.dot(w, v))
    return A


def soft_spectral_radius(sol, k: int = 32):
    """Smooth upper bound ``‖A^k‖_F^(1/k)`` of the spectral radius over the modes that count
    (module docstring); ``k`` a power of 2 (computed by repeated squaring with rescaling, so
    it neither overflows nor underflows)."""
    if k < 1 or k & (k - 1):
        raise ValueError(f"k must be a power of 2, got {k}")
    A = deflated_jacobian(sol)
    log_scale = jnp.zeros((), A.dtype)
    power = 1
    while power < k:
        s = jnp.linalg.norm(A)
        A = (A / s) @ (A / s)
        log_scale = 2.0 * (log_scale + jnp.log(s))
        power *= 2
    return jnp.exp((log_scale + jnp.log(jnp.linalg.norm(A))) / k)
