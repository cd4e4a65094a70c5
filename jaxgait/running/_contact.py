"""Contact models of the running biped's stance foot: one interface, two implementations.

A contact model says what happens between the swing foot's strike and take-off:

- :class:`ZeroSlip` — the foot rolls without slipping (McGeer 1989 §2, eq 80); the landing is
  the impulsive stop of appendix F (eqs 88–90); take-off state ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C)``.
- :class:`Coulomb` — finite friction μ (§11, appendices D–E): the foot sticks or slides, with
  a landing impulse only where sliding has no solution (below); take-off state
  ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C, v_foot)``.

Both are small frozen dataclasses (hashable: a :class:`~jaxgait.running.StrideOptions` field,
static under ``jit``) providing

- ``state_size``, ``state_names``: the take-off state;
- ``sequence_size``: length of the stance's boundary-condition sequence
  (:attr:`StrideResult.slip_sequence`);
- ``check(x, params)``: host-side validation (raises ``ValueError``);
- ``land(flight_state, params) -> (stance_state, impulse, impulse_loss, landing_state)``;
- ``stance(y, params, phase_options, *, ledger, max_time, max_steps, dt)
  -> (y_end, t, status, sequence)``: the stance integration (``y``: stance chart state,
  followed by the energy ledger when ``ledger``);
- ``takeoff_state(stance_chart_state, params)``: the take-off state.

The energy ledger is a *phase variant*: every phase exists with and without the ledger
accumulators (:func:`flight_phase`, :func:`stance_phase`, ``_friction.stance_phase``), chosen
from ``StrideOptions.ledger``.

**μ = ∞ in the Coulomb model.**  μ ≥ :data:`~jaxgait.running._friction.MU_CAP` (1e8) is
clipped to MU_CAP: Coulomb at μ = ∞ is the limit of finite friction, not a switch to the
zero-slip model.  The stance sticks wherever the sticking force is inside the (almost
unbounded) cone; the landing applies the appendix-F impulse exactly where the finite-μ model
does (a foot landing against a jammed slip direction, see :meth:`Coulomb.land`), and no
impulse where the zero-slip model's impulse would need the ground to pull (a foot landing
with forward speed slides briefly and stops).  Near a conservative cycle (landing tangential
speed → 0) the two models coincide.
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .. import _small as sm
from .._linalg import solve_small
from .._status import Status
from ..hybrid import Phase, PhaseSolution, integrate_phase
from . import _dynamics as dyn
from . import _friction as fr
from ._status import RunningStatus

PI = jnp.pi
STATE_NAMES = ("theta_c", "theta_f", "omega_c", "omega_f", "ldot_c")


# ------------------------------------------------------------------ phases (ledger variants)
def _flight_ledger(x, p):
    return jnp.concatenate([dyn.flight_vector_field(x, p), dyn.flight_powers(x, p)])


def _stance_ledger(x, p):
    return jnp.concatenate([dyn.stance_vector_field(x, p), dyn.stance_powers(x, p)])


# The ledger variants carry the accumulators (dyn.LEDGER_TERMS) after the 8 chart variables:
# quadratures (no rate depends on them: dynamic_size=8), which the RK stages skip.
FLIGHT_LEDGER = Phase(_flight_ledger, dyn.flight_guards, dyn.FLIGHT_DIRECTIONS, "flight",
                      dynamic_size=8)
FLIGHT_PLAIN = Phase(dyn.flight_vector_field, dyn.flight_guards, dyn.FLIGHT_DIRECTIONS,
                     "flight", dynamic_size=8)
STANCE_LEDGER = Phase(_stance_ledger, dyn.stance_guards, dyn.STANCE_DIRECTIONS, "stance",
                      dynamic_size=8)
STANCE_PLAIN = Phase(dyn.stance_vector_field, dyn.stance_guards, dyn.STANCE_DIRECTIONS,
                     "stance", dynamic_size=8)


def flight_phase(ledger: bool) -> Phase:
    """The flight phase with (state 8 + 5) or without (8) the energy ledger."""
    return FLIGHT_LEDGER if ledger else FLIGHT_PLAIN


def stance_phase(ledger: bool) -> Phase:
    """The zero-slip stance phase with (state 8 + 5) or without (8) the energy ledger."""
    return STANCE_LEDGER if ledger else STANCE_PLAIN


def phase_status(sol: PhaseSolution, fail_code):
    """Guard 0 fired: OK; any other guard: FELL; time limit: ``fail_code``."""
    return jnp.where(sol.status == Status.OK,
                     jnp.where(sol.event == 0, Status.OK, RunningStatus.FELL),
                     jnp.where(sol.status == Status.NO_EVENT, fail_code, sol.status))


# ------------------------------------------------------------------ foot strike
def relabel(xf):
    """Exchange leg roles in a flight state: new C = old F (θ_C' = θ_F − π, θ_F' = θ_C + π)."""
    return jnp.stack([xf[0], xf[1], xf[3] - PI, xf[2] + PI, xf[4], xf[5], xf[7], xf[6]])


def strike_configuration(xf, p):
    """At the swing foot's strike: relabel (new C = old F) and place the new stance chart.

    The striking leg is at its relaxed length ``l_zf`` (16); ``y_c`` puts its foot centre
    under the contact.  **Returns:** ``(q_f, qd_f, q_s, Φ)`` — the relabelled flight
    coordinates and velocities, the stance coordinates and ``Φ = ∂(flight)/∂(stance)``.
    """
    xf = relabel(xf[:8])
    q_f, qd_f = xf[:4], xf[4:]
    th_c, th_f = q_f[2], q_f[3]
    l_c = dyn.leg_free_length(th_c, p)
    y_c = q_f[1] - (l_c - p.R) * jnp.sin(th_c)
    q_s = jnp.stack([y_c, th_c, th_f, l_c])
    phi, _ = dyn.stance_chart_jacobian(q_s, jnp.zeros(4), p)
    return q_f, qd_f, q_s, phi


def landing(xf, p):
    """Foot strike of the swing leg: relabel, then the landing impulse (appendix F).

    The impulse is normal to the new stance leg (a spring transmits no axial impulse, eq 88)
    and stops the foot (no slip).  Projecting momentum conservation onto the stance chart
    gives eq 90 with the rolling constraint as a bordered system:

        [[Φᵀ M_f Φ, −Aᵀ], [A, 0]] [q̇_s⁺; P_y] = [Φᵀ M_f q̇_f⁻; 0],   Φ = ∂(chart_stance)/∂q_s.

    **Returns:** ``(stance_state, impulse, impulse_loss, landing_state)`` (``landing_state``:
    the 5 zero-slip entries, before the impulse).
    """
    q_f, qd_f, q_s, phi = strike_configuration(xf, p)
    th_c, th_f = q_s[1], q_s[2]
    m_f, _, _ = dyn.flight_terms(q_f, qd_f, p)
    # eq 90 on the rolling constraint: (Tᵀ Φᵀ M Φ T) u⁺ = Tᵀ Φᵀ M q̇_f⁻, q̇_s⁺ = T u⁺
    T = dyn.rolling_basis(p)
    pt = phi @ T
    u_plus = sm.solve_spd([list(r) for r in pt.T @ m_f @ pt], list(pt.T @ (m_f @ qd_f)))
    qd_s = T @ jnp.stack(u_plus)  # the same unrolled Cholesky as the stance vector field
    # impulse = change of mass-centre momentum (total mass 1), eq 41 integrated
    qd_f_plus = phi @ qd_s
    impulse_vec = (dyn.mass_centre_velocity(q_f, qd_f_plus, p)
                   - dyn.mass_centre_velocity(q_f, qd_f, p))
    impulse = jnp.linalg.norm(impulse_vec) * jnp.sign(impulse_vec[0])
    loss = 0.5 * (qd_f @ m_f @ qd_f - qd_f_plus @ m_f @ qd_f_plus)
    qd_s_minus = solve_small(phi, qd_f)
    landing_state = jnp.stack([th_c, th_f, qd_s_minus[1], qd_s_minus[2], qd_s_minus[3]])
    return jnp.concatenate([q_s, qd_s]), impulse, loss, landing_state


def landing_no_impulse(xf, p):
    """Foot strike without an impulse: the velocities carry over (4×4 chart Jacobian
    inverted).  **Returns:** ``(stance_state, landing_state)``, ``landing_state`` with the
    foot's tangential speed ``v_foot = ẏ_c − R Ω_C`` as its 6th entry."""
    _, qd_f, q_s, phi = strike_configuration(xf, p)
    th_c, th_f = q_s[1], q_s[2]
    qd_s = solve_small(phi, qd_f)
    landing_state = jnp.stack([th_c, th_f, qd_s[1], qd_s[2], qd_s[3], qd_s[0] - p.R * qd_s[1]])
    return jnp.concatenate([q_s, qd_s]), landing_state


def _is_concrete_finite(mu) -> bool:
    return (not isinstance(mu, jax.core.Tracer)) and bool(np.any(np.isfinite(np.asarray(mu))))


# ------------------------------------------------------------------ the two models
@dataclasses.dataclass(frozen=True)
class ZeroSlip:
    """Rolling contact, impulsive landing (appendix F); 5 take-off variables.  Only for
    μ = ∞ (a finite μ with this model is refused: use :class:`Coulomb`)."""

    @property
    def state_size(self) -> int:
        return 5

    @property
    def state_names(self) -> tuple:
        return STATE_NAMES

    @property
    def sequence_size(self) -> int:
        return 1

    def check(self, x, p) -> None:
        if _is_concrete_finite(p.mu):
            raise ValueError("mu is finite but the stride options use the zero-slip contact "
                             "model; pass StrideOptions(contact=Coulomb()) (e.g. "
                             "FRICTION_OPTIONS)")
        if x.shape[0] != 5:
            raise ValueError("the zero-slip take-off state has 5 entries (θ_C, θ_F, Ω_C, Ω_F, "
                             "l̇_C); use StrideOptions(contact=Coulomb()) for 6")

    def land(self, xf, p):
        return landing(xf, p)

    def stance(self, y, p, options, *, ledger: bool, max_time=None, max_steps=None, dt=None):
        sol = integrate_phase(stance_phase(ledger), y, p, options, max_time=max_time,
                              max_steps=max_steps, dt=dt)
        return (sol.x, sol.t, phase_status(sol, RunningStatus.NO_TAKEOFF),
                jnp.zeros((1,), jnp.int32))

    def takeoff_state(self, xs, p):
        return jnp.stack([xs[1], xs[2], xs[5], xs[6], xs[7]])


@dataclasses.dataclass(frozen=True)
class Coulomb:
    """Coulomb friction μ (``params.mu``): stick/slip stance of §11 and appendix E, with any
    number (up to ``max_switches``) of switches per stance; 6 take-off variables (v_foot).

    μ = ∞ is allowed and means the limit of finite μ (see the module docstring).  The stance
    runs to its end in one call (no step budget)."""

    #: maximum stick/slip switches within one stance
    max_switches: int = 8

    def __post_init__(self):
        if not (isinstance(self.max_switches, int) and self.max_switches >= 1):
            raise ValueError(f"max_switches must be a positive integer, got {self.max_switches!r}")

    @property
    def state_size(self) -> int:
        return 6

    @property
    def state_names(self) -> tuple:
        return STATE_NAMES + ("v_foot",)

    @property
    def sequence_size(self) -> int:
        return self.max_switches + 1

    def check(self, x, p) -> None:
        if x.shape[0] != 6:
            raise ValueError("the friction model's take-off state has 6 entries "
                             "(θ_C, θ_F, Ω_C, Ω_F, l̇_C, v_foot)")

    def land(self, xf, p):
        """Foot strike with friction μ.  The leg spring transmits no axial impulse, so any
        landing impulse is normal to the leg (eq 88): its tangential/normal ratio is
        |cot θ_C|.  The foot lands with tangential speed v₀ and the model takes

        - **no impulse** (velocities carry over; the foot slides, or sticks if at rest)
          wherever sliding in the direction s = sgn v₀ has a solution, i.e. the normal-force
          denominator cos θ_C − s μ sin θ_C (eq 30) is positive — always for a forward-moving
          foot ahead of the hip (θ_C < 0, s = +1), so a landing never needs the ground to pull;
        - **the impulsive stop of appendix F** where that slide jams (cos θ_C − s μ sin θ_C ≤ 0,
          i.e. μ ≥ |cot θ_C| with s sin θ_C > 0): exactly then the normal impulse pushes
          and lies inside the friction cone (|cot θ_C| ≤ μ), so the foot sticks at once.

        At rest (|v₀| ≤ :data:`~jaxgait.running._friction.REST_SPEED`) no impulse is needed.
        **Returns:** ``(stance_state, impulse, impulse_loss, landing_state)`` with
        ``landing_state`` the 6 entries before any impulse."""
        xs_f, ls = landing_no_impulse(xf, p)
        v0 = ls[5]
        s0 = jnp.where(v0 > 0, 1.0, -1.0)
        jam = (jnp.abs(v0) > fr.REST_SPEED) & (fr.slip_denominator(xs_f[1], p, s0) <= 0.0)
        xs_i, imp_i, loss_i, _ = landing(xf, p)
        return (jnp.where(jam, xs_i, xs_f), jnp.where(jam, imp_i, 0.0),
                jnp.where(jam, loss_i, 0.0), ls)

    def stance(self, y, p, options, *, ledger: bool, max_time=None, max_steps=None, dt=None):
        # max_steps is not supported: the stick/slip stance runs to its end in one call
        return fr.friction_stance(y, p, options, self.max_switches, max_time=max_time, dt=dt,
                                  ledger=ledger)

    def takeoff_state(self, xs, p):
        return jnp.stack([xs[1], xs[2], xs[5], xs[6], xs[7], xs[4] - p.R * xs[5]])


ContactModel = ZeroSlip | Coulomb
