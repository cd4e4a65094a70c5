"""Closed-form estimates of McGeer 1989 (§7, §8, §12.1) to compare with exact running cycles.

All functions are pure JAX (``jit``/``vmap``/``grad``-able, float64) and broadcast over arrays.
Inputs are checked at the API boundary when they are concrete (``ValueError``); under tracing
the checks are skipped and out-of-domain inputs give NaN.

Contents (dimensionless units of §2: ``m = l_0 = g = 1``):

- stance-time approximation of §12.1, eqs 33–40: :func:`stance_frequency` (34),
  :func:`equilibrium_extension` (35), :func:`stance_equation_solution` (36),
  :func:`stance_rebound_parameter` (37), :func:`stance_time_approximation` (37–40) and the
  printed arcsin form :func:`stance_time_arcsin` (38 with the corrected root selection 39–40);
- energy supply, §8: :func:`torso_torque_estimate` (13), :func:`torso_torque` (14),
  :func:`torso_lean_angle` (14 inverted), :func:`torso_lean_for_slope` (15),
  :func:`thrust_estimate` (21) and :func:`thrust_estimate_refined` (18);
- energetics, §7: :func:`specific_resistance` (7), :func:`aerodynamic_resistance` (8–9),
  :func:`foot_mass_loss` (10–11).

Errata found by re-deriving §12.1 (see :func:`stance_time_approximation`):

- eq 33's right-hand side is ``ω'_l² Δl_eq`` (printed ``ω'_l Δl_eq``, dimensionally wrong:
  with ``Δl_C = Δl_eq`` constant the equation must balance, and eq 35 divides by ``ω'_l²``);
- eq 37: solving eq 36 for ``Δl_C = 0`` gives ``(1 − cos ω'_l τ_c)/sin ω'_l τ_c =
  + l̇_CT/(ω'_l Δl_eq) ≡ v_O`` (printed with two minus signs); with this ``v_O``, eq 38 is
  right as printed;
- eqs 39–40: the branch test is ``1 − v_O sin ω'_l τ_c`` (which equals ``cos ω'_l τ_c``),
  printed ``1 + v_O sin``; as printed it is ``1 + 2v_O²/(1 + v_O²) > 0`` always.  Moreover for
  ``−1 < v_O < 0`` (gravity beats the centrifugal effect and the rebound is slow) the physical
  root is ``arcsin(·) + 2π`` (in ``(3π/2, 2π)``), outside both printed ranges.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "stance_frequency", "equilibrium_extension", "stance_equation_solution",
    "stance_rebound_parameter", "stance_time_approximation", "stance_time_arcsin",
    "torso_torque_estimate", "torso_torque", "torso_lean_angle", "torso_lean_for_slope",
    "thrust_estimate", "thrust_estimate_refined",
    "specific_resistance", "aerodynamic_resistance", "foot_mass_loss", "FootMassLoss",
]


# ----------------------------------------------------------------------------- validation
def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _check(name: str, x, *, lo=None, lo_incl=True, hi=None, hi_incl=True, finite=True):
    """Range check of a concrete input (no-op on tracers); raises ``ValueError``."""
    if not _concrete(x):
        return
    v = np.asarray(x, dtype=np.float64)
    if np.any(np.isnan(v)):
        raise ValueError(f"{name} must not be NaN")
    if finite and not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite; got {np.ravel(v)[:5].tolist()}")
    if lo is not None:
        bad = (v < lo) if lo_incl else (v <= lo)
        if np.any(bad):
            op = ">=" if lo_incl else ">"
            raise ValueError(f"{name} must be {op} {lo:g}; got {np.ravel(v[bad])[:5].tolist()}")
    if hi is not None:
        bad = (v > hi) if hi_incl else (v >= hi)
        if np.any(bad):
            op = "<=" if hi_incl else "<"
            raise ValueError(f"{name} must be {op} {hi:g}; got {np.ravel(v[bad])[:5].tolist()}")


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


# ----------------------------------------------------------------- §12.1 stance time (33–40)
def stance_frequency(params, omega_c):
    """Eq 34: softened bounce frequency ``ω'_l = sqrt(K_leg − Ω_C²)``.

    The centrifugal effect of the stance leg's rotation at rate ``Ω_C`` "softens" the leg
    spring.  NaN where ``Ω_C² ≥ K_leg`` (no oscillatory rebound).
    """
    _check("omega_c", omega_c)
    w2 = params.K_leg - _f64(omega_c) ** 2
    return jnp.where(w2 > 0, jnp.sqrt(jnp.where(w2 > 0, w2, 1.0)), jnp.nan)


def equilibrium_extension(params, omega_c):
    """Eq 35: equilibrium extension of the stance spring with legs vertical, ``Ω_F = −Ω_C``,

        Δl_eq = ([l_0 − R − (1 − m_T)(l_0 − c)] Ω_C² − 1) / ω'_l²,      l_0 = 1.

    Derived from row 3 of eq 80 with ``θ_C = 0``, ``θ_F = π``, ``w = 0``, ``γ = 0`` and the
    angular accelerations neglected: the leg axis is then ``x̂``, ``r_PH = l_C x̂``,
    ``r_HC = r_HF = −(1 − c) x̂``, and ``l̈_C − [l_C − R − (1 − m_T)(1 − c)] Ω_C² = −1 −
    K_leg Δl_C`` (``2 m_leg = 1 − m_T``), i.e. eq 33 with this ``Δl_eq``.  Positive at normal
    running speeds (centrifugal effect beats gravity); ``−1/K_leg`` at ``Ω_C = 0``.
    """
    om = _f64(omega_c)
    w = stance_frequency(params, om)
    arm = 1.0 - params.R - (1.0 - params.m_T) * (1.0 - params.c)
    return (arm * om**2 - 1.0) / w**2


def stance_equation_solution(tau, params, ldot_ct, omega_c):
    """Eq 36: ``Δl_C(τ) = Δl_eq (1 − cos ω'_l τ) − (l̇_CT/ω'_l) sin ω'_l τ``.

    The solution of eq 33, ``l̈_C + ω'_l² Δl_C = ω'_l² Δl_eq``, from landing (``τ = 0``) with
    ``Δl_C = 0`` and ``l̇_C = −l̇_CT`` (the mirror image of take-off).  ``Δl_C = l_C − l_0``.
    """
    _check("ldot_ct", ldot_ct)
    tau = _f64(tau)
    w = stance_frequency(params, omega_c)
    dl = equilibrium_extension(params, omega_c)
    return dl * (1.0 - jnp.cos(w * tau)) - _f64(ldot_ct) / w * jnp.sin(w * tau)


def stance_rebound_parameter(params, ldot_ct, omega_c):
    """Eq 37: ``v_O ≡ l̇_CT / (ω'_l Δl_eq)``, so that ``tan(ω'_l τ_c / 2) = v_O``.

    (Printed as ``(1 − cos)/sin = −l̇_CT/(ω'_l Δl_eq) ≡ −v_O``; the signs contradict eq 36 —
    see the module docstring.)
    """
    _check("ldot_ct", ldot_ct, lo=0.0, lo_incl=False)
    w = stance_frequency(params, omega_c)
    return _f64(ldot_ct) / (w * equilibrium_extension(params, omega_c))


def stance_time_approximation(params, ldot_ct, omega_c):
    """Stance time τ_c of the 1-D rebound model of §12.1 (eqs 33–40).

    **Arguments:** ``params`` (:class:`RunningParams`; uses ``K_leg, R, m_T, c``), the
    take-off extension rate ``ldot_ct = l̇_CT > 0`` and the stance-leg rate ``omega_c = Ω_C``
    (the paper evaluates it with ``l̇_CT`` and ``Ω_C`` "from the exact cycle calculation", i.e.
    the take-off state).  Arrays broadcast.

    **Returns:** τ_c, the first positive root of eq 36, ``Δl_C(τ_c) = 0``:

        ω'_l τ_c = 2 atan2(l̇_CT, ω'_l Δl_eq)   ∈ (0, 2π),

    which is ``2 arctan v_O`` for ``Δl_eq > 0`` (normally ``v_O > 1``, so ``π/2 < ω'_l τ_c < π``
    as the paper says) and ``2 arctan v_O + 2π`` for ``Δl_eq < 0``; ``π/ω'_l`` when ``Δl_eq = 0``.
    This equals eq 38 with the corrected root selection (:func:`stance_time_arcsin`) wherever
    the latter is defined, and is smooth in its inputs (no branch switch at ``|v_O| = 1``).

    Derivation of the root: with ``tan(x/2) = v_O`` (eq 37 corrected), ``sin x = 2v_O/(1 +
    v_O²)`` (eq 38) and ``cos x = (1 − v_O²)/(1 + v_O²) = 1 − v_O sin x``; the first positive
    ``x`` with ``tan(x/2) = l̇_CT/(ω'_l Δl_eq)`` is ``2 atan2(l̇_CT, ω'_l Δl_eq)`` because
    ``l̇_CT > 0`` puts ``atan2`` in ``(0, π)``.  NaN where ``Ω_C² ≥ K_leg``.

    Raises ``ValueError`` for concrete ``ldot_ct ≤ 0`` (the leg must be extending at take-off)
    or non-finite inputs.
    """
    _check("ldot_ct", ldot_ct, lo=0.0, lo_incl=False)
    _check("omega_c", omega_c)
    w = stance_frequency(params, omega_c)
    dl = equilibrium_extension(params, omega_c)
    return 2.0 * jnp.arctan2(_f64(ldot_ct), w * dl) / w


def stance_time_arcsin(params, ldot_ct, omega_c):
    """Eq 38, ``τ_c = arcsin(2v_O/(1 + v_O²))/ω'_l``, with the root selection (39)–(40)
    corrected (``cos ω'_l τ_c = 1 − v_O sin ω'_l τ_c``):

    - ``|v_O| > 1`` (``cos < 0``): ``ω'_l τ_c = π − arcsin(·)`` ∈ (π/2, 3π/2)   (39);
    - ``0 < v_O < 1``: ``ω'_l τ_c = arcsin(·)`` ∈ (0, π/2)                     (40);
    - ``−1 < v_O < 0``: ``ω'_l τ_c = arcsin(·) + 2π`` ∈ (3π/2, 2π) (eq 40's printed range
      would give a negative time here).

    Provided to document the printed form; :func:`stance_time_approximation` is the same
    function written without branches.
    """
    v = stance_rebound_parameter(params, ldot_ct, omega_c)
    w = stance_frequency(params, omega_c)
    a = jnp.arcsin(2.0 * v / (1.0 + v**2))
    x = jnp.where(jnp.abs(v) > 1.0, jnp.pi - a, jnp.where(v > 0, a, a + 2.0 * jnp.pi))
    return x / w


# ------------------------------------------------------------------- §8 energy supply (13–21)
def torso_torque_estimate(s, theta_ct, gamma_p, gamma):
    """Eq 13: stance/torso torque needed to run on slope γ, ``T_T ≈ s (γ_P − γ)/(2 θ_CT)``.

    From the energy balance (12) of a symmetric cycle: ``T_T`` does work ``2 T_T θ_CT`` on
    the stance leg per stride, replacing the gravity work ``s (γ_P − γ)`` (small slopes).
    ``s``: stride length (> 0); ``theta_ct``: take-off stance angle (> 0); ``gamma_p``: the
    slope of the passive cycle at the same speed; ``gamma``: the slope actually run on.
    """
    _check("s", s, lo=0.0, lo_incl=False)
    _check("theta_ct", theta_ct, lo=0.0, lo_incl=False)
    _check("gamma_p", gamma_p)
    _check("gamma", gamma)
    return _f64(s) * (_f64(gamma_p) - _f64(gamma)) / (2.0 * _f64(theta_ct))


def torso_torque(theta_t, m_T, c_T, gamma=0.0):
    """Eq 14: torque on the stance leg from a torso of mass ``m_T`` (centroid ``c_T`` above
    the hip) held at angle ``θ_T`` from the surface normal: ``T_T = m_T c_T sin(θ_T + γ)``."""
    _check("theta_t", theta_t)
    _check("m_T", m_T, lo=0.0)
    _check("c_T", c_T, lo=0.0)
    _check("gamma", gamma)
    return _f64(m_T) * _f64(c_T) * jnp.sin(_f64(theta_t) + _f64(gamma))


def torso_lean_angle(torque, m_T, c_T, gamma=0.0):
    """Eq 14 inverted: torso angle from the surface normal that produces ``T_T``,
    ``θ_T = arcsin(T_T/(m_T c_T)) − γ`` (the root with ``|θ_T + γ| ≤ π/2``).

    Raises ``ValueError`` when concrete ``|T_T| > m_T c_T`` (no lean can supply it) or the
    masses/lengths are not positive; NaN under tracing.
    """
    _check("m_T", m_T, lo=0.0, lo_incl=False)
    _check("c_T", c_T, lo=0.0, lo_incl=False)
    _check("torque", torque)
    _check("gamma", gamma)
    ratio = _f64(torque) / (_f64(m_T) * _f64(c_T))
    if _concrete(ratio) and np.any(np.abs(np.asarray(ratio)) > 1.0):
        raise ValueError(f"|T_T| must not exceed m_T c_T (a torso lean of ±π/2); "
                         f"got T_T/(m_T c_T) = {np.ravel(np.asarray(ratio))[:5].tolist()}")
    return jnp.arcsin(ratio) - _f64(gamma)


def torso_lean_for_slope(s, theta_ct, gamma_p, gamma, m_T, c_T):
    """Eq 15: torso angle for running on slope γ,
    ``sin(θ_T + γ) ≈ s (γ_P − γ)/(2 m_T c_T θ_CT)`` — eq 13 substituted in eq 14.

    For small angles ``θ_T + γ ≈ [s/(2 m_T c_T θ_CT)] (γ_P − γ)``.
    """
    return torso_lean_angle(torso_torque_estimate(s, theta_ct, gamma_p, gamma), m_T, c_T, gamma)


def thrust_estimate(gamma_p, gamma):
    """Eq 21: stance-thrust ramp coefficient (16) for running on slope γ, ``l_θ ≈ γ_P − γ``.

    The paper notes the exact cycles need less: "l_θ turns out to be about one-third again more
    powerful than indicated by (21)"; see :func:`thrust_estimate_refined` for eq 18.
    """
    _check("gamma_p", gamma_p)
    _check("gamma", gamma)
    return _f64(gamma_p) - _f64(gamma)


def thrust_estimate_refined(gamma_p, gamma, theta_ct, tau_c, speed):
    """Eq 18 solved for ``l_θ`` with ``s/τ0 = V`` (20) but *without* eq 19:
    ``l_θ ≈ (γ_P − γ) τ_c V/(2 θ_CT)``.  Reduces to eq 21 when ``2θ_CT/τ_c = V``."""
    _check("theta_ct", theta_ct, lo=0.0, lo_incl=False)
    _check("tau_c", tau_c, lo=0.0, lo_incl=False)
    _check("speed", speed, lo=0.0, lo_incl=False)
    return thrust_estimate(gamma_p, gamma) * _f64(tau_c) * _f64(speed) / (2.0 * _f64(theta_ct))


# ----------------------------------------------------------------------- §7 energetics (7–11)
def specific_resistance(gamma):
    """Eq 7 for a gravity-powered biped in a steady cycle on slope γ: ``SR = sin γ``.

    SR is mechanical work per unit weight and distance.  Per stride gravity supplies
    ``m g s sin γ`` with ``s`` measured *along the surface* (as the library's
    ``StrideResult.s``, whose ``gravity_work`` is ``s sin γ``), so ``SR = sin γ`` exactly;
    the paper's "equal (for SR ≪ 1) to the steady descent angle" is its small-angle limit
    (the difference, ``γ³/6``, is below 2e-4 for γ < 0.1).  Negative for uphill running
    (energy must be supplied).  ``|γ| < π/2`` required (``ValueError`` when concrete).
    """
    _check("gamma", gamma, lo=-np.pi / 2, lo_incl=False, hi=np.pi / 2, hi_incl=False)
    return jnp.sin(_f64(gamma))


def aerodynamic_resistance(speed, air_mass_ratio=0.01, drag_coefficient=1.0):
    """Eqs 8–9: aerodynamic contribution to SR, ``F_D/(m g) = ½ V² (ρ A_f l_0/m) C_D``.

    ``speed``: dimensionless ``V/sqrt(g l_0)`` (≥ 0); ``air_mass_ratio``: ``ρ A_f l_0 / m``,
    "the normalised mass of the cube of air roughly enclosing the model", of order 0.01 on
    Earth (≥ 0); ``drag_coefficient``: ``C_D`` ≈ 1 for a human [Hoerner 65] (≥ 0).  The paper's
    figures: ≈ 0.01 jogging (V ≈ 1.4) and 0.05–0.06 sprinting (V = 3.5).
    """
    _check("speed", speed, lo=0.0)
    _check("air_mass_ratio", air_mass_ratio, lo=0.0)
    _check("drag_coefficient", drag_coefficient, lo=0.0)
    return 0.5 * _f64(speed) ** 2 * _f64(air_mass_ratio) * _f64(drag_coefficient)


class FootMassLoss(NamedTuple):
    """Eqs 10–11: ``energy`` = ΔE lost per stride, ``specific_resistance`` = ΔE/s."""

    energy: jax.Array
    specific_resistance: jax.Array


def foot_mass_loss(m_f, ldot_ct, s):
    """Eqs 10–11: landing loss of an unsprung foot mass ``m_f`` stopped instantaneously.

    In a symmetric run the foot lands with ``v_foot = −l̇_CT`` (mirror of take-off), so
    ``ΔE = ½ m_f l̇_CT²`` per stride (10) and its SR contribution is
    ``ΔE/s = m_f l̇_CT²/(2s)`` (11).  ``m_f ∈ [0, 1)``, ``s > 0`` (``ValueError`` when
    concrete).  Returns :class:`FootMassLoss`.
    """
    _check("m_f", m_f, lo=0.0, hi=1.0, hi_incl=False)
    _check("ldot_ct", ldot_ct)
    _check("s", s, lo=0.0, lo_incl=False)
    e = 0.5 * _f64(m_f) * _f64(ldot_ct) ** 2
    return FootMassLoss(energy=e, specific_resistance=e / _f64(s))
