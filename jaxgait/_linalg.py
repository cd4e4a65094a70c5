"""Tiny dense general linear solves written out elementwise.

Under ``vmap`` on CPU, ``jnp.linalg.solve`` on 4×4 … 6×6 matrices dispatches a LAPACK call per
matrix; unrolled elimination becomes a handful of fused elementwise kernels over the batch.
(SPD mass matrices use the unrolled Cholesky of :func:`jaxgait._small.solve_spd`.)
"""
from __future__ import annotations

import jax.numpy as jnp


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
