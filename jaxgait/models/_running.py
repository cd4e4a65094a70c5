"""The running biped of McGeer 1989 described for the registry: its parameters (Table 1),
θ_CT pinned and γ solved, its quantities, controls, and its own cycle and locus reports."""
from __future__ import annotations

import math

import jax
import numpy as np

from ._drawing import RUNNING_DRAWING
from ._generic import family_report
from ._report import (CycleReport, LocusReport, LocusRequest, complex_pairs, eigen_lines,
                      failure_lines, stride_output, with_values)
from ._spec import Controls, ModelSpec, Parameter

_SYMBOLS = {"R": "R", "r_gyr": "r_gyr", "c": "c", "w": "w", "m_T": "m_T",
            "K_leg": "K_leg", "K_hip": "K_hip", "d_leg": "d_leg", "d_hip": "d_hip",
            "l_theta": "l_θ", "T_T": "T_T", "gamma": "γ", "mu": "μ", "m_f": "m_f",
            "zeta": "ζ", "theta_ct": "θ_CT"}
_STATE_SYMBOLS = ("θ_C", "θ_F", "Ω_C", "Ω_F", "l̇_C", "v_foot")
_OUTPUTS = {"speed": "speed V (McGeer 1989)", "tau0": "stride period τ0",
            "tau_c": "stance time τ_c", "tau_b": "flight time τ_b", "s": "stride length s",
            "impulse": "landing impulse", "friction_work": "work done by friction"}
#: running parameters that are not design variables (they choose the model's equations)
NOT_VARIABLES = {"mu": "mu chooses the contact model (infinite: zero slip; finite: the "
                       "finite-friction model, --set mu=...): not a design variable",
                 "m_f": "m_f belongs to the finite-friction model (--set mu=...): not a "
                        "design variable"}


def _parameters() -> tuple:
    from jaxgait.running import parameter_ranges

    rows = [Parameter(n, _SYMBOLS.get(n, n), float(d), lo, hi, li, hi_i, meaning)
            for n, (d, lo, hi, li, hi_i, meaning) in parameter_ranges().items()]
    rows.append(Parameter("zeta", "ζ", None, 0.0, math.inf, True, False,
                          "stance damping ratio, d_leg = ζ·sqrt(4 K_leg) (instead of d_leg)"))
    return tuple(rows)


def _make(values):
    from jaxgait.running import RunningParams, running_model

    params = RunningParams.create(**values)
    return running_model(params), params


def _params(values):
    from jaxgait.running import RunningParams

    return RunningParams.create(**values)


def running_hints(values: dict, theta_ct: float | None) -> list:
    """What to try after a failed solve of the running biped."""
    theta_ct = 0.45 if theta_ct is None else theta_ct
    defaults = {p.name: p.default for p in _parameters()}
    hints = []
    for name, value in values.items():
        d = defaults.get(name)
        if d is not None and name != "gamma" and math.isfinite(d) and d != value:
            hints.append(f"follow the family from a known cycle: jaxgait locus --param {name} "
                         f"--from {d:g} --to {value:g}" + (f" --theta-ct {theta_ct:g}"
                                                          if theta_ct != 0.45 else ""))
            break
    if theta_ct != 0.45:
        hints.append(f"a take-off angle nearer 0.45 (jaxgait locus --param theta_ct --from 0.45 "
                     f"--to {theta_ct:g})")
    hints.append("parameters nearer the Table 1 defaults (see jaxgait cycle --help)")
    return hints


# ------------------------------------------------------------------ cycle
def check_cycle(values: dict, pinned: float, options: dict, plot: bool):
    """Refusals of ``cycle`` that need no computing (``ValueError``)."""
    if plot and np.isfinite(float(_params(values).mu)):
        raise ValueError("--plot draws the zero-slip stride (stride_trajectory); it is not "
                         "available with a finite mu")


def cycle(values: dict, pinned: float, options: dict) -> CycleReport:
    """The running biped's steady cycle (:func:`jaxgait.running.find_cycle`) in words and
    numbers: take-off state, slope, stride, periods, ω_sc τ0, impulse, energy ledger, slip
    sequence, eigenvalues and modes."""
    from jaxgait import status_kind, status_message, status_word
    from jaxgait.running import (MODE_NAMES, STATE_NAMES, find_cycle, scissor_frequency,
                                 slip_sequence_string)

    params = _params(values)
    theta_ct = 0.45 if pinned is None else pinned
    sol = find_cycle(params, theta_ct=theta_ct, progress=False)
    code = int(sol.status)
    word = status_word(code)
    header = f"Running biped (McGeer 1989), θ_CT = {theta_ct:g}" + with_values(values)
    if word != "converged":
        residual = float(sol.residual)
        result = {"biped": "running", "status": word, "message": status_message(code),
                  "kind": status_kind(code), "theta_ct": float(theta_ct),
                  "iterations": int(sol.iterations), "params": params.as_dict()}
        if math.isfinite(residual):
            result["residual"] = residual
        return CycleReport(result, [header] + failure_lines(code, running_hints(values,
                                                                                  theta_ct)),
                           False, params)
    st = sol.stride
    names = STATE_NAMES + ("v_foot",)
    eig = complex_pairs(sol.modes.eigenvalues)
    modes = [MODE_NAMES[int(k)] for k in np.asarray(sol.modes.labels)]
    deciding = [math.hypot(*z) for n, z in zip(modes, eig) if n != "speed"]
    max_abs_z = max(deciding) if deciding else float("nan")
    result = {
        "biped": "running",
        "status": word,
        "message": status_message(code),
        "theta_ct": float(theta_ct),
        "state": {k: float(v) for k, v in zip(names, np.asarray(sol.state))},
        "gamma": float(sol.gamma),
        "s": float(st.s),
        "tau0": float(st.tau0),
        "tau_c": float(st.tau_c),
        "tau_b": float(st.tau_b),
        "speed": float(st.speed),
        # eq 64 on host copies of the parameters (on device arrays: a program per operation)
        "omega_sc_tau0": float(scissor_frequency(jax.tree.map(np.asarray, params)))
        * float(st.tau0),
        "impulse": float(st.impulse),
        "eigenvalues": eig,
        "modes": modes,
        "stable": bool(max_abs_z < 1.0),
        "max_abs_z": max_abs_z,
        "energy": {k: float(v) for k, v in st.energy.items()},
        "slip_sequence": slip_sequence_string(st.slip_sequence),
        # eq 7: mechanical work per weight and distance; for a gravity-powered cycle that is
        # the gravity work D·sin γ over the distance D, i.e. sin γ (≈ γ for SR ≪ 1)
        "specific_resistance": float(np.sin(float(sol.gamma))),
        "residual": float(sol.residual),
        "iterations": int(sol.iterations),
        "params": params.as_dict(),
    }
    return CycleReport(result, [header] + _cycle_text(result), True, params)


def _cycle_text(r):
    lines = [f"status: {r['status']}", "take-off state:"]
    for k, sym in zip(r["state"], _STATE_SYMBOLS):
        lines.append(f"  {sym:4s} = {r['state'][k]: .6f}")
    if "v_foot" in r["state"]:
        lines.append(f"stance boundary conditions: {r['slip_sequence']} "
                     "(S stick, F/B forward/backward slip)")
    lines.append(f"slope γ = {r['gamma']:.3e}   stride s = {r['s']:.4f}   "
                 f"speed V = {r['speed']:.4f}")
    lines.append(f"τ0 = {r['tau0']:.4f} (flight τ_b = {r['tau_b']:.4f}, stance τ_c = "
                 f"{r['tau_c']:.4f});  ω_sc·τ0 = {r['omega_sc_tau0']:.4f} "
                 f"(= {r['omega_sc_tau0'] / math.pi:.3f} π)")
    lines.append(f"landing impulse = {r['impulse']:.3e}   specific resistance = "
                 f"{r['specific_resistance']:.4g}")
    led = {k: v for k, v in r["energy"].items() if abs(v) > 1e-12 and k != "closure"}
    if led:
        lines.append("energy per stride: " + ", ".join(f"{k} {v:+.4g}" for k, v in led.items())
                     + f"  (closes to {r['energy']['closure']:.1e})")
    lines += eigen_lines(r["modes"], r["eigenvalues"])
    lines.append("stability: " + ("all modes but speed inside the unit circle (stable)"
                                  if r["stable"] else f"unstable (max |z| = {r['max_abs_z']:.4f})"))
    return lines


def cycle_figure(report: CycleReport):
    """Figure 2 of McGeer 1989: the cycle drawn (a matplotlib figure)."""
    from jaxgait._plotting import plot_cycle
    from jaxgait.running import stride_trajectory

    params, result = report.figure_data, report.result
    state = np.array(list(result["state"].values()))
    traj = stride_trajectory(state, params.replace(gamma=result["gamma"]))
    return plot_cycle(traj)


# ------------------------------------------------------------------ locus
def locus(request: LocusRequest) -> LocusReport:
    """The running biped's family (:func:`jaxgait.running.trace_family`; the finite-friction
    stride options when the parameter is ``mu``)."""
    from jaxgait import status_word
    from jaxgait.running import FRICTION_OPTIONS, find_cycle, trace_family

    params = _params(request.values)
    theta_ct = 0.45 if request.pinned is None else request.pinned
    # the starting cycle, solved here so that a failure is reported like `jaxgait cycle`'s
    theta0 = request.start if request.param == "theta_ct" else theta_ct
    start_params = params if request.param == "theta_ct" else params.replace(
        **{request.param: request.start})
    opts = FRICTION_OPTIONS if request.param == "mu" else None
    start = find_cycle(start_params, theta_ct=theta0, progress=False, stride_options=opts)
    request.stop_if_interrupted()
    if status_word(start.status) != "converged":
        where = f"{request.param} = {request.start:g}"
        return LocusReport(None, [
            f"Running biped (McGeer 1989): no cycle to start the family from ({where})"]
            + failure_lines(int(start.status), running_hints(
                {request.param: request.start} if request.param != "theta_ct" else {},
                theta0)), 1)
    try:
        fam = trace_family(request.param, request.start, request.end, params,
                           theta_ct=theta_ct, start=start, max_steps=request.steps,
                           progress=True)
    except ValueError:
        request.stop_if_interrupted()
        raise
    stopped = request.interrupted()  # the family traced so far is kept
    out = fam.save(request.out)
    rep = family_report(SPEC, request, fam, out, stopped,
                        "all modes but speed inside the unit circle")
    rep.summary.pop("model")
    summary = {"biped": "running", **rep.summary}
    return LocusReport(summary, rep.text, rep.code, rep.kept)


def survey_words(f, s) -> str:
    """A running survey's family in words (McGeer 1989 §8: half-scissor, long-jump running,
    vertical bouncing)."""
    o = f.outputs
    what = f.gait_name
    if "omega_sc_tau0_over_pi" in o and f.gait_name == "forward running":
        k = o["omega_sc_tau0_over_pi"]
        if 0.8 < k < 1.3:
            what = "half-scissor running (ω_sc τ0 ≈ π, the normal running cycle)"
        elif k > 1.3:
            what = (f"long-jump running (ω_sc τ0 ≈ {round(k)}π: the legs go through "
                    f"{(round(k) - 1) // 2} full scissor cycle(s) in flight)")
    elif f.gait_name == "hopping in place" and s.solved_name == "gamma":
        what = (f"vertical bouncing on a steep hill (γ = {f.solved:.4f}; hop heights "
                f"l̇_C {f.state_min[4]:.3f} … {f.state_max[4]:.3f} among its starts)")
    return what


#: symbols of the state entries (take-off values, as Table 2) and the solved slope
SYMBOLS = {"theta_c": "θ_C", "theta_f": "θ_F", "omega_c": "Ω_C", "omega_f": "Ω_F",
           "ldot_c": "l̇_C", "v_foot": "v_foot", "gamma": "γ"}


#: symbols of the take-off state in the control reports (McGeer 1989 Table 4)
CONTROL_SYMBOLS = {"theta_c": "θ_CT", "theta_f": "θ_FT", "omega_c": "Ω_CT", "omega_f": "Ω_FT",
                   "ldot_c": "l̇_CT", "v_foot": "v_foot"}


def _printed():
    from jaxgait.control import EQ24_GRADIENT, EQ24_STATE_NAMES, EQ25_CONTROL_GRADIENT

    return (EQ24_GRADIENT, EQ25_CONTROL_GRADIENT, EQ24_STATE_NAMES, ("l_theta", "T_T"),
            "LQR on the printed eqs 24–25 (McGeer 1989 §9: the cycle of figure 2)")


def _spec() -> ModelSpec:
    from jaxgait.running import CONTINUABLE

    return ModelSpec(
        name="running", title="running biped", citation="McGeer 1989",
        parameters=_parameters(), make=_make,
        pinned=Parameter("theta_ct", "θ_CT", 0.45, 0.0, math.pi / 2, False, False,
                         "take-off stance angle θ_CT"),
        pinned_option="--theta-ct", solved="gamma", solved_note="with θ_CT pinned",
        quantities={k: stride_output(k, v) for k, v in _OUTPUTS.items()},
        controls=Controls(default=("l_theta",), mode="totter",
                          note="l_theta, T_T; default l_theta (as McGeer's design)",
                          printed=_printed, symbols=CONTROL_SYMBOLS,
                          title="running biped (McGeer 1989)"),
        locus_parameters=tuple(CONTINUABLE), hints=running_hints,
        help={"cycle_head": "parameters of the running biped (McGeer 1989; defaults: Table "
                            "1), --set NAME=VALUE:",
              "cycle": "gamma is solved for by `cycle` (θ_CT is pinned); --theta-ct sets θ_CT "
                       "in (0, π/2), default 0.45.",
              "locus": f"--param (running): one of {', '.join(CONTINUABLE)}.  The family "
                       "starts from the cycle at --from (solved first) and writes "
                       "branch.npz, family.npz, family.json, root_locus.png and "
                       "cycle_outputs.png into --out.  Parameter ranges: jaxgait cycle "
                       "--help",
              "survey": "running biped (McGeer 1989)"},
        symbols=SYMBOLS,
        hooks={"check_cycle": check_cycle, "cycle": cycle, "cycle_figure": cycle_figure,
               "locus": locus, "survey_words": survey_words},
        not_variables=NOT_VARIABLES, drawing=RUNNING_DRAWING)


SPEC = _spec()
