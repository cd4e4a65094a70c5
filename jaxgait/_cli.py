"""The ``jaxgait`` command line: a thin layer over the public API.

    jaxgait cycle [--model running|walking] [--set NAME=VALUE ...] [--theta-ct 0.45]
                  [--json] [--plot FILE]
    jaxgait locus --param NAME --from A --to B [--set ...] [--steps N] [--out DIR]

Status codes are printed as words.  Bad ``--set`` names or values exit with code 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np


class _UsageError(Exception):
    pass


def _parse_sets(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise _UsageError(f"--set expects NAME=VALUE, got {item!r}")
        name, value = item.split("=", 1)
        name = name.strip()
        try:
            v = float(value)
        except ValueError:
            raise _UsageError(f"--set {name}: value {value!r} is not a number") from None
        out[name] = v
    return out


def _complex_pairs(z):
    return [[float(np.real(v)), float(np.imag(v))] for v in np.ravel(z)]


def _running_cycle(args):
    from . import status_message, status_word
    from .running import (MODE_NAMES, STATE_NAMES, RunningParams, find_cycle,
                          scissor_frequency)

    sets = _parse_sets(args.set)
    try:
        params = RunningParams.create(**sets)
    except ValueError as e:
        raise _UsageError(str(e)) from None
    try:
        sol = find_cycle(params, theta_ct=args.theta_ct, progress=False)
    except ValueError as e:
        raise _UsageError(str(e)) from None
    st = sol.stride
    w_sc = float(scissor_frequency(params))
    word = status_word(sol.status)
    from .running import slip_sequence_string

    names = STATE_NAMES + ("v_foot",)
    result = {
        "status": word,
        "state": {k: float(v) for k, v in zip(names, np.asarray(sol.state))},
        "gamma": float(sol.gamma),
        "s": float(st.s),
        "tau0": float(st.tau0),
        "tau_c": float(st.tau_c),
        "tau_b": float(st.tau_b),
        "speed": float(st.speed),
        "omega_sc_tau0": w_sc * float(st.tau0),
        "impulse": float(st.impulse),
        "eigenvalues": _complex_pairs(sol.modes.eigenvalues),
        "modes": [MODE_NAMES[int(k)] for k in np.asarray(sol.modes.labels)],
        "energy": {k: float(v) for k, v in st.energy.items()},
        "slip_sequence": slip_sequence_string(st.slip_sequence),
        # eq 7: mechanical work per weight and distance; for a gravity-powered cycle that is
        # the gravity work D·sin γ over the distance D, i.e. sin γ (≈ γ for SR ≪ 1)
        "specific_resistance": float(np.sin(float(sol.gamma))),
        "residual": float(sol.residual),
        "iterations": int(sol.iterations),
        "params": params.as_dict(),
    }
    if args.json:
        print(json.dumps(_jsonable(result)))
    else:
        print(f"Running biped (McGeer 1989), θ_CT = {args.theta_ct:g}"
              + (f", with {', '.join(f'{k}={v:g}' for k, v in sets.items())}" if sets else ""))
        print(f"status: {status_message(sol.status)}")
        print("take-off state:")
        for k, sym in zip(names, ("θ_C", "θ_F", "Ω_C", "Ω_F", "l̇_C", "v_foot")):
            if k in result["state"]:
                print(f"  {sym:4s} = {result['state'][k]: .6f}")
        if "v_foot" in result["state"]:
            print(f"stance boundary conditions: {result['slip_sequence']} "
                  "(S stick, F/B forward/backward slip)")
        print(f"slope γ = {result['gamma']:.3e}   stride s = {result['s']:.4f}   "
              f"speed V = {result['speed']:.4f}")
        print(f"τ0 = {result['tau0']:.4f} (flight τ_b = {result['tau_b']:.4f}, stance τ_c = "
              f"{result['tau_c']:.4f});  ω_sc·τ0 = {result['omega_sc_tau0']:.4f} "
              f"(= {result['omega_sc_tau0'] / math.pi:.3f} π)")
        print(f"landing impulse = {result['impulse']:.3e}   specific resistance = "
              f"{result['specific_resistance']:.4g}")
        led = {k: v for k, v in result["energy"].items() if abs(v) > 1e-12 and k != "closure"}
        if led:
            print("energy per stride: " + ", ".join(f"{k} {v:+.4g}" for k, v in led.items())
                  + f"  (closes to {result['energy']['closure']:.1e})")
        print("S-to-S eigenvalues (mode: z, |z|):")
        for name, (re, im) in zip(result["modes"], result["eigenvalues"]):
            print(f"  {name:7s} {re: .5f}{im:+.5f}j   |z| = {math.hypot(re, im):.5f}")
        stable = max(math.hypot(*z) for n, z in zip(result["modes"], result["eigenvalues"])
                     if n != "speed")
        print("stability: " + ("all modes but speed inside the unit circle (stable)"
                               if stable < 1 else f"unstable (max |z| = {stable:.4f})"))
    if args.plot:
        from .plotting import plot_cycle
        from .running import stride_trajectory

        if word != "converged":
            print(f"not plotting: no cycle ({word})", file=sys.stderr)
        else:
            traj = stride_trajectory(np.asarray(sol.state), params.replace(gamma=sol.gamma))
            fig = plot_cycle(traj)
            fig.savefig(args.plot, dpi=120)
            if not args.json:
                print(f"figure written to {args.plot}")
    return 0 if word == "converged" else 1


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)  # "inf" / "nan": JSON has no infinities
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    return obj


def _walking_cycle(args):
    try:
        from .walking import walking_cycle_report
    except ImportError:  # pragma: no cover
        raise _UsageError("the walking model is not available in this build") from None
    sets = _parse_sets(args.set)
    try:
        result = walking_cycle_report(sets, exact=args.exact)
    except ValueError as e:
        raise _UsageError(str(e)) from None
    if args.json:
        print(json.dumps(_jsonable(result)))
    else:
        print(f"Walking biped (McGeer 1988){' — exact nonlinear walker' if args.exact else ''}")
        for k, v in result.items():
            if k != "params":
                print(f"  {k}: {v}")
    return 0 if result.get("status") == "converged" else 1


def _locus(args):
    from ._locus_cli import run_locus

    sets = _parse_sets(args.set)
    try:
        return run_locus(args, sets)
    except ValueError as e:
        raise _UsageError(str(e)) from None


def build_parser():
    ap = argparse.ArgumentParser(prog="jaxgait", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("cycle", help="find the steady cycle of a biped and its stability")
    c.add_argument("--model", choices=("running", "walking"), default="running")
    c.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="change a parameter (repeatable), e.g. --set K_hip=0.3")
    c.add_argument("--theta-ct", type=float, default=0.45, help="take-off stance angle θ_CT")
    c.add_argument("--exact", action="store_true", help="walking: exact nonlinear walker")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--plot", metavar="FILE", help="draw the cycle (figure 2 style)")
    lo = sub.add_parser("locus", help="trace a cycle family and its root locus in a parameter")
    lo.add_argument("--model", choices=("running", "walking"), default="running")
    lo.add_argument("--param", required=True, help="parameter to vary (e.g. K_hip, theta_ct)")
    lo.add_argument("--from", dest="p_from", type=float, required=True)
    lo.add_argument("--to", dest="p_to", type=float, required=True)
    lo.add_argument("--set", action="append", metavar="NAME=VALUE")
    lo.add_argument("--theta-ct", type=float, default=0.45)
    lo.add_argument("--steps", type=int, default=200, help="maximum continuation steps")
    lo.add_argument("--out", default="locus_out", help="output directory")
    lo.add_argument("--json", action="store_true", help="print a JSON summary")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        if args.command == "cycle":
            rc = _walking_cycle(args) if args.model == "walking" else _running_cycle(args)
        else:
            rc = _locus(args)
    except _UsageError as e:
        print(f"jaxgait: error: {e}", file=sys.stderr)
        return 2
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
