"""Explicit Runge–Kutta tableaus for the fixed-step integrator of the hybrid layer.

Coefficients come from diffrax's own, tested tableaus (``diffrax.Tsit5.tableau`` etc.) rather
than being retyped here; classical RK4 (four numbers) is written out.
"""
from __future__ import annotations

import collections.abc
import dataclasses
import functools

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
#: the tableaus taken from diffrax: name → (diffrax solver class name, order)
_FROM_DIFFRAX = {"tsit5": ("Tsit5", 5), "dopri5": ("Dopri5", 5), "dopri8": ("Dopri8", 8)}


@functools.cache
def _diffrax_tableau(name: str) -> Tableau:
    import diffrax  # imported when a tableau is first used: ~1 s that a warm process skips

    solver, order = _FROM_DIFFRAX[name]
    return _from_diffrax(name, getattr(diffrax, solver), order)


class _Tableaus(collections.abc.Mapping):
    """``{name: Tableau}``; diffrax's are read from diffrax on first use (importing diffrax
    is ~1 s of a process's start, and a process whose programs come from the store of
    lowered programs never builds a stride)."""

    def __getitem__(self, name):
        if name == RK4.name:
            return RK4
        if name in _FROM_DIFFRAX:
            return _diffrax_tableau(name)
        raise KeyError(name)

    def __contains__(self, name):  # without building the tableau
        return name == RK4.name or name in _FROM_DIFFRAX

    def __iter__(self):
        return iter((RK4.name, *_FROM_DIFFRAX))

    def __len__(self):
        return 1 + len(_FROM_DIFFRAX)

    def __repr__(self):
        return f"TABLEAUS({', '.join(self)})"


TABLEAUS = _Tableaus()


def __getattr__(name):  # TSIT5, DOPRI5, DOPRI8: module attributes, built on first access
    if name.lower() in _FROM_DIFFRAX and name.isupper():
        return _diffrax_tableau(name.lower())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
