"""``jaxgait lqr``, ``jaxgait transient`` and ``jaxgait basin``: active stabilisation,
perturbed transients and basins (McGeer 1989 §9–§10) over :mod:`jaxgait.control`, in words
or JSON.

``lqr`` solves the cycle, linearises it (∇S, ∇_c S: eqs 22–23) and designs the discrete LQR
(eq 26) — or takes the printed eqs 24–25 (``--matrices eq24``) — and prints the gain, the
Riccati residual and the closed-loop modes (Table 4: magnitude and phase of the eigenvalues
and of the eigenvector components).  ``transient`` runs N strides of the nonlinear map from a
perturbation along a mode, open or closed loop, beside the linear prediction (figures 15–16),
and says how it ended (statuses in words).  ``basin`` maps survival over a 2-D grid of
perturbations in the plane of a mode.
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from ._common import (UsageError, add_pinned_options, check_finite, check_plot_path,
                      complex_pairs, jsonable, model_and_params, no_solved_set, one_line,
                      parse_sets, pinned_given, print_lines, save_figure, spec_of,
                      stop_if_interrupted, working)


def _controlled(name: str):
    """The registered model ``name``, which must declare controls (a usage error
    otherwise)."""
    spec = spec_of(name)
    if spec.controls is None:
        raise UsageError(f"--model {name}: the {spec.title} declares no controls (models "
                         f"with controls: {', '.join(_with_controls())})")
    return spec


def _with_controls() -> tuple:
    from jaxgait.models import get_model, model_names

    return tuple(n for n in model_names() if get_model(n).controls is not None)


def _default_modes() -> str:
    from jaxgait.models import get_model

    return ", ".join(f"{get_model(n).controls.mode} ({n})" for n in _with_controls())


def _symbols(args) -> dict:
    return dict(spec_of(args.model).controls.symbols)


def add_parsers(sub, fmt):
    """Register the ``lqr``, ``transient`` and ``basin`` subcommands on ``sub``."""
    common = dict(formatter_class=fmt, allow_abbrev=False)
    lq = sub.add_parser("lqr", help="discrete LQR on the stride-to-stride equations (eq 23)",
                        description="Design the discrete LQR on the stride-to-stride equations "
                        "of a steady cycle (McGeer 1989 eqs 22–26, Table 4): the gain, the "
                        "Riccati residual and the closed-loop modes.", **common)
    _cycle_options(lq)
    lq.add_argument("--matrices", choices=("cycle", "eq24"), default="cycle",
                    help="cycle: the model's own exact ∇S and ∇_c S at its cycle (default); "
                         "eq24: the printed eqs 24–25 (figure 2's biped, not the default one)")
    lq.add_argument("--q", type=float, default=1.0,
                    help="state weight: Q = q·I (default 1, as §9)")
    lq.add_argument("--r", type=float, default=1.0,
                    help="control weight: R = r·I (default 1, as §9)")
    lq.add_argument("--json", action="store_true", help="print one JSON object")
    tr = sub.add_parser("transient", help="strides of the nonlinear map from a perturbed "
                        "take-off state, open or closed loop (figures 15–16)",
                        description="Run N strides of the nonlinear stride map from a "
                        "perturbation along a stride-to-stride mode, open loop or closed loop "
                        "(the LQR law of `jaxgait lqr`, the state measured at take-off only), "
                        "beside the linearised prediction (McGeer 1989 §10, figures 15–16).",
                        **common)
    _cycle_options(tr)
    tr.add_argument("--loop", choices=("open", "closed"), default="closed",
                    help="open: controls held at the cycle; closed (default): Δc = −K Δx")
    tr.add_argument("--mode", default=None,
                    help="the perturbation's direction: an open-loop mode name of the model "
                         "(its mode_names), or closed:I for closed-loop mode I (0 = largest "
                         "|z|, as figure 16).  Default: the model's own (" + _default_modes()
                         + ")")
    tr.add_argument("--amplitude", type=float, default=0.02,
                    help="amplitude of the perturbation along the unit eigenvector (default "
                         "0.02)")
    tr.add_argument("--phase", type=float, default=0.0,
                    help="phase φ of a complex mode: Δx0 = A·Re(e^{iφ} v) (default 0)")
    tr.add_argument("--strides", type=int, default=30, help="strides N (default 30)")
    tr.add_argument("--stop-on-flags", action="store_true",
                    help="also end the transient on a flagged stride (e.g. a runner's swing foot "
                         "below the ground at take-off, negative landing impulse)")
    tr.add_argument("--q", type=float, default=1.0, help="LQR state weight (default 1)")
    tr.add_argument("--r", type=float, default=1.0, help="LQR control weight (default 1)")
    tr.add_argument("--json", action="store_true", help="print one JSON object")
    tr.add_argument("--plot", metavar="FILE",
                    help="draw the transient (figures 15–16 style: deviations per stride, "
                         "linear prediction dashed)")


    bs = sub.add_parser("basin", help="a 2-D basin slice: survival of N strides over a grid "
                        "of perturbations in the plane of a mode (§10)",
                        description="Map which perturbations of a steady cycle survive N "
                        "strides of the nonlinear stride map (open or closed loop) over a "
                        "G × G grid in the plane of a mode: the unit vectors along Re v and "
                        "Im v of a complex mode, or along v and the next mode's v for a real "
                        "one.  Each point's outcome is its first failure status (in words) "
                        "and the strides it survived.", **common)
    _cycle_options(bs)
    bs.add_argument("--loop", choices=("open", "closed"), default="closed",
                    help="open, or closed (default: the LQR law of `jaxgait lqr`)")
    bs.add_argument("--mode", default=None,
                    help="the mode whose plane is sliced (default: the model's own: "
                         + _default_modes() + ")")
    bs.add_argument("--span", type=float, default=0.5,
                    help="amplitudes from −SPAN to SPAN on both axes (default 0.5)")
    bs.add_argument("--grid", type=int, default=32, help="G points per axis (default 32)")
    bs.add_argument("--strides", type=int, default=20, help="strides N (default 20)")
    bs.add_argument("--stop-on-flags", action="store_true",
                    help="also count a flagged stride as a failure")
    bs.add_argument("--q", type=float, default=1.0, help="LQR state weight (default 1)")
    bs.add_argument("--r", type=float, default=1.0, help="LQR control weight (default 1)")
    bs.add_argument("--json", action="store_true", help="print one JSON object")
    bs.add_argument("--plot", metavar="FILE", help="draw the slice (outcome, strides survived)")


def _cycle_options(ap):
    from jaxgait.models import DEFAULT_MODEL, get_model

    names = _with_controls()
    ap.add_argument("--model", choices=names,
                    default=DEFAULT_MODEL if DEFAULT_MODEL in names else names[0],
                    help="which model (those that declare controls; default: "
                         f"{DEFAULT_MODEL if DEFAULT_MODEL in names else names[0]}; its "
                         "gait-layer model is controlled)")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="change a parameter (repeatable; see jaxgait cycle --model NAME "
                         "--help)")
    add_pinned_options(ap)
    ap.add_argument("--controls", default=None,
                    help="comma-separated controls (" + "; ".join(
                        f"{n}: {get_model(n).controls.note}" for n in names) + ")")


def _weights(args):
    for opt, v in (("--q", args.q), ("--r", args.r)):
        check_finite(opt, v)
    if args.q < 0:
        raise UsageError(f"--q must be ≥ 0, got {args.q:g}")
    if args.r <= 0:
        raise UsageError(f"--r must be > 0, got {args.r:g}")


def _controls(args, names):
    if args.controls is None:
        default = _controlled(args.model).controls.default
        return tuple(names) if default is None else tuple(default)
    out = tuple(c.strip() for c in args.controls.split(",") if c.strip())
    bad = [c for c in out if c not in names]
    if bad or not out or len(set(out)) != len(out):
        raise UsageError(f"--controls must be distinct names among {', '.join(names)}, got "
                         f"{args.controls!r}")
    return out


def _model(args):
    """(model, params, pinned value) from --model/--set/--theta-ct (exit 2 on bad input)."""
    spec = _controlled(args.model)
    sets = parse_sets(args.set, spec)
    no_solved_set(spec, sets, args.command)
    if spec.controls.refuse is not None:
        try:
            spec.controls.refuse(sets)
        except ValueError as e:
            raise UsageError(one_line(e)) from None
    return (*model_and_params(args, sets), sets)


class _NoDesign(Exception):
    """No LQR design at the cycle computed (not stabilisable, the solver failed): a result
    (exit 1), not a usage error — it comes after the work."""


def _check_mode(args, model):
    """``--mode`` against the model's mode names (or ``closed:I`` against its state size),
    before any computing; **returns** ``(mode or None, closed-loop index or None)``."""
    mode = args.mode
    if mode is None:
        return None, None
    if mode.startswith("closed:"):
        try:
            i = int(mode.split(":", 1)[1])
        except ValueError:
            raise UsageError(f"--mode closed:I needs an integer I, got {mode!r}") from None
        if args.loop != "closed":
            raise UsageError("--mode closed:I is a closed-loop mode; it needs --loop closed")
        if not 0 <= i < model.state_size:
            raise UsageError(f"--mode closed:I: I must lie in [0, {model.state_size}) (the "
                             f"{model.state_size} closed-loop modes, 0 = largest |z|), got {i}")
        return None, i
    if mode not in model.mode_names:
        closed = ", or closed:I" if args.command == "transient" else ""
        raise UsageError(f"--mode must be one of {', '.join(model.mode_names)}{closed}, got "
                         f"{mode!r}")
    return mode, None


def _no_such_mode(args, message) -> int:
    """The cycle computed has no mode of the name asked for (e.g. a slip mode without
    friction): a result, exit 1."""
    if args.json:
        print(json.dumps({"status": "no such mode", "message": message}))
    else:
        print_lines([f"status: no such mode — {message}"])
    return 1


def _linearise(args):
    """Solve the cycle and linearise it; ``(lin, None)`` or ``(None, failure result)``."""
    from jaxgait import gait, status_message, status_word
    from jaxgait import cycle_inputs, model_params
    from jaxgait.control import linearise

    model, params, pinned, sets = _model(args)
    controls = _controls(args, model.control_names)
    try:  # what find_cycle refuses, before the "compiling …" line
        cycle_inputs(model, model_params(model, params), pinned)
    except (TypeError, ValueError) as e:
        raise UsageError(" ".join(str(e).split())) from None
    working(args, "solving the steady cycle and its control derivatives")
    try:
        sol = gait.find_cycle(model, params, pinned, progress=False)
    except ValueError as e:
        raise UsageError(" ".join(str(e).split())) from None
    stop_if_interrupted(args)
    code = int(sol.status)
    if code != 0:
        return None, {"status": status_word(code), "message": status_message(code)}, controls
    return linearise(model, sol, params), None, controls


def _lqr_result(args, system, controls, state_names, control_names=None):
    """The LQR design; a refusal of the printed matrices is a usage error (nothing computed
    yet), one at a computed cycle :class:`_NoDesign` (exit 1)."""
    from jaxgait.control import lqr

    try:
        return lqr(system, Q=args.q, R=args.r, controls=controls, state_names=state_names,
                   control_names=None if not isinstance(system, tuple) else control_names)
    except ValueError as e:
        msg = " ".join(str(e).split())
        if isinstance(system, tuple):
            raise UsageError(msg) from None
        raise _NoDesign(msg) from None


def _eigen_rows(res):
    """Table 4 as data: one entry per eigenvalue (pairs once, ± phase)."""
    rows, i, z = [], 0, res.eigenvalues
    n = len(z)
    while i < n:
        pair = i + 1 < n and abs(z[i].imag) > 1e-12 and abs(z[i + 1] - np.conj(z[i])) < 1e-9
        v = res.eigenvectors[:, i]
        rows.append({"modes": [i + 1, i + 2] if pair else [i + 1],
                     "magnitude": float(abs(z[i])), "phase": float(abs(np.angle(z[i]))),
                     "vector": {name: {"magnitude": float(abs(c)),
                                       "phase": float(np.angle(c))}
                                for name, c in zip(res.state_names, v)}})
        i += 2 if pair else 1
    return rows


def _lqr_text(r, symbols):
    lines = [r["title"]]
    lines.append(f"controls: {', '.join(r['controls'])};  weights Q = {r['q']:g}·I, "
                 f"R = {r['r']:g}·I")
    lines.append("gain (eq 26: Δc = −K Δx):")
    for name, row in r["gain"].items():
        lines.append(f"  Δ{name} = −[" + ", ".join(f"{v: .4f}" for v in row.values())
                     + "] · Δ(" + ", ".join(symbols.get(k, k) for k in row) + ")")
    lines.append(f"Riccati residual: max|AᵀPA − P − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q| = "
                 f"{r['riccati_residual']:.2e} (relative to max|P| {r['relative_residual']:.1e})")
    lines.append("open-loop eigenvalues |z|: " + ", ".join(
        f"{math.hypot(*z):.4f}" for z in r["open_eigenvalues"]))
    lines.append("closed-loop stride-to-stride modes (Table 4 style; eigenvectors of unit "
                 f"norm, {symbols.get(r['reference'], r['reference'])} real):")
    names = list(r["modes"][0]["vector"])
    head = "  mode      " + "".join(f"{'  '.join(map(str, m['modes'])):>16s}" for m in r["modes"])
    lines.append(head)
    def _ph(m):
        return ("±" if len(m["modes"]) == 2 else " ") + format(m["phase"], ".3f")

    lines.append("  eigenvalue" + "".join(f"{m['magnitude']:>9.4f} {_ph(m):>6s}"
                                          for m in r["modes"]))
    for name in names:
        lines.append(f"  {symbols.get(name, name):10s}" + "".join(
            f"{m['vector'][name]['magnitude']:>9.4f} {m['vector'][name]['phase']:>+6.2f}"
            for m in r["modes"]))
    lines.append("  (columns: magnitude, phase [rad]; a complex pair once, ± phase)")
    if r["unit_open"]:
        lines.append("neutral speed eigenvalue 1 of ∇S: " + (
            "kept by the closed loop" if r["unit_closed"] else
            "moved inside the unit circle by the closed loop (the speed is regulated too)"))
    lines.append("closed loop: " + ("stable (all |z| < 1)" if r["stable"] else
                                    f"unstable (max |z| = {r['max_abs_z']:.4f})"))
    return lines


def _lqr_dict(res, title, args):
    return {"title": title, "controls": list(res.control_names), "q": args.q, "r": args.r,
            "gain": {c: dict(zip(res.state_names, map(float, row)))
                     for c, row in zip(res.control_names, res.gain)},
            "riccati_residual": res.riccati_residual,
            "relative_residual": res.relative_residual,
            "eigenvalues": complex_pairs(res.eigenvalues),
            "open_eigenvalues": complex_pairs(res.open_eigenvalues),
            "modes": _eigen_rows(res), "reference": res.state_names[res.reference],
            "unit_open": res.unit_open, "unit_closed": res.unit_closed,
            "stable": res.stable, "max_abs_z": res.max_magnitude}


def run_lqr(args) -> int:
    _weights(args)
    spec = _controlled(args.model)
    if args.matrices == "eq24":
        if spec.controls.printed is None:
            raise UsageError(f"--matrices eq24 uses the printed eqs 24–25 (matrices printed in "
                             f"a model's paper); the {spec.title} has none (models with them: "
                             + ", ".join(
                                 n for n in _with_controls()
                                 if spec_of(n).controls.printed is not None) + ")")
        if args.set or pinned_given(args, spec) is not None:
            raise UsageError("--matrices eq24 uses the printed matrices as they are: --set and "
                             f"{spec.pinned_option or 'the pinned option'} do not apply")
        gradient, control_gradient, state_names, control_names, title = \
            spec.controls.printed()
        controls = _controls(args, control_names)
        res = _lqr_result(args, (gradient, control_gradient), controls, state_names,
                          control_names)
    else:
        lin, failure, controls = _linearise(args)
        if failure is not None:
            out = {"status": failure["status"], "message": failure["message"]}
            if args.json:
                print(json.dumps(out))
            else:
                print_lines([f"status: {failure['status']} — no steady cycle, no design",
                             f"why: {failure['message']}"])
            return 1
        res = _lqr_result(args, lin, controls, None)
        biped = spec.controls.title or f"{spec.title} ({spec.citation})"
        title = f"LQR on the exact ∇S, ∇_c S of the {biped} cycle"
    r = _lqr_dict(res, title, args)
    if args.json:
        print(json.dumps(jsonable(r)))
    else:
        print_lines(_lqr_text(r, _symbols(args)))
    return 0


# ------------------------------------------------------------------ transient
def _word(code) -> str:
    from jaxgait import status_word

    return "ok" if int(code) == 0 else status_word(code)


def run_transient(args) -> int:
    status_word = _word
    from jaxgait import codes_of_kind
    from jaxgait.control import mode_direction, transient

    _weights(args)
    check_finite("--amplitude", args.amplitude)
    check_finite("--phase", args.phase)
    if args.strides < 1 or args.strides > 10000:
        raise UsageError(f"--strides must lie in [1, 10000], got {args.strides}")
    if args.plot:
        check_plot_path(args.plot)
    mode, closed_mode = _check_mode(args, _model(args)[0])
    lin, failure, controls = _linearise(args)
    if failure is not None:
        print_lines([f"status: {failure['status']} — no steady cycle, no transient",
                     f"why: {failure['message']}"])
        return 1
    if mode is None:
        mode = _controlled(args.model).controls.mode
    res = _lqr_result(args, lin, controls, None) if args.loop == "closed" else None
    try:
        if closed_mode is not None:
            direction, z = mode_direction(res, closed_mode, args.phase)
        else:
            direction, z = mode_direction(lin, mode, args.phase)
    except ValueError as e:  # the cycle has no such mode: known only now
        return _no_such_mode(args, " ".join(str(e).split()))
    stop_on = codes_of_kind("flag") if args.stop_on_flags else ()
    tr = transient(lin, args.amplitude * direction, strides=args.strides,
                   gain=res if res is not None else None,
                   controls=None if res is not None else controls, stop_on=stop_on)
    stop_if_interrupted(args)
    dev = np.max(np.abs(tr.deviations), axis=-1)
    lin_dev = np.max(np.abs(tr.linear), axis=-1)
    per_stride = []
    for k in range(tr.strides):
        row = {"stride": k + 1, "status": status_word(int(tr.stride_status[k])),
               "deviation": float(dev[k + 1]), "linear": float(lin_dev[k + 1])}
        if tr.closed_loop:
            row["control"] = {c: float(tr.controls[k, j]) for j, c in
                              enumerate(tr.control_names)}
        if "impulse" in tr.outputs:
            row["impulse"] = float(tr.outputs["impulse"][k])
        per_stride.append(row)
    ok = int(tr.status) == 0
    result = {"loop": args.loop, "mode": mode if closed_mode is None else f"closed:{closed_mode}",
              "eigenvalue": [z.real, z.imag], "amplitude": args.amplitude,
              "phase": args.phase, "strides": tr.strides,
              "perturbation": dict(zip(tr.state_names, map(float, tr.perturbation))),
              "status": status_word(int(tr.status)),
              "failed_at_stride": None if ok else int(tr.failed_at) + 1,
              "final_deviation": float(dev[-1]) if ok else None,
              "linear_error": float(tr.linear_error) if ok else None,
              "gain": None if res is None else res.gain.tolist(),
              "per_stride": per_stride}
    if args.json:
        print(json.dumps(jsonable(result)))
    else:
        print_lines(_transient_text(result, tr, _symbols(args)))
    if args.plot:
        from jaxgait.control import plot_transient

        args.interrupts.kept = "the transient was printed; the figure was not written"
        fig = plot_transient(tr)
        save_figure(fig, args.plot, dpi=120)
        if not args.json:
            print(f"figure written to {args.plot}")
    return 0


def _transient_text(r, tr, symbols):
    z = complex(*r["eigenvalue"])
    lines = [f"Transient, {r['loop']} loop: {r['strides']} strides from a perturbation of "
             f"amplitude {r['amplitude']:g} along the {r['mode']} mode (z = {z.real:.4f}"
             f"{z.imag:+.4f}j, |z| = {abs(z):.4f}), phase {r['phase']:g}"]
    lines.append("  Δx0 = (" + ", ".join(f"{symbols.get(k, k)} {v:+.4g}"
                                        for k, v in r["perturbation"].items()) + ")")
    head = "  stride  max|Δx| nonlinear   linear   status"
    if tr.closed_loop:
        head += "   " + "  ".join(f"Δ{c}" for c in tr.control_names)
    lines.append(head)
    for row in r["per_stride"]:
        s = (f"  {row['stride']:6d}  {row['deviation']:16.3e} {row['linear']:9.3e}   "
             f"{row['status']}")
        if "control" in row:
            s += "   " + "  ".join(f"{v:+.3e}" for v in row["control"].values())
        lines.append(s)
    if r["status"] == "ok":
        start = max(abs(v) for v in r["perturbation"].values())
        lines.append(f"outcome: no failure in {r['strides']} strides; final max|Δx| = "
                     f"{r['final_deviation']:.3e} (start {start:.3e}); "
                     f"max departure from the linear prediction {r['linear_error']:.3e}")
    else:
        lines.append(f"outcome: {r['status']} on stride {r['failed_at_stride']} "
                     "(the transient stops there)")
    return lines


def _check_basin(args) -> None:
    _weights(args)
    check_finite("--span", args.span)
    if not args.span > 0:
        raise UsageError(f"--span must be > 0, got {args.span:g}")
    if not (2 <= args.grid <= 512):
        raise UsageError(f"--grid must lie in [2, 512], got {args.grid}")
    if args.strides < 1 or args.strides > 10000:
        raise UsageError(f"--strides must lie in [1, 10000], got {args.strides}")
    if args.plot:
        check_plot_path(args.plot)
    if args.mode is not None and args.mode.startswith("closed:"):
        raise UsageError(f"--mode {args.mode}: basin slices the plane of an open-loop mode; "
                         "give its name")
    _check_mode(args, _model(args)[0])


def _basin_plane(lin, mode):
    """Unit vectors ``d`` (2, n) spanning the plane of ``mode``'s largest eigenvalue (its real
    and imaginary parts, or it and another eigenvector) and the axes' names; ``None`` if the
    cycle has no such mode."""
    labels = np.asarray(lin.modes.labels)
    z = np.asarray(lin.modes.eigenvalues)
    v = np.asarray(lin.modes.eigenvectors)
    idx = np.flatnonzero(labels == lin.model.mode_names.index(mode))
    if idx.size == 0:
        return None
    i = int(idx[np.argmax(np.abs(z[idx]))])
    if abs(z[i].imag) > 1e-12:
        d1, d2 = np.real(v[:, i]), np.imag(v[:, i])
        axes = (f"Re v_{mode}", f"Im v_{mode}")
    else:
        others = [j for j in range(len(z)) if j != i]
        j = int(idx[idx != i][0]) if np.any(idx != i) else others[0]
        d1, d2 = np.real(v[:, i]), np.real(v[:, j])
        axes = (f"v_{mode} (z = {z[i].real:.3f})", f"v (z = {z[j].real:.3f})")
    return np.stack([d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)]), axes


def _basin_result(args, bs, mode, axes, grid) -> dict:
    from jaxgait import Status

    done = bs.status != Status.INTERRUPTED
    counts = {("survived" if c == 0 else _word(c)): int(np.sum(bs.status == c))
              for c in np.unique(bs.status)}
    return {"loop": args.loop, "mode": mode, "axes": list(axes), "span": args.span,
            "grid": args.grid, "strides": args.strides, "trajectories": int(bs.status.size),
            "computed": int(done.sum()), "survival_fraction": bs.survival_fraction,
            "statuses": counts, "amplitudes": grid.tolist(),
            "status": [[_word(c) if c else "survived" for c in row] for row in bs.status],
            "survived": bs.survived.tolist()}


def _print_basin(args, bs, axes, grid, counts) -> None:
    print(f"Basin slice, {args.loop} loop: {args.grid}×{args.grid} perturbations "
          f"a₁·({axes[0]}) + a₂·({axes[1]}), unit vectors, |a| ≤ {args.span:g}, "
          f"{args.strides} strides")
    print(f"survived: {100 * bs.survival_fraction:.1f} %;  outcomes: "
          + ", ".join(f"{k} {n}" for k, n in counts.items()))
    mid = args.grid // 2
    row = bs.survived[mid]
    print(f"strides survived along a₁ at a₂ = {grid[mid]:+.3g}: "
          + " ".join(str(int(k)) for k in row))


def run_basin(args) -> int:
    from jaxgait import codes_of_kind
    from jaxgait.control import basin_slice, plot_basin

    _check_basin(args)
    lin, failure, controls = _linearise(args)
    if failure is not None:
        print_lines([f"status: {failure['status']} — no steady cycle, no basin",
                     f"why: {failure['message']}"])
        return 1
    mode = args.mode or _controlled(args.model).controls.mode
    plane = _basin_plane(lin, mode)
    if plane is None:  # known only now
        return _no_such_mode(args, f"the cycle has no {mode} mode")
    d, axes = plane
    res = _lqr_result(args, lin, controls, None) if args.loop == "closed" else None
    grid = np.linspace(-args.span, args.span, args.grid)
    stop_on = codes_of_kind("flag") if args.stop_on_flags else ()
    working(args, f"{args.grid ** 2} transients of {args.strides} strides")
    bs = basin_slice(lin, d, grid, grid, strides=args.strides, gain=res,
                     controls=None if res is not None else controls, stop_on=stop_on,
                     progress=not args.json and sys.stderr.isatty())
    result = _basin_result(args, bs, mode, axes, grid)
    if args.interrupts is not None and args.interrupts.requested:
        args.interrupts.acknowledge()
        args.interrupts.kept = (f"{result['computed']} of {result['trajectories']} "
                                "trajectories were computed; nothing was written")
        raise KeyboardInterrupt
    if args.json:
        print(json.dumps(jsonable(result)))
    else:
        _print_basin(args, bs, axes, grid, result["statuses"])
    if args.plot:
        fig = plot_basin(bs, labels=(f"a₁ ({axes[0]})", f"a₂ ({axes[1]})"))
        save_figure(fig, args.plot, dpi=110)
        if not args.json:
            print(f"figure written to {args.plot}")
    return 0


def run(args) -> int:
    try:
        if args.command == "lqr":
            return run_lqr(args)
        if args.command == "basin":
            return run_basin(args)
        return run_transient(args)
    except _NoDesign as e:
        if args.json:
            print(json.dumps({"status": "no design", "message": str(e)}))
        else:
            print_lines([f"status: no design — {e}"])
        return 1
