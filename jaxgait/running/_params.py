"""Parameters of the running biped of McGeer 1989 (figure 1, Table 1), as a pytree.

Dimensionless units throughout (§2): total mass ``m``, relaxed leg length ``l_0`` and gravity
``g`` are 1, so time is in units of √(l_0/g).
"""
from __future__ import annotations

import math
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np

#: parameter name -> (default, lower bound, upper bound, lower inclusive, upper inclusive, meaning)
_SPEC: dict[str, tuple[float, float, float, bool, bool, str]] = {
    "R": (0.0, 0.0, 1.0, True, False, "foot radius (fig. 1)"),
    "r_gyr": (1 / 3, 0.0, math.inf, True, False, "leg radius of gyration about its mass centre"),
    "c": (0.7, 0.0, 1.0, True, True, "foot -> leg mass-centre distance along the leg (fig. 1)"),
    "w": (0.0, -1.0, 1.0, False, False, "leg axis -> mass-centre offset, forward positive"),
    "m_T": (0.8, 0.0, 1.0, True, False, "hip (torso) point mass, fraction of total"),
    "K_leg": (20.0, 0.0, math.inf, False, False, "leg spring stiffness"),
    "K_hip": (0.2, 0.0, math.inf, True, False, "hip torsional spring stiffness"),
    "d_leg": (0.0, 0.0, math.inf, True, False, "leg (stance) damping coefficient (31)"),
    "d_hip": (0.0, 0.0, math.inf, True, False, "hip damping coefficient (57)"),
    "l_theta": (0.0, -1.0, 1.0, False, False, "stance thrust coefficient: l_zf = 1 + l_theta θ_C (16)"),
    "T_T": (0.0, -math.inf, math.inf, False, False, "stance/torso torque on the stance leg (§8.1)"),
    "gamma": (0.0, -math.pi / 2, math.pi / 2, False, False, "slope, positive downhill (fig. 1)"),
    "mu": (math.inf, 0.0, math.inf, False, True, "friction coefficient (inf = no slip)"),
    "m_f": (0.0, 0.0, 1.0, True, False, "unsprung foot mass (eqs 10-11)"),
}

PARAM_NAMES: tuple[str, ...] = tuple(_SPEC)


class RunningParams(eqx.Module):
    """Physical parameters of the running biped, with the paper's symbols.

    Every field is a JAX array: a scalar for one biped, or shape ``(B,)`` for a batch of ``B``
    bipeds (the same type with a leading axis, ready for ``vmap``).  Defaults are the Table 1
    biped: ``R=0, r_gyr=1/3, c=0.7, w=0, K_leg=20, K_hip=0.2, m_T=0.8`` and the rest 0
    (``mu = inf``: the zero-slip model).

    Conventions (McGeer 1989 figure 1 and appendix A, with the errata of the seeds README):
    angles from the surface normal; the hip spring acts on the scissor angle measured from
    legs-parallel, ``T_hip = K_hip (θ_F − θ_C − π) + d_hip (Ω_F − Ω_C)`` (57); ``gamma`` positive
    downhill; all leg mass is above the leg springs; ``w`` belongs to each *physical* leg, so the
    swing leg's offset enters eq 60 with the opposite sign to the printed one.

    Use :meth:`create` (validated) rather than the raw constructor.
    """

    R: Any
    r_gyr: Any
    c: Any
    w: Any
    m_T: Any
    K_leg: Any
    K_hip: Any
    d_leg: Any
    d_hip: Any
    l_theta: Any
    T_T: Any
    gamma: Any
    mu: Any
    m_f: Any

    @classmethod
    def create(cls, **kwargs) -> "RunningParams":
        """Build validated parameters; unspecified ones take their Table 1 defaults.

        Also accepts ``zeta`` (stance damping ratio, ``d_leg = zeta sqrt(4 K_leg)``, §6).
        Arrays of equal leading length make a batch; scalars broadcast against it.
        Raises ``ValueError`` naming the parameter and its allowed range.
        """
        kwargs = dict(kwargs)
        zeta = kwargs.pop("zeta", None)
        unknown = set(kwargs) - set(_SPEC)
        if unknown:
            raise ValueError(
                f"unknown running-biped parameter(s) {sorted(unknown)}; "
                f"allowed: {', '.join(PARAM_NAMES)} (and zeta)")
        values = {k: _as_float_array(k, kwargs.get(k, spec[0])) for k, spec in _SPEC.items()}
        if zeta is not None:
            if "d_leg" in kwargs:
                raise ValueError("give either zeta or d_leg, not both")
            zeta = _as_float_array("zeta", zeta)
            _check_range("zeta", zeta, 0.0, math.inf, True, False)
            values["d_leg"] = zeta * np.sqrt(4.0 * values["K_leg"])
        shapes = {v.shape for v in values.values() if v.ndim > 0}
        if any(len(s) != 1 for s in shapes) or len(shapes) > 1:
            raise ValueError(f"parameters must be scalars or 1-D arrays of one common length; "
                             f"got shapes {sorted(shapes)}")
        p = cls(**{k: jnp.asarray(v) for k, v in values.items()})
        validate(p)
        if shapes:
            (shape,) = shapes
            p = cls(**{k: jnp.broadcast_to(getattr(p, k), shape) for k in PARAM_NAMES})
        return p

    def replace(self, **kwargs) -> "RunningParams":
        """Copy with some fields changed (validated when the values are concrete)."""
        unknown = set(kwargs) - set(_SPEC)
        if unknown:
            raise ValueError(f"unknown running-biped parameter(s) {sorted(unknown)}; "
                             f"allowed: {', '.join(PARAM_NAMES)}")
        p = eqx.tree_at(lambda q: [getattr(q, k) for k in kwargs], self,
                        [jnp.asarray(v, dtype=jnp.float64) for v in kwargs.values()])
        return validate(p)

    @property
    def m_leg(self):
        """Mass of one leg, ``(1 − m_T)/2``."""
        return 0.5 * (1.0 - self.m_T)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.K_leg)

    def as_dict(self) -> dict[str, Any]:
        """Plain ``{name: float or list}`` (JSON-ready; ``inf`` stays a float)."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in PARAM_NAMES}

    def __getitem__(self, idx) -> "RunningParams":
        """Element(s) of a batch."""
        return RunningParams(**{k: jnp.asarray(getattr(self, k))[idx] for k in PARAM_NAMES})


def _as_float_array(name, v):
    """``v`` as a float64 array, or ``ValueError`` naming the parameter (``None``, a string,
    an empty array: caught here, not as "NaN" or an ``IndexError`` later)."""
    if v is None:
        raise ValueError(f"{name} must be a number or a 1-D array of numbers, got None "
                         f"(leave it out for its default)")
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or a 1-D array of numbers, got "
                         f"{v!r:.60}") from None
    if a.size == 0:
        raise ValueError(f"{name} must not be empty (got shape {a.shape}); give a number or "
                         f"a non-empty 1-D array")
    return a


def _check_range(name, v, lo, hi, lo_incl, hi_incl):
    v = np.asarray(v, dtype=np.float64)
    if np.any(np.isnan(v)):
        raise ValueError(f"{name} must not be NaN")
    ok_lo = (v >= lo) if lo_incl else (v > lo)
    ok_hi = (v <= hi) if hi_incl else (v < hi)
    if not (np.all(ok_lo) and np.all(ok_hi)):
        bad = v[~(ok_lo & ok_hi)] if v.ndim else v
        lb = "[" if lo_incl else "("
        rb = "]" if hi_incl else ")"
        raise ValueError(f"{name} must lie in {lb}{lo:g}, {hi:g}{rb}; got {np.ravel(bad)[:5].tolist()}")


def validate(params: RunningParams) -> RunningParams:
    """Check every field against its allowed range (concrete values only; a no-op on tracers).

    Raises ``ValueError`` naming the parameter and the allowed range.
    """
    import jax

    for name, (_, lo, hi, lo_incl, hi_incl, _) in _SPEC.items():
        v = getattr(params, name)
        if isinstance(v, jax.core.Tracer):
            return params
        _check_range(name, v, lo, hi, lo_incl, hi_incl)
    return params


def default_params() -> RunningParams:
    """The Table 1 biped of McGeer 1989."""
    return RunningParams.create()


def parameter_ranges() -> dict[str, tuple[float, float, float, bool, bool, str]]:
    """``{name: (default, lower, upper, lower inclusive, upper inclusive, meaning)}`` of every
    field that :func:`validate` checks (the table behind :func:`parameter_table`)."""
    return dict(_SPEC)


def parameter_table() -> list[tuple[str, float, str, str]]:
    """``(name, default, allowed range, meaning)`` for documentation and the CLI."""
    rows = []
    for k, (d, lo, hi, li, hi_i, meaning) in _SPEC.items():
        rows.append((k, d, f"{'[' if li else '('}{lo:g}, {hi:g}{']' if hi_i else ')'}", meaning))
    return rows
