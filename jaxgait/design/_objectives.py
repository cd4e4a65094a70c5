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

The deflation ``A = ∇S − Σ λ_n v_n w_nᵀ / (w_nᵀ v_n)`` over the neutral modes uses their right
and left null vectors of ``∇S − λ_n I`` from bordered linear solves (differentiable wherever
the neutral eigenvalue is simple), so only the neutral eigenpair is differentiated.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def max_abs_z(sol):
    """True ``max |z|`` over the modes that count (not smooth; for reporting and for
    constraints checked after a step).  Same as ``sol.modes.max_magnitude``."""
    return sol.modes.max_magnitude


def _null_vector(M, c):
    """Unit-normalised ``v`` with ``M v = 0`` (M singular, simple zero eigenvalue), from the
    bordered system ``[[M, c], [cᵀ, 0]] [v; s] = [0; 1]``."""
    n = M.shape[0]
    B = jnp.block([[M, c[:, None]], [c[None, :], jnp.zeros((1, 1), M.dtype)]])
    rhs = jnp.zeros(n + 1, M.dtype).at[n].set(1.0)
    return jnp.linalg.solve(B, rhs)[:n]


def deflated_jacobian(sol):
    """∇S with the neutral eigenvalue(s) moved to 0 (one cycle).  The neutral modes are
    those ``sol.modes.neutral`` marks; their eigenvalues are taken real (the speed mode's
    is: 1 for a conservative runner)."""
    A = sol.jacobian
    m = sol.modes
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    # the j-th neutral mode (stable order); slots beyond their count deflate nothing and are
    # given harmless inputs (M = I), so that no NaN reaches a derivative through a select
    order = jnp.argsort(~m.neutral, stable=True)
    count = jnp.sum(m.neutral)
    for j in range(n):
        i = order[j]
        active = j < count
        lam = jnp.where(active, jnp.real(m.eigenvalues[i]), 0.0)
        vec = jnp.where(active, jax.lax.stop_gradient(jnp.real(m.eigenvectors[:, i])), eye[0])
        M = jnp.where(active, A - lam * eye, eye)
        v = _null_vector(M, vec)
        w = _null_vector(M.T, vec)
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
