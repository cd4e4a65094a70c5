"""Explicit Runge–Kutta tableaus for the fixed-step integrator of the hybrid layer.

Coefficients come from diffrax's own, tested tableaus (``diffrax.Tsit5.tableau`` etc.) rather
than being retyped here; classical RK4 (four numbers) is written out.
"""
from __future__ import annotations

import dataclasses

import diffrax
import numpy as np


@dataclasses.dataclass(frozen=True)
class Tableau:
    """Butcher tableau of an explicit RK method, trimmed to the stages its solution uses.

    ``a[i]`` holds the coefficients of stage ``i+1`` on stages ``0..i``; ``c[i]`` its node.
    """

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]

    @property
    def num_stages(self) -> int:
        return len(self.b)


def _from_diffrax(name: str, solver, order: int) -> Tableau:
    t = solver.tableau
    b = np.asarray(t.b_sol, dtype=np.float64)
    # drop trailing stages whose solution weight is zero (FSAL stages evaluate f(y1))
    n = len(b)
    while n > 1 and b[n - 1] == 0.0:
        n -= 1
    a = tuple(tuple(float(v) for v in np.asarray(t.a_lower[i])) for i in range(n - 1))
    c = tuple(float(v) for v in np.asarray(t.c)[: n - 1])
    return Tableau(name=name, order=order, a=a, b=tuple(float(v) for v in b[:n]), c=c)


RK4 = Tableau(
    name="rk4",
    order=4,
    a=((0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    b=(1 / 6, 1 / 3, 1 / 3, 1 / 6),
    c=(0.5, 0.5, 1.0),
)
TSIT5 = _from_diffrax("tsit5", diffrax.Tsit5, 5)
DOPRI5 = _from_diffrax("dopri5", diffrax.Dopri5, 5)
DOPRI8 = _from_diffrax("dopri8", diffrax.Dopri8, 8)

TABLEAUS = {t.name: t for t in (RK4, TSIT5, DOPRI5, DOPRI8)}


def _dynamic(x, n_dynamic):
    """Size of the dynamic part of ``x``: entries past it are quadratures (see
    :class:`~jaxgait.hybrid.Phase`'s ``dynamic_size``)."""
    return x.shape[0] if n_dynamic is None else min(n_dynamic, x.shape[0])


def rk_step_scan(vector_field, tableau: Tableau, x, args, h, n_dynamic=None):
    """One explicit RK step with the stages in a ``lax.scan`` (vector field traced once:
    less code to compile, but about 2× slower to run inside loops on CPU).  Entries of
    ``x`` past ``n_dynamic`` are quadratures: their stage values are not formed (the vector
    field sees them at the step's start) and only their rates are b-summed."""
    import jax.numpy as jnp
    from jax import lax

    s = tableau.num_stages
    nd = _dynamic(x, n_dynamic)
    a_full = np.zeros((s, s))
    for i, row in enumerate(tableau.a):
        a_full[i + 1, : len(row)] = row
    a_full = jnp.asarray(a_full, dtype=x.dtype)
    b = jnp.asarray(tableau.b, dtype=x.dtype)
    xd, xq = x[:nd], x[nd:]
    kd0 = jnp.zeros((s, nd), dtype=x.dtype)
    kq0 = jnp.zeros((s, x.shape[0] - nd), dtype=x.dtype)

    def stage(ks, i):
        kd, kq = ks
        xi = xd + h * jnp.tensordot(a_full[i], kd, axes=1)
        f = vector_field(jnp.concatenate([xi, xq]), args)
        return (kd.at[i].set(f[:nd]), kq.at[i].set(f[nd:])), None

    (kd, kq), _ = lax.scan(stage, (kd0, kq0), jnp.arange(s))
    return jnp.concatenate([xd + h * jnp.tensordot(b, kd, axes=1),
                            xq + h * jnp.tensordot(b, kq, axes=1)])


def rk_step(vector_field, tableau: Tableau, x, args, h, n_dynamic=None):
    """One explicit RK step of size ``h`` for the autonomous ODE ``ẋ = vector_field(x, args)``
    (stages unrolled: fastest to run).  Entries past ``n_dynamic`` are quadratures, as in
    :func:`rk_step_scan`."""
    import jax.numpy as jnp

    nd = _dynamic(x, n_dynamic)
    xd, xq = x[:nd], x[nd:]
    ks = [vector_field(x, args)]
    for row in tableau.a:
        dx = sum(coef * k[:nd] for coef, k in zip(row, ks) if coef != 0.0)
        ks.append(vector_field(jnp.concatenate([xd + h * dx, xq]), args))
    incr = sum(coef * k for coef, k in zip(tableau.b, ks) if coef != 0.0)
    return x + h * incr
