"""The exact walker: McGeer's biped with full nonlinear stance dynamics (beyond the paper).

Same machine as the linearised model — legs with round feet of radius ``R``, mass centres ``c``
up and ``w`` forward, radius of gyration ``r_gyr``, hip mass ``m_H``, optionally a perfectly
stabilised torso and constant stance/hip torques — but the stance phase obeys the exact
Lagrangian equations ``M(q) q̈ + bias(q, q̇) = Q_g(q, γ) + T`` of :mod:`._bodies` (every term
from the derivatives of the mass-centre positions, written out in :func:`accelerations` and
checked against automatic differentiation of the positions), integrated with
:func:`jaxgait.hybrid.integrate_phase`, with heel strike as an event and the same impulsive
support transfer (angular momentum about the new contact point and of the trailing leg about the
hip) evaluated at the exact event configuration.  Comparing it with :mod:`._cycle` measures the
error of the paper's linearisation about legs-vertical.

**Heel-strike guard.**  With matched legs the swing foot's height above the surface is
``(1 − R)(cos θ_C + cos θ_F) = −2(1 − R) sin(s/2) sin(ψ/2)`` with ``s = θ_C + θ_F − π`` (zero when
the legs are symmetric: heel strike) and ``ψ = θ_C − θ_F + π`` (zero when they are parallel: the
rigid swing foot scuffing through the surface near mid-stance, which is ignored as in the paper
and in the "simplest walking model").  The guard is ``s`` once the swing leg is ahead (``ψ > 0``)
and ``|s|`` before; it fires on an upward crossing, i.e. the foot coming down onto the ground
ahead of the stance foot.  Two more guards report a fall (``|θ_C| > 1.2``).

**The simplest walking model.**  Point feet, all leg mass at the feet and no leg inertia
(``R = c = r_gyr = w = 0``), and ``m_H = 1/(1 + 2β)`` with ``β = m/M → 0`` reduce the equations
to Garcia et al. (1998): ``θ̈ = sin(θ − γ)``, ``φ̈ = θ̈ + θ̇² sin φ − cos(θ − γ) sin φ`` with
``θ = −θ_C`` and ``φ = θ_F − π − θ_C``; see :func:`simplest_walker_params`.  Leg-length change
(``delta_l``) and the swaying torso are not modelled here.

Its period-one cycles (:func:`~jaxgait.walking.exact_steady_cycle`, by the gait layer's Newton
on the models of :mod:`._model`) are in :mod:`._exact_cycle`.
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._status import Status
from ._status import WalkingStatus
from ..hybrid import Phase, PhaseOptions, integrate_phase
from . import _bodies, _transfer
from ._params import WalkerParams, as_float_params

_FALL_ANGLE = 1.2
DEFAULT_OPTIONS = PhaseOptions(dt=0.01, max_time=12.0, tableau="rk4", event_iterations=8)


def simplest_walker_params(beta: float = 1e-6) -> WalkerParams:
    """Parameters reducing the biped to Garcia et al.'s simplest walking model.

    ``R = 0`` (point feet), ``c = 0`` and ``r_gyr = 0`` (each leg a point mass ``m`` at its foot),
    ``w = 0``, and a hip mass ``M`` with ``β = m/M``: in the paper's units (total mass 1)
    ``m_H = 1/(1 + 2β)``.  As ``β → 0`` the equations become Garcia's (time unit ``sqrt(l/g)``).
    """
    return WalkerParams(R=0.0, r_gyr=0.0, c=0.0, w=0.0, m_H=1.0 / (1.0 + 2.0 * beta))


def _q3(p, x):
    return jnp.stack([x[0], x[1], jnp.asarray(p.theta_T, float)])


def _position_derivatives(p: WalkerParams, q, v):
    """Jacobian ``J = ∂r/∂q`` (4, 2, 3) of the mass-centre positions of
    :func:`._bodies.positions` (stance leg, swing leg, hip, torso; ``q = (θ_C, θ_F, θ_T)``)
    and their second derivatives along the stance/swing speeds ``r''[v, v]`` (4, 2), the torso
    held (``θ̇_T = 0``).  Written out: each position is a sum of terms ``a·e(θ) + b·n(θ)`` in
    one angle each, with ``e' = n``, ``n' = −e`` (and the rolling foot centre ``(Rθ_C, R)``);
    the tests check them against ``jax`` differentiation of the positions."""
    R, c, w, c_T = (jnp.asarray(a, float) for a in (p.R, p.c, p.w, p.c_T))
    e0, n0 = _bodies.unit(q[0]), _bodies.perp(q[0])
    e1, n1 = _bodies.unit(q[1]), _bodies.perp(q[1])
    n2 = _bodies.perp(jnp.asarray(p.theta_T, float))
    rho = jnp.stack([R, jnp.zeros_like(R)])  # d(foot centre)/dθ_C
    o = jnp.zeros(2)
    j_hip = rho + (1 - R) * n0
    J = jnp.stack([jnp.stack([rho + (c - R) * n0 - w * e0, o, o], -1),
                   jnp.stack([j_hip, (1 - c) * n1 + w * e1, o], -1),
                   jnp.stack([j_hip, o, o], -1),
                   jnp.stack([j_hip, o, c_T * n2], -1)])
    a_hip = -(1 - R) * v[0] ** 2 * e0
    acc0 = jnp.stack([-v[0] ** 2 * ((c - R) * e0 + w * n0),
                      a_hip + v[1] ** 2 * (w * n1 - (1 - c) * e1), a_hip, a_hip])
    return J, acc0


def accelerations(p: WalkerParams, q, v, gamma):
    """Exact stance accelerations ``q̈`` (2,) for legs (+ perfectly stabilised torso).

    ``M q̈ = Q_g + T − bias`` with ``M = Σ m JᵀJ + diag(I)``, ``Q_g = Σ m Jᵀ g`` and
    ``bias = Σ m Jᵀ r''[q̇, q̇]`` — the expressions of :mod:`._bodies`, from the position
    derivatives of :func:`_position_derivatives` (hand-written: tracing and compiling the
    stance integration is about half as long as with three ``jax.jacfwd`` of the positions;
    the tests compare with :func:`._bodies.mass_matrix` and friends), the torso row folded in
    by :data:`._bodies.STABILISED_ROWS`.
    """
    J, acc0 = _position_derivatives(p, q, v)
    m = _bodies.masses(p)
    M = jnp.einsum("i,ika,ikb->ab", m, J, J) + jnp.diag(_bodies.body_inertias(p))
    g = jnp.stack([jnp.sin(gamma), -jnp.cos(gamma)])
    rhs = (jnp.einsum("i,ika,k->a", m, J, g) + _bodies.applied_torques(p)
           - jnp.einsum("i,ika,ik->a", m, J, acc0))
    rows = _bodies.STABILISED_ROWS
    return jnp.linalg.solve(rows @ M[:, :2], rows @ rhs)


def _vector_field(x, args):
    p, gamma = args
    return jnp.concatenate([x[2:], accelerations(p, x[:2], x[2:], gamma)])


def _guards(x, args):
    s = x[0] + x[1] - jnp.pi
    psi = x[0] - x[1] + jnp.pi
    heel = jnp.where(psi > 0, s, jnp.abs(s))
    return jnp.stack([heel, x[0] - _FALL_ANGLE, -_FALL_ANGLE - x[0]])


STANCE_PHASE = Phase(vector_field=_vector_field, guards=_guards, directions=(1, 1, 1),
                     name="exact stance")


def mechanical_energy(p: WalkerParams, x, gamma):
    """Kinetic plus potential energy of state ``x = (θ_C, θ_F, Ω_C, Ω_F)`` (stabilised torso)."""
    q3 = _q3(p, x)
    v3 = jnp.concatenate([x[2:], jnp.zeros(1)])
    return _bodies.kinetic_energy(p, q3, v3) + _bodies.potential_energy(p, q3, gamma)


class ExactStep(eqx.Module):
    """One exact step: next ``state = (α, Ω_C, Ω_F)``, period ``tau``, the pre-transfer state
    ``x_minus`` (θ_C, θ_F, Ω_C, Ω_F), and a ``status`` (``OK``, ``FELL``, ``NO_EVENT``, …)."""

    state: jax.Array
    tau: jax.Array
    x_minus: jax.Array
    status: jax.Array


def exact_step(params: WalkerParams, state, gamma, *, impulse=None,
               options: PhaseOptions = DEFAULT_OPTIONS) -> ExactStep:
    """The exact S-to-S map: start ``(α_k, Ω_k)`` just after transfer → ``(α_{k+1}, Ω_{k+1})``.

    Optional constant toe-off impulse ``[normal, forward]`` at the trailing foot centre (eq 35).
    Forward-mode differentiable (event time included); vmappable.  ``params.delta_l`` must be 0.
    """
    p = as_float_params(params)
    state = jnp.asarray(state, float)
    alpha, omega = state[0], state[1:3]
    if impulse is not None:
        Gamma, _ = _transfer.impulse_coupling(p, alpha, None, "stabilised")
        omega = omega + Gamma @ jnp.asarray(impulse, float)
    x0 = jnp.concatenate([jnp.stack([-alpha, jnp.pi + alpha]), omega])
    sol = integrate_phase(STANCE_PHASE, x0, (p, jnp.asarray(gamma, float)), options)
    x = sol.x
    q_old = _q3(p, x)
    Lam = _transfer.transfer_matrix(p, q_old, "stabilised")
    new_state = jnp.concatenate([x[0][None], Lam @ x[2:]])
    status = jnp.where(sol.status != Status.OK, sol.status,
                       jnp.where(sol.event == 0, Status.OK, WalkingStatus.FELL))
    return ExactStep(state=new_state, tau=sol.t, x_minus=x, status=status.astype(jnp.int32))


def exact_step_trajectory(params: WalkerParams, state, gamma, *,
                          options: PhaseOptions = DEFAULT_OPTIONS):
    """Record one exact step for plotting (one parameter set, on the host).

    The stance of :func:`exact_step` from the start-of-step state ``(α, Ω_C, Ω_F)`` on slope
    ``gamma``, sampled at every integration step, the heel-strike event state last.

    **Returns** ``(t (T,), x (T, 4), status)``: times from 0, the stance states
    ``(θ_C, θ_F, Ω_C, Ω_F)`` (before the support transfer) and the step's status as
    :class:`ExactStep`'s (``OK``: heel strike; ``FELL``, ``NO_EVENT``, …).
    """
    import numpy as np

    p = as_float_params(params)
    state = jnp.asarray(state, float)
    x0 = jnp.concatenate([jnp.stack([-state[0], jnp.pi + state[0]]), state[1:3]])
    tr = integrate_phase(STANCE_PHASE, x0, (p, jnp.asarray(gamma, float)), options,
                         record=True)
    ts, xs = np.asarray(tr.ts), np.asarray(tr.xs)
    keep = np.isfinite(ts) & np.all(np.isfinite(xs), axis=1)
    sol = tr.solution
    status = (int(sol.status) if int(sol.status) != int(Status.OK) else
              int(Status.OK) if int(sol.event) == 0 else int(WalkingStatus.FELL))
    return ts[keep], xs[keep], status
