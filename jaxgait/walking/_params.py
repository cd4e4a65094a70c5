"""Parameters of McGeer's walking biped (figure 7 of McGeer 1988), as a pytree.

Units are the paper's: total mass ``m = 1``, leg length ``l = 1``, gravity ``g = 1``, so time is
measured in ``sqrt(l/g)`` and angles in radians.  Each leg has mass ``m_L = (1 - m_H - m_T)/2``.

Geometry (slope frame: ``x`` along the surface in the walking direction, ``y`` along its normal;
gravity is ``(sin γ, -cos γ)``, so ``γ > 0`` is downhill):

- a leg is a rigid link of length 1 ending in a circular foot of radius ``R`` whose centre lies on
  the leg axis, ``R`` above the bottom of the leg; the stance foot rolls without slipping;
- the leg's mass centre is ``c`` from the bottom of the foot along the axis and ``w`` off the
  axis, *forward* when the leg stands upright; a physical leg keeps its offset when it becomes
  the swing leg (so the paper's per-role ``w_F`` of appendix A equals ``-w``);
- ``r_gyr`` is each leg's radius of gyration about its own mass centre;
- ``m_H`` is a point mass at the hip;
- an optional torso of mass ``m_T`` hangs on the hip with its mass centre ``c_T`` along its axis
  and radius of gyration ``r_gyr_T``; its angle ``theta_T`` (from the surface normal, so
  ``theta_T = -γ`` is vertical) is held fixed in the *perfectly stabilised* model (§18) and is
  the set point ``θ_T*`` of the PD law (49) in the *swaying* model (§19), whose closed-loop
  frequency and damping ratio are ``omega_T`` and ``zeta_T`` (eqs 50–51);
- ``T_C`` is a constant torque on the stance leg and ``T_H`` a constant hip torque (eqs 27–28);
- ``delta_l`` is the leg-length change of §12: at support transfer the landing leg is
  ``1 + delta_l`` long and the trailing leg ``1`` (the stance equations ignore it, as in the
  paper).

The slope ``γ`` is *not* a field: in the paper's steady-cycle problem (21) it is solved for,
given the step angle ``α0``.
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

#: (name, lower, upper, lower inclusive, upper inclusive) – checked at construction
_RANGES = {
    "R": (0.0, 1.0, True, False),
    "r_gyr": (0.0, 1.0, True, True),
    "c": (0.0, 1.0, True, True),
    "w": (-0.5, 0.5, False, False),
    "m_H": (0.0, 1.0, True, False),
    "m_T": (0.0, 1.0, True, False),
    "c_T": (0.0, 2.0, True, True),
    "r_gyr_T": (0.0, 2.0, True, True),
    "theta_T": (-1.5, 1.5, False, False),
    "omega_T": (0.0, np.inf, False, False),
    "zeta_T": (0.0, np.inf, True, False),
    "T_C": (-np.inf, np.inf, False, False),
    "T_H": (-np.inf, np.inf, False, False),
    "delta_l": (-0.3, 0.3, False, False),
}


def _concrete(x):
    return not isinstance(x, jax.core.Tracer)


def _check_range(name, value, lo, hi, lo_inc, hi_inc, owner="WalkerParams."):
    """``ValueError`` naming ``owner + name`` and the range unless (concrete) ``value`` is
    finite and inside it; a traced value is not checked."""
    if not _concrete(value):
        return
    v = np.asarray(value, dtype=float)
    ok = np.isfinite(v) if np.isfinite(lo) or np.isfinite(hi) else np.isfinite(v)
    ok = ok & ((v >= lo) if lo_inc else (v > lo)) & ((v <= hi) if hi_inc else (v < hi))
    if not np.all(ok):
        lb = "[" if lo_inc else "("
        rb = "]" if hi_inc else ")"
        raise ValueError(
            f"{owner}{name} must lie in {lb}{lo}, {hi}{rb}, got {value!r}")


class WalkerParams(eqx.Module):
    """Design parameters of the walking biped (figure 7; defaults: a legs-plus-hip-mass machine
    near the paper's examples of §10, ``R = 0.4``, ``m_H = 0.7``).

    All fields are scalars for one walker or arrays with a common leading axis for a batch
    (``jax.vmap`` over the module).  Invalid values raise ``ValueError`` naming the field and
    its allowed range (checked only on concrete values, never on tracers).
    """

    R: float = 0.4
    r_gyr: float = 0.3
    c: float = 0.5
    w: float = 0.0
    m_H: float = 0.7
    T_C: float = 0.0
    T_H: float = 0.0
    delta_l: float = 0.0
    m_T: float = 0.0
    c_T: float = 0.3
    r_gyr_T: float = 0.3
    theta_T: float = 0.0
    omega_T: float = 3.0
    zeta_T: float = 1.0

    def __check_init__(self):
        for name, (lo, hi, lo_inc, hi_inc) in _RANGES.items():
            _check_range(name, getattr(self, name), lo, hi, lo_inc, hi_inc)
        if _concrete(self.m_H) and _concrete(self.m_T):
            if np.any(np.asarray(self.m_H) + np.asarray(self.m_T) >= 1.0):
                raise ValueError(
                    "WalkerParams: m_H + m_T must be < 1 (the legs need some mass), got "
                    f"m_H={self.m_H!r}, m_T={self.m_T!r}")
        if _concrete(self.delta_l) and _concrete(self.R):
            if np.any(1.0 + np.asarray(self.delta_l) <= np.asarray(self.R)):
                raise ValueError("WalkerParams.delta_l must keep the leg longer than the foot "
                                 f"radius (1 + delta_l > R), got delta_l={self.delta_l!r}")

    @property
    def m_leg(self):
        """Mass of one leg, ``(1 - m_H - m_T)/2``."""
        return 0.5 * (1.0 - jnp.asarray(self.m_H) - jnp.asarray(self.m_T))

    def replace(self, **changes) -> "WalkerParams":
        """A copy with some fields changed (validated again); unknown names raise ValueError."""
        unknown = set(changes) - set(PARAMETER_NAMES)
        if unknown:
            raise ValueError(f"unknown walker parameter(s) {sorted(unknown)}; "
                             f"known: {PARAMETER_NAMES}")
        values = {n: getattr(self, n) for n in PARAMETER_NAMES}
        values.update(changes)
        return WalkerParams(**values)


#: the fields of :class:`WalkerParams`, in order
PARAMETER_NAMES = ("R", "r_gyr", "c", "w", "m_H", "T_C", "T_H", "delta_l", "m_T", "c_T",
                   "r_gyr_T", "theta_T", "omega_T", "zeta_T")


def as_float_params(p: WalkerParams) -> WalkerParams:
    """The same parameters with every field a float64 array (for jit/vmap/jacfwd)."""
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.float64), p)
