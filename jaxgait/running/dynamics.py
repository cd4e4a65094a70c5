"""Equations of motion of the running biped (McGeer 1989 appendices A–C, F), for research use.

The stride function :func:`jaxgait.running.stride` is built from these pieces; they are public
so that one can integrate the phases with another solver (SciPy, diffrax), check them against
independently derived equations, or build a variant of the stride.  All functions are pure,
jittable, vmappable and differentiable; ``p`` is a :class:`~jaxgait.running.RunningParams`.

Charts (axes of fig. 1: ``x`` normal to the ground, up; ``y`` along it, downhill):

- *flight*: ``(x_H, y_H, θ_C, θ_F, ẋ_H, ẏ_H, Ω_C, Ω_F)`` — hip position and leg angles;
- *stance*: ``(y_c, θ_C, θ_F, l_C, ẏ_c, Ω_C, Ω_F, l̇_C)`` — foot-centre position along the
  ground, leg angles, stance-leg length (zero slip: ``ẏ_c = R Ω_C``);
- *take-off*: ``x = (θ_C, θ_F, Ω_C, Ω_F, l̇_C)``, the stride map's state (§4).

One stride is :func:`takeoff_to_stance` → :func:`stance_to_flight` → flight
(:func:`flight_vector_field`, until :func:`swing_foot_height` falls through zero) →
:func:`landing` → stance (:func:`stance_vector_field`, until :func:`leg_force` falls through
zero) → :func:`stance_to_takeoff`.  :data:`FLIGHT` and :data:`STANCE` are the same two phases
as :class:`jaxgait.hybrid.Phase` objects, for :func:`jaxgait.hybrid.integrate_phase`.
"""
from ._dynamics import flight_vector_field as flight_vector_field
from ._dynamics import leg_force as leg_force
from ._dynamics import stance_vector_field as stance_vector_field
from ._dynamics import swing_foot_height as swing_foot_height
from ._stride import FLIGHT as FLIGHT
from ._stride import STANCE as STANCE
from ._stride import landing as landing
from ._stride import stance_to_flight as stance_to_flight
from ._stride import stance_to_takeoff as stance_to_takeoff
from ._stride import takeoff_to_stance as takeoff_to_stance

#: Notes on each name (the functions' own docstrings give the equations):
#:
#: - ``flight_vector_field(x, p)``: eqs 62–63, flight chart (8 entries) → its time derivative;
#: - ``stance_vector_field(x, p)``: eq 80 (zero slip, rolling foot), stance chart → derivative;
#: - ``swing_foot_height(x, p)``: flight → stance guard (Table 7), flight chart → scalar;
#: - ``leg_force(theta_c, l_c, ldot_c, p)``: eq 31; stance → flight guard (take-off at 0);
#: - ``FLIGHT``, ``STANCE``: the zero-slip phases with the stride's vector fields and guards
#:   (the guards include the failures: hip reaches the ground, leg compressed to the foot
#:   radius); a state may carry the energy-ledger accumulators after its 8 chart entries
#:   (``dynamic_size=8``) or not;
#: - ``takeoff_to_stance(x, p)``: take-off state → stance chart (``l_C`` from ``F_leg = 0``);
#: - ``stance_to_flight(xs, p)``: stance chart → flight chart at the same instant;
#: - ``landing(xf, p)``: foot strike (relabel, impulse, eqs 88–90) → ``(stance_state,
#:   impulse, impulse_loss, landing_state)``;
#: - ``stance_to_takeoff(xs, p)``: stance chart at take-off → take-off state.
__all__ = ["FLIGHT", "STANCE", "flight_vector_field", "landing", "leg_force",
           "stance_to_flight", "stance_to_takeoff", "stance_vector_field", "swing_foot_height",
           "takeoff_to_stance"]
