"""The reports of any registered model — the steady cycle and a family traced in one
parameter — on the gait layer alone (:func:`jaxgait.gait.find_cycle`,
:func:`jaxgait.gait.trace_family`); a spec's hooks replace them where a model has more to
say."""
from __future__ import annotations

import itertools
import math
import os

import numpy as np

from ._report import (CycleReport, LocusReport, LocusRequest, complex_pairs, eigen_lines,
                      failure_lines, locus_hints, stable_ranges, with_values)


def hints(spec, values, pinned) -> list:
    """The spec's own advice after a failed solve, else the generic one."""
    return (spec.hints or (lambda v, p: locus_hints(spec, v, p)))(values, pinned)


def _header(spec, built, values):
    at = (f", {spec.pinned.symbol} = {built.pinned:g}"
          if spec.pinned is not None and spec.pinned_option is not None else "")
    return f"{spec.title[:1].upper()}{spec.title[1:]} ({spec.citation}){at}" + with_values(values)


def _params_dict(model, params):
    return {n: float(np.asarray(model.get_param(params, n))) for n in model.param_names}


def cycle(spec, values: dict, pinned: float | None = None, options: dict | None = None
          ) -> CycleReport:
    """The steady cycle of ``spec``'s model at ``values`` (and ``pinned``): status, state,
    the solved parameter, eigenvalues and their modes, stability, and every quantity of the
    spec's own (``spec.quantities``) and its parameters."""
    from jaxgait import status_kind, status_message, status_word
    from jaxgait.gait import find_cycle

    built = spec.build(values, pinned)
    model = built.model
    sol = find_cycle(model, built.params, built.pinned, progress=False)
    code = int(np.asarray(sol.status))
    word = status_word(code)
    header = _header(spec, built, values)
    result = {"model": spec.name, "status": word, "message": status_message(code)}
    if built.pinned is not None:
        result[spec.pinned.name] = float(built.pinned)
    if status_kind(code) not in ("ok",):
        result.update(kind=status_kind(code), iterations=int(sol.iterations),
                      params=_params_dict(model, built.params))
        residual = float(sol.residual)
        if math.isfinite(residual):
            result["residual"] = residual
        return CycleReport(result, [header] + failure_lines(code, hints(spec, values, pinned)),
                           False)
    eig = complex_pairs(sol.modes.eigenvalues)
    labels = np.asarray(sol.modes.labels)
    modes = [model.mode_names[int(k)] for k in labels]
    neutral = np.asarray(sol.modes.neutral)
    deciding = [math.hypot(*z) for z, n in zip(eig, neutral) if not n]
    max_abs_z = max(deciding) if deciding else float("nan")
    result["state"] = {k: float(v) for k, v in zip(model.state_names, np.asarray(sol.state))}
    if spec.solved is not None:
        result[spec.solved] = float(sol.solved)
    result.update(eigenvalues=eig, modes=modes, stable=bool(max_abs_z < 1.0),
                  max_abs_z=max_abs_z)
    for name, q in spec.quantities.items():
        result[name] = float(np.asarray(q.function(model, sol, built.params)))
    result.update(residual=float(sol.residual), iterations=int(sol.iterations),
                  params=_params_dict(model, built.params))
    return CycleReport(result, [header] + cycle_text(spec, result), True)


def cycle_text(spec, r) -> list:
    lines = [f"status: {r['status']}", "cycle state:"]
    for k, v in r["state"].items():
        lines.append(f"  {k} = {v: .6f}")
    if spec.solved is not None:
        lines.append(f"{spec.solved} = {r[spec.solved]:.6g}")
    for name, q in spec.quantities.items():
        lines.append(f"{name} = {r[name]:.6g}   ({q.description})")
    lines += eigen_lines(r["modes"], r["eigenvalues"])
    lines.append("stability: " + ("all modes that count inside the unit circle (stable)"
                                  if r["stable"] else f"unstable (max |z| = {r['max_abs_z']:.4f})"))
    return lines


def locus_parameters(spec) -> tuple:
    """The names ``locus --param`` takes for ``spec``."""
    if spec.locus_parameters is not None:
        return tuple(spec.locus_parameters)
    names = list(spec.parameter_names)
    if spec.pinned is not None and spec.pinned.name not in names:
        names.append(spec.pinned.name)
    if spec.solved is not None and spec.solved not in names:
        names.append(spec.solved)
    return tuple(names)


def check_locus(spec, request: LocusRequest):
    """Every refusal of a family request that needs no computing (``ValueError``)."""
    allowed = locus_parameters(spec)
    if request.param not in allowed:
        raise ValueError(f"--param {request.param}: not a {spec.name} locus parameter; one of "
                         f"{', '.join(allowed)}")
    for opt, v in (("--from", request.start), ("--to", request.end)):
        if request.param == spec.solved and request.param not in spec.parameter_names:
            continue
        try:
            if spec.pinned is not None and request.param == spec.pinned.name:
                spec.pinned.check(v)
            else:
                spec.check_value(request.param, v)
                spec.build({**request.values, request.param: v}, request.pinned)
        except ValueError as e:
            raise ValueError(f"{opt}: {' '.join(str(e).split())}") from None


def special_points(branch, param) -> list:
    """The branch's special points in its order; those of one step at the same parameter
    (to 1e-8: e.g. a Neimark–Sacker crossing that is the stability boundary, located
    separately, their order otherwise a matter of rounding) by kind, so the text is
    deterministic."""
    runs = itertools.groupby(getattr(branch, "special_points", ()),
                             key=lambda sp: (sp.index, round(float(sp.p), 8)))
    return [{"kind": sp.kind, param: float(sp.p)}
            for _, run in runs for sp in sorted(run, key=lambda sp: sp.kind)]


def save_figures(out, p, eigenvalues, labels, outputs, param, mode_names=None):
    """``root_locus.png`` and ``cycle_outputs.png`` of a family into directory ``out``."""
    import matplotlib.pyplot as plt

    from jaxgait._plotting import plot_cycle_outputs, plot_root_locus

    f1 = plot_root_locus(p, eigenvalues, labels, param_name=param, mode_names=mode_names)
    f1.savefig(os.path.join(out, "root_locus.png"), dpi=120)
    f2 = plot_cycle_outputs(p, outputs, param_name=param)
    f2.savefig(os.path.join(out, "cycle_outputs.png"), dpi=120)
    plt.close(f1)
    plt.close(f2)


def summary_text(title, param, summary, ranges, margin, out, points_line, extra=()) -> list:
    """The lines of a family's summary: its points, special points, where it is stable and
    what was written."""
    lines = [points_line] + list(extra)
    for sp in summary["special_points"]:
        lines.append(f"  {sp['kind'].replace('_', ' ')} at {param} = {sp[param]:.5g}")
    if ranges:
        lines.append(f"passive {title} is stable ({summary['_verdict']}) for "
                     + ", ".join(f"{a:.4g} ≤ {param} ≤ {b:.4g}" for a, b in ranges))
    else:
        lines.append(f"no stable cycles in this range (smallest max|z| = {np.min(margin):.4f})")
    lines.append(f"wrote {', '.join(summary['files'])} to {out}/")
    return lines


def family_report(spec, request, fam, out, stopped, verdict) -> LocusReport:
    """The report of a traced :class:`jaxgait.gait.GaitFamily` ``fam`` (saved into ``out``
    with its two figures)."""
    outputs = dict(fam.outputs)
    if spec.solved is not None:
        outputs[spec.solved] = fam.solved
    if not outputs:  # a model without family outputs: its state along the family
        names = spec.build({}).model.state_names
        outputs = {n: np.asarray(fam.states)[:, j] for j, n in enumerate(names)}
    save_figures(out, fam.p, fam.eigenvalues, fam.labels, outputs, request.param,
                 mode_names=tuple(fam.mode_names))
    margin = np.where(np.asarray(fam.neutral), 0.0, np.abs(fam.eigenvalues)).max(axis=1)
    ranges = stable_ranges(fam.p, margin)
    summary = {"model": spec.name, "param": request.param, "from": float(fam.p[0]),
               "to": float(fam.p[-1]), "points": int(len(fam.p)), "end": fam.end,
               "special_points": special_points(fam.branch, request.param),
               "stable_ranges": ranges, "files": sorted(os.listdir(out)),
               "_verdict": verdict}
    text = summary_text(
        spec.title, request.param, summary, ranges, margin, out,
        f"Root locus of the {spec.title} versus {request.param}: {len(fam.p)} cycles from "
        f"{request.param} = {fam.p[0]:.4g} to {fam.p[-1]:.4g}", [f"the family ends: {fam.end}"])
    if stopped:
        summary["interrupted"] = True
    kept = ((len(fam.p), float(np.min(fam.p)), float(np.max(fam.p)), out, "")
            if stopped else None)
    return LocusReport(summary, text, 0, kept)


def locus(spec, request: LocusRequest) -> LocusReport:
    """The family of ``spec``'s cycles in ``request.param`` through the gait layer: the
    starting cycle solved first (a failure reported like ``cycle``'s, exit 1), then
    :func:`jaxgait.gait.trace_family`, saved with its figures."""
    from jaxgait import status_word
    from jaxgait.gait import find_cycle, trace_family

    is_pinned = spec.pinned is not None and request.param == spec.pinned.name
    start_values = dict(request.values)
    if not is_pinned and request.param in spec.parameter_names:
        start_values[request.param] = request.start
    built = spec.build(start_values, request.start if is_pinned else request.pinned)
    start = find_cycle(built.model, built.params, built.pinned, progress=False)
    request.stop_if_interrupted()
    if status_word(start.status) != "converged":
        where = f"{request.param} = {request.start:g}"
        return LocusReport(None, [f"{_header(spec, built, {})}: no cycle to start the family "
                                  f"from ({where})"] + failure_lines(
            int(start.status), hints(spec, start_values, built.pinned)), 1)
    base = spec.build(request.values, request.pinned)
    fam = trace_family(base.model, request.param, request.start, request.end, base.params,
                       pinned_value=base.pinned, start=start, max_steps=request.steps,
                       progress=True)
    stopped = request.interrupted()
    out = fam.save(request.out)
    return family_report(spec, request, fam, out, stopped,
                         "all modes that count inside the unit circle")
