"""The running biped as a :class:`jaxgait.gait.GaitModel` (McGeer 1989).

State: the take-off variables ``x = (θ_C, θ_F, Ω_C, Ω_F, l̇_C[, v_foot])`` (§4; ``v_foot`` with
finite friction).  θ_CT is pinned (it sets the energy level and the speed, §4), the slope γ is
solved (eq 5: ``S(x; γ) − x = 0``; SR = γ for a passive cycle, eq 7).  Modes (§6): *speed*
(the eigenvector most parallel to the family tangent ``dx*/dθ_CT``; eigenvalue exactly 1 for a
conservative cycle, neutral for stability), then of the rest the two of largest modulus
*totter*, the others *swing*; with friction, *slip* is the remaining eigenvector most aligned
with ``v_foot``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._status import Status
from ..gait import (FamilyOutputs, GaitKinds, LandingMap, LighterIterations, ResumableStride,
                    SurveyKeys, register_default_model)
from ._landing import landing_stride, takeoff_to_landing
from ._params import PARAM_NAMES, RunningParams, validate
from ._stride import (DEFAULT_OPTIONS, STATE_NAMES, StrideOptions, advance_stride, stride,
                      stride_start)

PI = jnp.pi
PI_F = math.pi
MODE_NAMES = ("speed", "swing", "totter", "slip")
#: default initial estimate (§4 form: θ_F = π − θ_C, Ω_C = −Ω_F = V, γ = 0).  V = 1.6 and
#: l̇_C = 0.8 converged to the half-scissor cycle most often in a survey of 200 random bipeds
#: (10 < K_leg < 40, 0.1 < K_hip < 0.5, 0.3 < θ_CT < 0.6); the paper's l̇_C ≈ 1 also works
#: for the default biped but falls over more often elsewhere.
DEFAULT_GUESS_SPEED = 1.6
DEFAULT_GUESS_LDOT = 0.8
#: the gaits a converged cycle can be (:meth:`RunningModel.classify`)
GAIT_NAMES = ("forward running", "backward running", "hopping in place")
#: |V| below this is hopping in place (the degenerate fixed points of the README's limitations:
#: legs on one line, no rotation, V = 0 to rounding; running cycles have |V| ≳ 0.1)
HOP_SPEED_TOL = 1e-6
#: flight times below this end a branch ("the flight phase vanishes", figure 4)
MIN_FLIGHT_TIME = 1e-3


class RunningModel(ResumableStride, LighterIterations, GaitKinds, FamilyOutputs, SurveyKeys,
                   LandingMap):
    """McGeer's running biped for the gait layer; ``options`` are its :class:`StrideOptions`
    (contact model, integrators, energy ledger)."""

    options: StrideOptions = eqx.field(static=True, default=DEFAULT_OPTIONS)

    pinned: ClassVar[int] = 0
    pinned_name: ClassVar[str] = "theta_ct"
    pinned_range: ClassVar[tuple] = (0.0, math.pi / 2)
    default_pinned: ClassVar[float] = 0.45
    solved: ClassVar[str] = "gamma"
    param_names: ClassVar[tuple] = tuple(n for n in PARAM_NAMES if n != "gamma")
    #: stance thrust and stance/torso torque, varied stride by stride (1989 §9, eq 22)
    control_names: ClassVar[tuple] = ("l_theta", "T_T")
    mode_names: ClassVar[tuple] = MODE_NAMES
    neutral_modes: ClassVar[tuple] = (0,)
    phases: ClassVar[tuple] = ("flight", "stance")
    gait_names: ClassVar[tuple] = GAIT_NAMES
    #: the landing-to-landing map's state (after the landing impulse, zero-slip; §9)
    landing_state_names: ClassVar[tuple] = STATE_NAMES

    @property
    def state_names(self):
        return self.options.contact.state_names

    @property
    def coarse_dt_scale(self):
        return self.options.coarse_dt_scale

    def validate(self, params):
        return validate(params)

    def stride(self, x, params):
        r = stride(x, params, self.options)
        return r.state, r, r.status

    def default_guess(self, params, pinned_value=0.45):
        th = jnp.asarray(pinned_value, jnp.float64)
        v = DEFAULT_GUESS_SPEED
        cols = [th, PI - th, jnp.full_like(th, v), jnp.full_like(th, -v),
                jnp.full_like(th, DEFAULT_GUESS_LDOT)]
        if self.options.state_size == 6:
            cols.append(jnp.zeros_like(th))
        return jnp.stack(cols), jnp.zeros_like(th)

    def classify(self, x, solved, outputs):
        v = outputs.speed
        return jnp.where(jnp.abs(v) < HOP_SPEED_TOL, 2, jnp.where(v > 0, 0, 1)).astype(jnp.int32)

    def family_outputs(self, outputs, params):
        return {"speed": outputs.speed, "tau0": outputs.tau0, "tau_c": outputs.tau_c,
                "tau_b": outputs.tau_b, "s": outputs.s, "impulse": outputs.impulse,
                "K_hip": jnp.asarray(params.K_hip, jnp.float64),
                "friction_work": outputs.energy["friction"],
                "slip_sequence": outputs.slip_sequence}

    def family_stop(self, extras):
        if float(extras["tau_b"]) < MIN_FLIGHT_TIME:
            return "the flight phase vanishes"
        return None

    def regime(self, extras):
        # finite friction: the sequence of stance boundary conditions ("F S", "F B S" …)
        if self.options.state_size != 6:
            return None
        from ._friction import slip_sequence_string

        return slip_sequence_string(extras["slip_sequence"])

    def survey_ranges(self):
        # Table 1's ranges (θ_CT itself is pinned); γ starts at 0 as in §4's estimate (the
        # table gives no range for it), v_foot (finite friction) at rest
        r = {"theta_f": (PI_F / 2, PI_F), "omega_c": (0.0, 2.0), "omega_f": (-2.0, 0.0),
             "ldot_c": (0.0, 2.0), "gamma": (0.0, 0.0)}
        if self.options.state_size == 6:
            r["v_foot"] = (0.0, 0.0)
        return r

    def survey_key(self, x, solved, gait):
        # hopping in place is a fixed point for every hop height l̇_C (README, known
        # limitations): one family, whatever l̇_C Newton lands on
        key = np.append(np.asarray(x, np.float64), solved)
        if int(gait) == GAIT_NAMES.index("hopping in place"):
            key[4] = 0.0
        return key

    def survey_outputs(self, outputs, params):
        # Table 1's rows below the state: s, τ0, ω_sc τ0 (here in units of π); SR = sin γ
        # (eq 7) for a gravity-powered cycle (gravity work D sin γ per stride s, D = s on a
        # cycle); the landing impulse (negative: the ground would pull)
        from ._dynamics import scissor_frequency

        tau0, s = jnp.asarray(outputs.tau0), jnp.asarray(outputs.s)
        return {"s": s, "speed": jnp.asarray(outputs.speed), "tau0": tau0,
                "tau_c": jnp.asarray(outputs.tau_c), "tau_b": jnp.asarray(outputs.tau_b),
                "omega_sc_tau0_over_pi": scissor_frequency(params) * tau0 / PI_F,
                "impulse": jnp.asarray(outputs.impulse),
                # undefined for hopping in place (s = 0)
                "specific_resistance": jnp.where(jnp.abs(s) > 1e-9,
                                                 jnp.asarray(outputs.gravity_work) / s,
                                                 jnp.nan)}

    def for_iterations(self):
        # Newton iterates without the energy ledger (it does not feed back into the motion)
        return RunningModel(dataclasses.replace(self.options, ledger=False))

    def phase_durations(self, outputs):
        return (outputs.tau_b, outputs.tau_c)

    def phase_dt(self):
        return (self.options.flight.dt, self.options.stance.dt)

    def max_time(self):
        return (self.options.flight.max_time, self.options.stance.max_time)

    def stride_start(self):
        return stride_start(self.options)

    def phase_time(self, progress):
        return progress.t

    def advance(self, x, params, progress, *, max_steps=None, phases=None, dt_scale=None,
                max_time=None):
        prog, r = advance_stride(x, params, self.options, progress, max_time=max_time,
                                 max_steps=max_steps, phases=self.phases if phases is None
                                 else phases, dt_scale=dt_scale)
        return prog, (r.state, r, r.status)

    def finish(self, x, solved, outputs, status):
        # the slope is an angle: report it in (−π, π]; |γ| ≥ π/2 is not a slope at all
        g = jnp.mod(solved + PI, 2 * PI) - PI
        g = jnp.where(g == -PI, PI, g)
        status = jnp.where((status == Status.OK) & (jnp.abs(g) >= PI / 2), Status.NO_CYCLE,
                           status)
        return x, g, status

    def landing_stride(self, y, params, *, flight_params=None):
        """:func:`jaxgait.running.landing_stride` with this model's options (zero-slip only):
        a :class:`~jaxgait.running.LandingStride`."""
        return landing_stride(y, params, self.options, flight_params=flight_params)

    def takeoff_to_landing(self, x, params):
        """:func:`jaxgait.running.takeoff_to_landing` with this model's options."""
        return takeoff_to_landing(x, params, self.options)

    def label_modes(self, z, v, t):
        overlap = jnp.abs(jnp.conj(v).T @ t)
        speed = jnp.argmax(overlap)
        n = z.shape[0]
        idx_n = jnp.arange(n)
        if n == 6:
            # finite friction: the "slip" mode is the other eigenvector most aligned with v_foot
            slip = jnp.argmax(jnp.where(idx_n == speed, -1.0, jnp.abs(v[5])))
        else:
            slip = -1
        taken = (idx_n == speed) | (idx_n == slip)
        mag = jnp.where(taken, -jnp.inf, jnp.abs(z))
        order = jnp.argsort(-mag)  # descending; speed/slip last
        rank = jnp.zeros(n, dtype=jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32))
        return jnp.where(idx_n == speed, 0,
                         jnp.where(idx_n == slip, 3, jnp.where(rank < 2, 2, 1))).astype(jnp.int32)


# a RunningParams alone (e.g. control.place_foot(y, params, target)) means this model, with the
# default (zero-slip) options
register_default_model(RunningParams, RunningModel)


def running_model(params: RunningParams | None = None,
                  stride_options: StrideOptions | None = None) -> RunningModel:
    """The :class:`RunningModel` for ``stride_options`` (default: the zero-slip model when every
    ``mu`` of ``params`` is infinite, else the finite-friction model)."""
    if stride_options is None:
        from ._stride import options_for

        stride_options = DEFAULT_OPTIONS if params is None else options_for(params)
    return RunningModel(stride_options)


def _is_zero_slip(params) -> bool:
    return bool(np.all(np.isinf(np.asarray(params.mu))))
