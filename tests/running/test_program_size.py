"""The size of what XLA is given: StableHLO operations of the runner's stride programs.

Operation counts are deterministic for a given JAX version (the project pins one minor
series), and compile time grows with them, so a change that bloats the stride programs fails
here instead of going unnoticed.  The bounds are the counts measured on 2026-12-25 (jax
0.10.2; ``benchmarks/program_ops.py`` lists where the operations come from) plus 5 %: lower
them when a program shrinks (2026-12-24: 6,534 and 12,505; the Hermite iterations as a loop
and the event state's one-rule tangents took them to 5,500 and 9,961).  Lowering only, no XLA compile (a few seconds).
"""
from __future__ import annotations

import re

import jax
import jax.numpy as jnp

from jaxgait.running import default_params, stride, stride_and_jacobian

X_CYCLE = jnp.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])
#: measured (jax 0.10.2; this file counts every stablehlo/chlo line, returns included)
BOUNDS = {"stride": int(5_500 * 1.05), "stride_and_jacobian": int(9_961 * 1.05)}
_OP = re.compile(r'^\s*(?:%[\w#:, %]+ = )?"?(?:stablehlo|chlo|mhlo)\.[a-z_0-9]+')


def _ops(fn):
    txt = jax.jit(fn).lower(X_CYCLE, default_params()).as_text()
    return sum(1 for line in txt.splitlines() if _OP.match(line))


def test_stride_programs_stay_small():
    """Each program's operation count is within its bound (and not absurdly small: the count
    itself must see the program — a stride has thousands of operations)."""
    for name, fn in (("stride", stride), ("stride_and_jacobian", stride_and_jacobian)):
        n = _ops(fn)
        assert 1_000 < n <= BOUNDS[name], f"jit({name}): {n:,} StableHLO operations, bound " \
                                          f"{BOUNDS[name]:,}"
