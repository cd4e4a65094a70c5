"""Tiny dense linear solves written out elementwise.

The mass matrices of the models are 2×2 … 5×5 and symmetric positive definite.  Under
``vmap`` on CPU, ``jnp.linalg.solve`` on such matrices dispatches a LAPACK call per matrix; an
unrolled Cholesky factorisation instead becomes a handful of fused elementwise kernels over the
batch, which is far faster and compiles to less code.  No pivoting is needed for SPD matrices.
"""
from __future__ import annotations

import jax.numpy as jnp


def solve_spd(M, b):
    """Solve ``M x = b`` for a small SPD ``M`` (static size) by an unrolled Cholesky.

    ``b`` may be a vector ``(n,)`` or a matrix ``(n, k)``.
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = jnp.sqrt(s)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv
    # forward substitution L y = b
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    # back substitution Lᵀ x = y
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return jnp.stack(x)


def solve_small(A, b):
    """Solve ``A x = b`` for a small general ``A`` (static size) by unrolled Gaussian
    elimination with partial pivoting expressed as selects (vmap-friendly)."""
    n = A.shape[0]
    A = [[A[i, j] for j in range(n)] for i in range(n)]
    b = [b[i] for i in range(n)]
    for col in range(n):
        # pivot: swap row col with the row of largest |A[r][col]| (r >= col), via selects
        for r in range(col + 1, n):
            swap = jnp.abs(A[r][col]) > jnp.abs(A[col][col])
            for j in range(n):
                A[col][j], A[r][j] = (jnp.where(swap, A[r][j], A[col][j]),
                                      jnp.where(swap, A[col][j], A[r][j]))
            b[col], b[r] = jnp.where(swap, b[r], b[col]), jnp.where(swap, b[col], b[r])
        inv = 1.0 / A[col][col]
        for r in range(col + 1, n):
            f = A[r][col] * inv
            for j in range(col, n):
                A[r][j] = A[r][j] - f * A[col][j]
            b[r] = b[r] - f * b[col]
    x = [None] * n
    for i in reversed(range(n)):
        s = b[i]
        for k in range(i + 1, n):
            s = s - A[i][k] * x[k]
        x[i] = s / A[i][i]
    return jnp.stack(x)
