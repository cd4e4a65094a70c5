"""``jaxgait cycle``: one steady cycle of either biped and its stability, in words or JSON.

Both models give the same report shape: ``status`` (words), ``state``, the solved slope
``gamma``, the period ``tau0``, ``speed``, ``eigenvalues`` with their ``modes``, ``stable``
and ``max_abs_z``; then each model's own quantities.  A failed solve gives its status, why and
what to try, and no eigenvalues.
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from ._common import (UsageError, check_params, check_plot_path, complex_pairs,
                      failure_text, jsonable, parse_sets, print_lines, stop_if_interrupted,
                      save_figure, working)

_RUNNING_SYMBOLS = ("θ_C", "θ_F", "Ω_C", "Ω_F", "l̇_C", "v_foot")


def check(args):
    """Every refusal that needs no computing (exit 2)."""
    if args.model == "running":
        if args.exact:
            raise UsageError("--exact selects the exact nonlinear walker; it applies to "
                             "--model walking only")
    else:
        if args.theta_ct is not None:
            raise UsageError("--theta-ct is the running biped's take-off angle; the walker has "
                             "none (its cycle is set by the step angle: --set alpha0=...)")
        if args.plot:
            raise UsageError("--plot draws the running biped's cycle; there is no walking "
                             "cycle figure")
    sets = parse_sets(args.set, args.model)
    if args.model == "running":
        if "gamma" in sets:
            raise UsageError("--set gamma has no effect on `jaxgait cycle`: the slope is solved "
                             "for with θ_CT pinned; to prescribe the slope, trace "
                             "`jaxgait locus --param gamma`")
        params = check_params("running", sets)
        theta_ct = 0.45 if args.theta_ct is None else args.theta_ct
        if not (0.0 < theta_ct < math.pi / 2):
            raise UsageError(f"--theta-ct must lie in (0, π/2) = (0, {math.pi / 2:.4f}), "
                             f"got {theta_ct:g}")
        if args.plot and np.isfinite(float(params.mu)):
            raise UsageError("--plot draws the zero-slip stride (stride_trajectory); it is not "
                             "available with a finite mu")
        args.theta_ct = theta_ct
    else:
        params, _ = check_params("walking", sets)
        if args.exact and float(params.delta_l) != 0.0:
            raise UsageError("--exact: the exact walker does not model delta_l; leave "
                             "delta_l at 0 or drop --exact")
    if args.plot:
        check_plot_path(args.plot)
    return sets, params


def run(args) -> int:
    sets, params = check(args)
    working(args, "solving the steady cycle")
    if args.model == "running":
        result, code = _running(args, sets, params)
    else:
        result, code = _walking(args, sets)
    stop_if_interrupted(args)
    ok = result["status"] == "converged"
    text = result.pop("_text", [])
    if args.json:
        print(json.dumps(jsonable(result)))
    else:
        print_lines(text)
    if args.plot:
        args.interrupts.kept = "the cycle was printed; the figure was not written"
        if ok:
            _plot_running(args.plot, params, result)
            if not args.json:
                print(f"figure written to {args.plot}")
        else:
            print(f"not plotting: no cycle ({result['status']})", file=sys.stderr)
    return 0 if ok else 1


def _with(sets):
    return (f", with {', '.join(f'{k}={v:g}' for k, v in sets.items())}" if sets else "")


def _eigen_lines(modes, eigenvalues):
    lines = ["S-to-S eigenvalues (mode: z, |z|):"]
    for name, (re, im) in zip(modes, eigenvalues):
        lines.append(f"  {name:7s} {re: .5f}{im:+.5f}j   |z| = {math.hypot(re, im):.5f}")
    return lines


# ------------------------------------------------------------------ running
def _running(args, sets, params):
    from jaxgait import status_kind, status_message, status_word
    from jaxgait.running import (MODE_NAMES, STATE_NAMES, find_cycle, scissor_frequency,
                                 slip_sequence_string)

    try:
        sol = find_cycle(params, theta_ct=args.theta_ct, progress=False)
    except ValueError as e:
        raise UsageError(" ".join(str(e).split())) from None
    code = int(sol.status)
    word = status_word(code)
    header = (f"Running biped (McGeer 1989), θ_CT = {args.theta_ct:g}" + _with(sets))
    if word != "converged":
        residual = float(sol.residual)
        result = {"biped": "running", "status": word, "message": status_message(code),
                  "kind": status_kind(code), "theta_ct": float(args.theta_ct),
                  "iterations": int(sol.iterations), "params": params.as_dict()}
        if math.isfinite(residual):
            result["residual"] = residual
        result["_text"] = [header] + failure_text(code, _running_hints(args.theta_ct, sets))
        return result, code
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
        "theta_ct": float(args.theta_ct),
        "state": {k: float(v) for k, v in zip(names, np.asarray(sol.state))},
        "gamma": float(sol.gamma),
        "s": float(st.s),
        "tau0": float(st.tau0),
        "tau_c": float(st.tau_c),
        "tau_b": float(st.tau_b),
        "speed": float(st.speed),
        "omega_sc_tau0": float(scissor_frequency(params)) * float(st.tau0),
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
    result["_text"] = [header] + _running_text(result)
    return result, code


def _running_text(r):
    lines = [f"status: {r['status']}", "take-off state:"]
    for k, sym in zip(r["state"], _RUNNING_SYMBOLS):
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
    lines += _eigen_lines(r["modes"], r["eigenvalues"])
    lines.append("stability: " + ("all modes but speed inside the unit circle (stable)"
                                  if r["stable"] else f"unstable (max |z| = {r['max_abs_z']:.4f})"))
    return lines


def _running_hints(theta_ct, sets):
    from ._tables import running_params

    defaults = {p.name: p.default for p in running_params()}
    hints = []
    for name, value in sets.items():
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


def _plot_running(path, params, result):
    from jaxgait.plotting import plot_cycle
    from jaxgait.running import stride_trajectory

    state = np.array(list(result["state"].values()))
    traj = stride_trajectory(state, params.replace(gamma=result["gamma"]))
    fig = plot_cycle(traj)

    save_figure(fig, path, dpi=120)


# ------------------------------------------------------------------ walking
def _walking(args, sets):
    import jaxgait.walking as walking
    from jaxgait import status_kind, status_message

    try:
        rep = walking.walking_cycle_report(sets, exact=args.exact)
    except ValueError as e:
        raise UsageError(" ".join(str(e).split())) from None
    word = rep["status"]
    code = _code_of(word)
    model = rep.get("model", "exact" if args.exact else "linearised")
    stance = "exact nonlinear walker" if args.exact else "linearised stance"
    header = (f"Walking biped (McGeer 1988), {stance}, α0 = {rep['alpha0']:g}"
              + _with({k: v for k, v in sets.items() if k != "alpha0"}))
    if word != "converged":
        result = {"biped": "walking", "status": word, "model": model,
                  "message": status_message(code) if code is not None else word,
                  "kind": status_kind(code) if code is not None else "fatal",
                  "alpha0": rep["alpha0"], "params": rep["params"]}
        lines = (failure_text(code, _walking_hints(sets), _walking_why(code))
                 if code is not None else [f"status: {word} — no steady cycle found"])
        result["_text"] = [header] + lines
        return result, code
    eig, modes = _walking_modes(walking, rep, args.exact)
    # a walker on a given slope has no neutral mode: every |z| decides stability (the exact
    # walker's "speed" mode included, which the gait layer's max_magnitude leaves out)
    max_abs_z = max(math.hypot(*z) for z in eig)
    params = walking.WalkerParams(**rep["params"])
    start = np.asarray(walking.start_angles(params, rep["alpha0"]))
    R = float(params.R)
    # hip advance over a step: the stance leg rolls its foot from −α0 to the next step's
    # trailing-leg angle (α0 when Δl = 0)
    a, b = -float(start[0]), float(start[1])
    s = R * (a + b) + (1.0 - R) * (math.sin(a) + math.sin(b))
    result = {"biped": "walking", "status": word, "message": status_message(code),
              "model": model, "alpha0": rep["alpha0"],
              "state": {"alpha": rep["alpha0"], "omega_c": rep["omega"][0],
                        "omega_f": rep["omega"][1]},
              "gamma": rep["gamma"], "tau0": rep["tau0"], "s": s,
              "speed": s / rep["tau0"], "omega": rep["omega"], "omega_F": rep["omega_F"],
              "eigenvalues": eig, "modes": modes, "stable": bool(max_abs_z < 1.0),
              "max_abs_z": max_abs_z, "params": rep["params"]}
    extra = {k: v for k, v in rep.items() if k not in result}
    result.update(extra)  # anything else the library reports
    result["_text"] = [header] + _walking_text(result)
    return result, code


def _walking_modes(walking, rep, exact):
    """Eigenvalues and their mode names: the report's own names if it gives them; else the
    exact walker's documented order (speed mode first, then swing modes); else z1, z2, … by
    decreasing |z|."""
    eig = rep["eigenvalues"]
    if rep.get("modes") and len(rep["modes"]) == len(eig):
        return eig, list(rep["modes"])
    if exact and hasattr(walking, "EXACT_MODE_NAMES"):
        return eig, ["speed"] + ["swing"] * (len(eig) - 1)
    eig = sorted(eig, key=lambda z: -math.hypot(*z))
    return eig, [f"z{k + 1}" for k in range(len(eig))]


def _code_of(word):
    from jaxgait import all_statuses

    for info in all_statuses():
        if info.message.split(":")[0] == word:
            return int(info.member)
    return None


def _walking_text(r):
    lines = [f"status: {r['status']}", "start-of-step state:"]
    for k, sym in zip(r["state"], ("α0", "Ω_C", "Ω_F")):
        lines.append(f"  {sym:4s} = {r['state'][k]: .6f}")
    lines.append(f"slope γ = {r['gamma']:.3e}   step s = {r['s']:.4f}   "
                 f"speed V = {r['speed']:.4f}")
    line = f"τ0 = {r['tau0']:.4f}"
    if r.get("omega_F") is not None:
        wt = r["omega_F"] * r["tau0"]
        line += f";  ω_F·τ0 = {wt:.4f} (= {wt / math.pi:.3f} π)"
    lines.append(line)
    lines += _eigen_lines(r["modes"], r["eigenvalues"])
    lines.append("stability: " + ("all modes inside the unit circle (stable)" if r["stable"]
                                  else f"unstable (max |z| = {r['max_abs_z']:.4f})"))
    return lines


def _walking_why(code):
    from jaxgait import Status

    if code == int(Status.NO_CYCLE):
        return ("the steady-cycle equations (eq 21) have no root with π < ω_F·τ0 < 3π/2 "
                "(the synthetic-wheel-like cycle) for these parameters and step angle")
    return None


def _walking_hints(sets):
    from ._tables import walking_params

    defaults = {p.name: p.default for p in walking_params()}
    hints = [f"another step angle: --set alpha0=... (now {sets.get('alpha0', 0.3):g}; the "
             "cycle exists only for some)"]
    for name, value in sets.items():
        d = defaults.get(name)
        if name != "alpha0" and d is not None and d != value:
            hints.append(f"follow the family from a known cycle: jaxgait locus --model walking "
                         f"--param {name} --from {d:g} --to {value:g}")
            break
    hints.append("parameters nearer the defaults (see jaxgait cycle --model walking --help)")
    return hints
