"""Parameter tables of the two models for ``--help`` and for ``--set`` checks (public API only)."""
from __future__ import annotations

import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class Param:
    name: str
    symbol: str
    default: float | None  # None: no default of its own (e.g. zeta, an alternative to d_leg)
    allowed: str  # e.g. "[0, 1)"
    meaning: str


_RUNNING_SYMBOLS = {"R": "R", "r_gyr": "r_gyr", "c": "c", "w": "w", "m_T": "m_T",
                    "K_leg": "K_leg", "K_hip": "K_hip", "d_leg": "d_leg", "d_hip": "d_hip",
                    "l_theta": "l_θ", "T_T": "T_T", "gamma": "γ", "mu": "μ", "m_f": "m_f",
                    "zeta": "ζ", "theta_ct": "θ_CT"}

#: the walker's allowed ranges, as ``WalkerParams`` checks them (``jaxgait.walking`` has no
#: public parameter table; tests/cli checks this mirror against ``WalkerParams`` itself)
WALKER_RANGES = {
    "R": (0.0, 1.0, True, False), "r_gyr": (0.0, 1.0, True, True),
    "c": (0.0, 1.0, True, True), "w": (-0.5, 0.5, False, False),
    "m_H": (0.0, 1.0, True, False), "T_C": (-math.inf, math.inf, False, False),
    "T_H": (-math.inf, math.inf, False, False), "delta_l": (-0.3, 0.3, False, False),
    "m_T": (0.0, 1.0, True, False), "c_T": (0.0, 2.0, True, True),
    "r_gyr_T": (0.0, 2.0, True, True), "theta_T": (-1.5, 1.5, False, False),
    "omega_T": (0.0, math.inf, False, False), "zeta_T": (0.0, math.inf, True, False),
    "alpha0": (0.0, 1.0, False, False),
}
_WALKER_INFO = {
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


def range_string(lo, hi, lo_inc, hi_inc) -> str:
    return f"{'[' if lo_inc else '('}{lo:g}, {hi:g}{']' if hi_inc else ')'}"


def running_params() -> list[Param]:
    """Every name ``--set`` takes for the running biped (Table 1 defaults)."""
    from jaxgait.running import parameter_table

    rows = [Param(n, _RUNNING_SYMBOLS.get(n, n), float(d), rng, meaning)
            for n, d, rng, meaning in parameter_table()]
    rows.append(Param("zeta", "ζ", None, "[0, inf)",
                      "stance damping ratio, d_leg = ζ·sqrt(4 K_leg) (instead of d_leg)"))
    return rows


def walking_params() -> list[Param]:
    """Every name ``--set`` takes for the walking biped (``alpha0`` and the ``WalkerParams``)."""
    import jaxgait.walking as walking

    table = getattr(walking, "parameter_table", None)
    if table is not None:  # a public table, if the library grows one
        rows = [Param(r[0], _WALKER_INFO.get(r[0], (r[0],))[0], float(r[1]), r[2], r[3])
                for r in table()]
        if "alpha0" not in {r.name for r in rows}:
            rows.insert(0, Param("alpha0", "α0", 0.3, range_string(*WALKER_RANGES["alpha0"]),
                                 _WALKER_INFO["alpha0"][1]))
        return rows
    defaults = walking.WalkerParams()
    rows = []
    for n in walking.walking_parameter_names():
        sym, meaning = _WALKER_INFO.get(n, (n, ""))
        default = 0.3 if n == "alpha0" else float(getattr(defaults, n))
        rng = range_string(*WALKER_RANGES[n]) if n in WALKER_RANGES else "see WalkerParams"
        rows.append(Param(n, sym, default, rng, meaning))
    return rows


def params_for(model: str) -> list[Param]:
    return running_params() if model == "running" else walking_params()


def format_table(rows: list[Param]) -> str:
    w_name = max(len(r.name) for r in rows)
    w_sym = max(len(r.symbol) for r in rows + [Param("", "symbol", None, "", "")])
    w_rng = max(len(r.allowed) for r in rows)
    lines = [f"  {'name':{w_name}s}  {'symbol':{w_sym}s}  {'default':>8s}  "
             f"{'allowed':{w_rng}s}  meaning"]
    for r in rows:
        d = "—" if r.default is None else f"{r.default:g}"
        lines.append(f"  {r.name:{w_name}s}  {r.symbol:{w_sym}s}  {d:>8s}  "
                     f"{r.allowed:{w_rng}s}  {r.meaning}")
    return "\n".join(lines)
