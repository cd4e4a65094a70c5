"""The walker's parameter table: every name ``walking_cycle_report`` and the command line
take (the step angle ``alpha0`` and the :class:`WalkerParams` fields), with symbol, default,
allowed range (as :class:`WalkerParams` checks it) and meaning."""
from __future__ import annotations

from ._params import _RANGES, PARAMETER_NAMES, WalkerParams

#: ``{name: (lower, upper, lower inclusive, upper inclusive)}``: the step angle ``alpha0``
#: and every :class:`WalkerParams` field, as they are checked
PARAMETER_RANGES = {"alpha0": (0.0, 1.0, False, False),
                    **{k: _RANGES[k] for k in PARAMETER_NAMES if k in _RANGES}}

#: ``{name: (symbol, meaning)}`` (McGeer 1988)
PARAMETER_INFO = {
    "alpha0": ("α0", "step angle: the landing leg at −α0 (the slope γ is solved for)"),
    "R": ("R", "foot radius"),
    "r_gyr": ("r_gyr", "leg radius of gyration about its mass centre"),
    "c": ("c", "foot -> leg mass-centre distance along the leg"),
    "w": ("w", "leg mass-centre offset from the axis, forward positive"),
    "m_H": ("m_H", "hip point mass, fraction of total (m_H + m_T < 1)"),
    "T_C": ("T_C", "constant torque on the stance leg (eq 27)"),
    "T_H": ("T_H", "constant hip torque (eq 28)"),
    "delta_l": ("Δl", "leg-length change at support transfer (§12); 1 + Δl > R"),
    "m_T": ("m_T", "torso mass, fraction of total"),
    "c_T": ("c_T", "hip -> torso mass-centre distance"),
    "r_gyr_T": ("r_gyr_T", "torso radius of gyration"),
    "theta_T": ("θ_T", "torso angle from the surface normal (held, or the PD set point)"),
    "omega_T": ("ω_T", "closed-loop torso frequency (swaying torso, eq 50)"),
    "zeta_T": ("ζ_T", "closed-loop torso damping ratio (eq 51)"),
}

#: the default step angle
DEFAULT_ALPHA0 = 0.3


def parameter_table() -> list[tuple[str, float, tuple, str, str]]:
    """``(name, default, (lower, upper, lower inclusive, upper inclusive), symbol, meaning)``
    for ``alpha0`` and every :class:`WalkerParams` field, in
    :func:`walking_parameter_names` order."""
    defaults = WalkerParams()
    rows = []
    for name in ("alpha0",) + tuple(PARAMETER_NAMES):
        default = DEFAULT_ALPHA0 if name == "alpha0" else float(getattr(defaults, name))
        symbol, meaning = PARAMETER_INFO.get(name, (name, ""))
        rows.append((name, default, PARAMETER_RANGES[name], symbol, meaning))
    return rows
