"""Exact rigid-body mechanics of the walker, from positions by automatic differentiation.

Generalised coordinates are absolute angles from the surface normal,
``q = (θ_C, θ_F, θ_T)``: stance leg (foot → hip direction), swing leg (hip → foot direction,
so ``θ_F = π`` hangs straight down, the "multi-link chain" convention of appendix A) and torso
(hip → torso mass centre).  Positive angles turn from the normal towards the walking direction
(clockwise with ``x`` forward, ``y`` up); angular momenta use the same sense.

Everything here is exact (no small-angle approximation): the positions of the mass centres are
written out once, and the inertia matrix ``M(q) = Σ m JᵀJ + Σ I``, the velocity-product (bias)
terms ``Σ m Jᵀ r''[q̇, q̇]`` (a nested ``jvp``) and the generalised gravity force ``Σ m Jᵀ g`` all
follow by ``jax`` differentiation.  The linearised model of the paper (``_linear.py``) is written
from the paper's formulas instead, and the two are compared in the tests.

With a *perfectly stabilised* torso (§18, appendix B) the torso angle is held by a torque
between torso and stance leg.  Solving the torso equation for that torque and adding its reaction
to the stance-leg equation (eq 88) amounts to replacing the stance row by (stance + torso) rows at
``θ̈_T = θ̇_T = 0``: that is :data:`STABILISED_ROWS`.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from ._params import WalkerParams

#: row combination for the perfectly stabilised torso: (stance + torso, swing)
STABILISED_ROWS = jnp.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def unit(theta):
    """``e(θ) = (sin θ, cos θ)``: direction at angle ``θ`` from the normal."""
    return jnp.stack([jnp.sin(theta), jnp.cos(theta)])


def perp(theta):
    """``n(θ) = (cos θ, -sin θ)``: ``e(θ)`` turned a quarter forward (clockwise)."""
    return jnp.stack([jnp.cos(theta), -jnp.sin(theta)])


def masses(p: WalkerParams):
    """Masses of (stance leg, swing leg, hip, torso)."""
    m_leg = p.m_leg
    return jnp.stack([m_leg, m_leg, jnp.asarray(p.m_H, float), jnp.asarray(p.m_T, float)])


def body_inertias(p: WalkerParams):
    """Central moments of inertia of (stance leg, swing leg, torso) — the rotating bodies."""
    m_leg = p.m_leg
    r2 = jnp.asarray(p.r_gyr, float) ** 2
    return jnp.stack([m_leg * r2, m_leg * r2, jnp.asarray(p.m_T, float) * p.r_gyr_T ** 2])


def key_points(p: WalkerParams, q, lengths=(1.0, 1.0)):
    """Stance foot centre, hip and swing foot centre, each ``(2,)``, for coordinates ``q``."""
    l_s, l_w = lengths
    R = jnp.asarray(p.R, float)
    fc = jnp.stack([R * q[0], R])  # rolling without slip: the centre moves R θ_C
    hip = fc + (l_s - R) * unit(q[0])
    swing_foot = hip + (l_w - R) * unit(q[1])
    return fc, hip, swing_foot


def positions(p: WalkerParams, q, lengths=(1.0, 1.0)):
    """Mass-centre positions ``(4, 2)`` of (stance leg, swing leg, hip mass, torso).

    ``q`` has three entries (the torso angle last); ``lengths`` are the (stance, swing) leg
    lengths.  The leg mass centre sits ``c`` from the foot's bottom, ``w`` forward of the axis.
    """
    l_s, l_w = lengths
    R, c, w = (jnp.asarray(v, float) for v in (p.R, p.c, p.w))
    fc, hip, _ = key_points(p, q, lengths)
    r_stance = fc + (c - R) * unit(q[0]) + w * perp(q[0])
    # the swing leg points hip -> foot; its physical forward offset is -w n(θ_F)
    r_swing = hip + (l_w - c) * unit(q[1]) - w * perp(q[1])
    r_torso = hip + p.c_T * unit(q[2])
    return jnp.stack([r_stance, r_swing, hip, r_torso])


def mass_matrix(p: WalkerParams, q, lengths=(1.0, 1.0)):
    """Exact inertia matrix ``M(q) = Σ m JᵀJ + diag(I)`` (3×3), the Lagrangian form of eq 78."""
    J = jax.jacfwd(lambda qq: positions(p, qq, lengths))(q)  # (4, 2, 3)
    m = masses(p)
    M = jnp.einsum("i,ika,ikb->ab", m, J, J)
    return M + jnp.diag(body_inertias(p))


def bias_forces(p: WalkerParams, q, v, lengths=(1.0, 1.0)):
    """Velocity-product terms ``Σ m Jᵀ r''[v, v]`` (3,) of ``M q̈ + bias = Q``."""
    pos = lambda qq: positions(p, qq, lengths)
    J = jax.jacfwd(pos)(q)
    # second directional derivative of the positions along v (nested jvp)
    acc0 = jax.jvp(lambda qq: jax.jvp(pos, (qq,), (v,))[1], (q,), (v,))[1]  # (4, 2)
    return jnp.einsum("i,ika,ik->a", masses(p), J, acc0)


def gravity_forces(p: WalkerParams, q, gamma, lengths=(1.0, 1.0)):
    """Generalised gravity force ``Q_g = Σ m Jᵀ g`` (3,), ``g = (sin γ, -cos γ)`` (eqs 80–81)."""
    J = jax.jacfwd(lambda qq: positions(p, qq, lengths))(q)
    g = jnp.stack([jnp.sin(gamma), -jnp.cos(gamma)])
    return jnp.einsum("i,ika,k->a", masses(p), J, g)


def potential_energy(p: WalkerParams, q, gamma, lengths=(1.0, 1.0)):
    """Gravitational potential ``-Σ m g·r`` (its negative gradient is :func:`gravity_forces`)."""
    g = jnp.stack([jnp.sin(gamma), -jnp.cos(gamma)])
    return -jnp.sum(masses(p) * (positions(p, q, lengths) @ g))


def kinetic_energy(p: WalkerParams, q, v, lengths=(1.0, 1.0)):
    """``½ vᵀ M(q) v``."""
    return 0.5 * v @ mass_matrix(p, q, lengths) @ v


def applied_torques(p: WalkerParams):
    """Generalised forces of the constant stance and hip torques (eqs 27–28), (3,)."""
    T_C = jnp.asarray(p.T_C, float)
    T_H = jnp.asarray(p.T_H, float)
    return jnp.stack([T_C + T_H, -T_H, jnp.zeros_like(T_C)])


def angular_momentum_rows(p: WalkerParams, q, lengths, point, trailing):
    """Rows of the linear maps ``v ↦ H`` (3×3) conserved through support transfer.

    Row 0: whole system about the spatial point ``point``; row 1: the leg ``trailing``
    (0 = stance body, 1 = swing body of *this* configuration) about the hip; row 2: the torso
    about the hip.  Each row acts on the generalised velocities ``v = q̇`` of this configuration.
    """
    pos = lambda qq: positions(p, qq, lengths)
    r = pos(q)
    J = jax.jacfwd(pos)(q)  # (4, 2, 3)
    m = masses(p)
    I = body_inertias(p)
    hip = r[2]

    def orbital(rel, Jb, mb):  # clockwise angular momentum m (Δy vx - Δx vy) as a row
        return mb * (rel[1] * Jb[0] - rel[0] * Jb[1])

    eye = jnp.eye(3)
    total = sum(orbital(r[i] - point, J[i], m[i]) for i in range(4)) + I @ eye
    leg = orbital(r[trailing] - hip, J[trailing], m[trailing]) + I[trailing] * eye[trailing]
    torso = orbital(r[3] - hip, J[3], m[3]) + I[2] * eye[2]
    return jnp.stack([total, leg, torso])
