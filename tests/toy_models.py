"""Cheap gait models shared by the gait-layer and sweep tests (no integration: each compiles
in about a second).

``Affine`` and ``PinnedAffine`` are affine maps with closed-form cycles (tests/gait/test_layer.py,
tests/sweep); ``Bent`` is a nonlinear contraction — unique fixed point, a few Newton trials from
the origin — for warm starts.  A plain module on ``tests/``, so a subprocess can import it.
"""
from __future__ import annotations

from typing import ClassVar, NamedTuple

import jax.numpy as jnp

from jaxgait import Status
from jaxgait.gait import GaitModel


class P(NamedTuple):
    a: float
    q: float
    b0: float
    b1: float


class Affine(GaitModel):
    """x⁺ = diag(a, q)·x + (b0, b1); fatal (NO_EVENT) where q ≥ 1 (no cycle to find)."""

    state_names: ClassVar[tuple] = ("x0", "x1")
    param_names: ClassVar[tuple] = ("a", "q", "b0", "b1")
    mode_names: ClassVar[tuple] = ("first", "second")

    def stride(self, x, p):
        xn = jnp.stack([p.a * x[0] + p.b0, p.q * x[1] + p.b1])
        st = jnp.where(p.q >= 1.0, Status.NO_EVENT, Status.OK).astype(jnp.int32)
        return xn, {"norm": jnp.linalg.norm(xn)}, st

    def default_guess(self, p, pinned_value=None):
        return jnp.zeros(2), jnp.zeros(())

    def label_modes(self, z, v, t):
        return jnp.argmax(jnp.abs(v), axis=0).astype(jnp.int32)

    def family_outputs(self, outputs, params):
        return {"norm": outputs["norm"]}


class PinnedAffine(GaitModel):
    """The same map with x0 pinned and b0 solved: b0 = (1 − a)·x0, x1 = b1/(1 − q)."""

    state_names: ClassVar[tuple] = ("x0", "x1")
    pinned: ClassVar[int] = 0
    pinned_name: ClassVar[str] = "x0"
    pinned_range: ClassVar[tuple] = (0.0, 1.0)
    default_pinned: ClassVar[float] = 0.5
    solved: ClassVar[str] = "b0"
    param_names: ClassVar[tuple] = ("a", "q", "b1")

    def stride(self, x, p):
        xn = jnp.stack([p.a * x[0] + p.b0, p.q * x[1] + p.b1])
        return xn, {"sum": xn[0] + xn[1], "pair": xn}, jnp.int32(0)

    def default_guess(self, p, pinned_value=0.5):
        return jnp.stack([jnp.asarray(pinned_value, float), 0.0]), jnp.zeros(())

    def set_param(self, params, name, value):
        return params._replace(**{name: value})


class B(NamedTuple):
    a: float
    b: float


class Bent(GaitModel):
    """x⁺ = (x0/2 + a·sin x1 + b, 0.3·x1 + 0.4·tanh x0 + a·b): ‖∇S‖∞ ≤ 0.9 for |a| ≤ 0.4, a
    contraction, so one fixed point; Newton from the origin takes 4–6 trials."""

    state_names: ClassVar[tuple] = ("x0", "x1")
    param_names: ClassVar[tuple] = ("a", "b")

    def stride(self, x, p):
        xn = jnp.stack([0.5 * x[0] + p.a * jnp.sin(x[1]) + p.b,
                        0.3 * x[1] + 0.4 * jnp.tanh(x[0]) + p.a * p.b])
        return xn, {"x0": xn[0], "x1": xn[1]}, jnp.int32(0)

    def default_guess(self, p, pinned_value=None):
        return jnp.zeros(2), jnp.zeros(())
