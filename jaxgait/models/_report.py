"""What every model's reports share: failures in words, eigenvalues as pairs, stable ranges,
the standard cycle quantities, and the request / report containers of ``cycle`` and
``locus``."""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..gait import hooks
from ._spec import Quantity


# ------------------------------------------------------------------ containers
@dataclasses.dataclass(frozen=True)
class CycleReport:
    """One steady cycle in words and numbers: ``result`` (JSON-able dict; ``"status"`` in
    words), ``text`` (lines), ``ok`` (a converged cycle), ``figure_data`` (what a
    ``cycle_figure`` hook needs, or ``None``)."""

    result: dict
    text: list
    ok: bool
    figure_data: object = None


@dataclasses.dataclass(frozen=True)
class LocusRequest:
    """A family to trace: ``param`` from ``start`` to ``end``, the other parameters
    ``values``, the ``pinned`` value (``None``: the model's default, or the model pins
    nothing), at most ``steps`` continuation steps, results written into directory ``out``;
    ``interrupted()`` says (and acknowledges) whether a Ctrl-C came during the last call,
    ``requested()`` whether one came (without acknowledging it), ``stop_if_interrupted()``
    raises ``KeyboardInterrupt`` if one did."""

    param: str
    start: float
    end: float
    values: dict
    pinned: float | None
    steps: int
    out: str
    interrupted: Callable[[], bool] = lambda: False
    stop_if_interrupted: Callable[[], None] = lambda: None
    requested: Callable[[], bool] = lambda: False


@dataclasses.dataclass(frozen=True)
class LocusReport:
    """A traced family: ``summary`` (JSON-able dict, or ``None`` where only ``text`` is
    printed, e.g. no cycle to start from), ``text`` (lines), ``code`` (exit code: 0 traced,
    1 no family), ``kept`` (after a Ctrl-C: ``(points, p_low, p_high, where, extra)`` of
    what was kept, else ``None``)."""

    summary: dict | None
    text: list
    code: int = 0
    kept: tuple | None = None


# ------------------------------------------------------------------ words and numbers
def failure_lines(code, hints: list, why: str | None = None) -> list:
    """Lines saying what went wrong (the status in words), why, and what to try."""
    from jaxgait import status_kind, status_message, status_word

    word, message = status_word(code), status_message(code)
    if why is None:
        why = message.split(":", 1)[1].strip() if ":" in message else None
    if status_kind(code) == "flag":
        lines = [f"status: {word} — the solve converged, but the cycle is not physical"]
    elif "cycle" in word:
        lines = [f"status: {word}"]
    else:
        lines = [f"status: {word} — no steady cycle found"]
    if why:
        lines.append(f"why: {why}")
    for i, h in enumerate(hints):
        lines.append(("what to try: " if i == 0 else "         or: ") + h)
    return lines


def complex_pairs(z) -> list:
    """``[[re, im], ...]`` of an array of complex numbers."""
    return [[float(np.real(v)), float(np.imag(v))] for v in np.ravel(z)]


def eigen_lines(modes, eigenvalues) -> list:
    """The eigenvalues, one line each: mode name, z, |z|."""
    lines = ["S-to-S eigenvalues (mode: z, |z|):"]
    for name, (re, im) in zip(modes, eigenvalues):
        lines.append(f"  {name:7s} {re: .5f}{im:+.5f}j   |z| = {math.hypot(re, im):.5f}")
    return lines


def with_values(values: dict) -> str:
    """``", with k=v, ..."`` (empty for no values)."""
    return (f", with {', '.join(f'{k}={v:g}' for k, v in values.items())}" if values else "")


def stable_ranges(p, deciding_abs) -> list:
    """``[(p_a, p_b), ...]`` where ``deciding_abs`` (N,) (the largest |z| of the modes that
    decide stability) is below 1: each interval with ``p_a ≤ p_b``, in increasing order
    (whichever way the branch ran)."""
    stable = np.asarray(deciding_abs) < 1.0
    ranges, start = [], None
    for i, s in enumerate(stable):
        if s and start is None:
            start = i
        if (not s or i == len(stable) - 1) and start is not None:
            end = i if s else i - 1
            a, b = float(p[start]), float(p[end])
            ranges.append((min(a, b), max(a, b)))
            start = None
    return sorted(ranges)


def locus_hints(spec, values: dict, pinned: float | None) -> list:
    """Generic advice after a failed solve: follow the family from the defaults to the
    values asked for."""
    defaults = spec.defaults()
    hints = []
    for name, value in values.items():
        d = defaults.get(name)
        if d is not None and name != spec.solved and math.isfinite(d) and d != value:
            hints.append(f"follow the family from a known cycle: jaxgait locus --model "
                         f"{spec.name} --param {name} --from {d:g} --to {value:g}")
            break
    hints.append(f"parameters nearer the defaults (see jaxgait cycle --model {spec.name} "
                 "--help)")
    return hints


# ------------------------------------------------------------------ quantities
def stride_output(name: str, description: str) -> Quantity:
    """A :class:`Quantity` read from the model's stride outputs: its
    ``family_outputs(stride, params)`` entry ``name``, else the entry or attribute ``name``
    of the stride outputs."""

    def output(model, s, p):
        fam = hooks(model).family_outputs(s.stride, p)
        if name in fam:
            return fam[name]
        return s.stride[name] if isinstance(s.stride, dict) else getattr(s.stride, name)

    return Quantity(name, description, output)


def quantities(spec, model) -> dict:
    """Every quantity objectives, constraints and reports can name for ``spec``'s ``model``
    (name → :class:`Quantity`), in this order: the solved parameter, ``max_abs_z``,
    ``soft_radius``, the model's own (``spec.quantities``), its parameters, the pinned
    coordinate."""
    from jaxgait import design

    out = {}
    if spec.solved is not None:
        out[spec.solved] = Quantity(spec.solved, "the solved parameter",
                                    lambda m, s, p: s.solved)
    out["max_abs_z"] = Quantity("max_abs_z", "the largest |z| of the modes that decide "
                                "stability", lambda m, s, p: design.max_abs_z(s))
    out["soft_radius"] = Quantity("soft_radius", "the smooth upper bound ‖A^32‖_F^(1/32) of "
                                  "max |z|", lambda m, s, p: design.soft_spectral_radius(s))
    out.update(spec.quantities)
    for name in model.param_names:
        out.setdefault(name, Quantity(name, "a parameter", lambda m, s, p, n=name:
                                      m.get_param(p, n)))
    if model.pinned is not None:
        out.setdefault(model.pinned_name, Quantity(
            model.pinned_name, "the pinned coordinate", lambda m, s, p: s.state[m.pinned]))
    return out
