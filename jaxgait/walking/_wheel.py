"""The synthetic wheel (McGeer 1988 §3, figures 5–6, eqs 1–3).

A biped with feet of radius equal to the leg length and a dominant hip mass: the stance leg rolls
at constant speed ``Ω_C`` like a spoke of a wheel, ``θ_C(τ0) = α0 = −α0 + Ω_C τ0`` (eq 1), while
the swing leg is a free pendulum of frequency ``ω_F`` hung from a uniformly moving hip,
``θ_F(τ0) = −α0 = α0 cos ω_F τ0 + (Ω_C/ω_F) sin ω_F τ0`` (eq 2).  Eliminating ``Ω_C = 2α0/τ0``
gives, with ``x = ω_F τ0``,

    cos x + (2/x) sin x + 1 = 0,

independent of ``α0``; its root in ``(π, 3π/2)`` is ``x = 4.058`` (eq 3).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from ._roots import bracketed_newton


def _wheel_equation(x):
    return jnp.cos(x) + 2.0 * jnp.sin(x) / x + 1.0


def synthetic_wheel(iterations: int = 60):
    """``ω_F τ0`` of the synthetic wheel (eq 3), solved by bracketed Newton on ``(π, 3π/2)``.

    Just above ``π`` the equation is negative (``cos x + 1 = O((x−π)²)`` while
    ``(2/x) sin x ≈ −(2/π)(x − π)``) and at ``3π/2`` it is ``1 − 4/(3π) > 0``; the root between is
    the synthetic-wheel step.  Returns a float64 scalar.
    """
    lo = jnp.asarray(jnp.pi + 1e-3)
    hi = jnp.asarray(1.5 * jnp.pi)

    return bracketed_newton(lambda x: jax.jvp(_wheel_equation, (x,), (jnp.ones_like(x),)), lo,
                            hi, iterations)


def synthetic_wheel_period(omega_F):
    """Step period ``τ0 = 4.058/ω_F`` predicted by the synthetic wheel for swing frequency
    ``ω_F`` (the first-order estimate, and the starting point of §8's Newton search)."""
    return synthetic_wheel() / jnp.asarray(omega_F, float)
