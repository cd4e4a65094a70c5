"""Scalar-list arithmetic for tiny matrices, with structural zeros skipped at trace time.

Under ``vmap`` every scalar becomes a batch vector, and purely elementwise code fuses into a
few XLA loop kernels; tiny batched ``dot``s and ``stack``s do not (on CPU each becomes its own
slow kernel).  So the hot-path equations of motion are written on Python lists of scalars.
A Python ``0.0`` is a *structural* zero: products with it are dropped before tracing, which
makes the chart projections (``Φᵀ M Φ`` with a sparse ``Φ``) cheap.
"""
from __future__ import annotations

import math

import jax.numpy as jnp

ZERO = 0.0
ONE = 1.0


def _is0(a):
    return isinstance(a, float) and a == 0.0


def _is1(a):
    return isinstance(a, float) and a == 1.0


def add(*terms):
    terms = [t for t in terms if not _is0(t)]
    if not terms:
        return ZERO
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def sub(a, b):
    if _is0(b):
        return a
    if _is0(a):
        return -b
    return a - b


def mul(a, b):
    if _is0(a) or _is0(b):
        return ZERO
    if _is1(a):
        return b
    if _is1(b):
        return a
    return a * b


def dot(u, v):
    return add(*[mul(a, b) for a, b in zip(u, v)])


def matvec(A, v):
    return [dot(row, v) for row in A]


def transpose(A):
    return [list(col) for col in zip(*A)]


def matmul(A, B):
    Bt = transpose(B)
    return [[dot(row, col) for col in Bt] for row in A]


def congruence(T, M):
    """``Tᵀ M T``."""
    return matmul(transpose(T), matmul(M, T))


def solve_spd(M, b):
    """Solve ``M x = b`` for SPD ``M`` (nested lists) by unrolled Cholesky."""
    n = len(M)
    L = [[ZERO] * n for _ in range(n)]
    for j in range(n):
        s = M[j][j]
        for k in range(j):
            s = sub(s, mul(L[j][k], L[j][k]))
        L[j][j] = math.sqrt(s) if isinstance(s, float) else jnp.sqrt(s)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            s = M[i][j]
            for k in range(j):
                s = sub(s, mul(L[i][k], L[j][k]))
            L[i][j] = mul(s, inv)
    y = [ZERO] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = sub(s, mul(L[i][k], y[k]))
        y[i] = s if _is1(L[i][i]) else (ZERO if _is0(s) else s / L[i][i])
    x = [ZERO] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = sub(s, mul(L[k][i], x[k]))
        x[i] = s if _is1(L[i][i]) else (ZERO if _is0(s) else s / L[i][i])
    return x


def to_array(values, like):
    """Stack a list of scalars (structural zeros included) into an array shaped like ``like``."""
    z = jnp.zeros_like(like)
    return jnp.stack([z + v for v in values])


def from_array(x):
    return [x[i] for i in range(x.shape[0])]
