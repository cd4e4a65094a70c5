"""The reports of a registered model: its hook where the spec has one, else the generic."""
from __future__ import annotations

from . import _generic
from ._report import CycleReport, LocusReport, LocusRequest
from ._spec import ModelSpec


def check_cycle(spec: ModelSpec, values: dict, pinned=None, options: dict | None = None,
                plot: bool = False):
    """Refusals of a cycle request that need no computing (``ValueError``): a figure asked of
    a model that draws none, and the spec's own ``"check_cycle"`` hook."""
    if plot and "cycle_figure" not in spec.hooks:
        raise ValueError(f"--plot: the {spec.title} has no cycle figure")
    hook = spec.hooks.get("check_cycle")
    if hook is not None:
        hook(values, pinned, dict(options or {}), plot)


def cycle_report(spec: ModelSpec, values: dict, pinned=None, options: dict | None = None
                 ) -> CycleReport:
    """The steady cycle of ``spec``'s model at parameter ``values`` (``pinned``: the pinned
    value where the spec has a ``pinned_option``), as a :class:`CycleReport`."""
    hook = spec.hooks.get("cycle")
    if hook is not None:
        return hook(values, pinned, dict(options or {}))
    return _generic.cycle(spec, values, pinned, options)


def cycle_figure(spec: ModelSpec, report: CycleReport):
    """The spec's figure of a converged cycle (a matplotlib figure)."""
    return spec.hooks["cycle_figure"](report)


def locus_parameters(spec: ModelSpec) -> tuple:
    """The names a family can be traced in."""
    return _generic.locus_parameters(spec)


def check_locus(spec: ModelSpec, request: LocusRequest):
    """Refusals of a family request that need no computing (``ValueError``)."""
    hook = spec.hooks.get("check_locus")
    if hook is not None:
        return hook(spec, request)
    return _generic.check_locus(spec, request)


def locus_report(spec: ModelSpec, request: LocusRequest) -> LocusReport:
    """The family ``request`` asks for, traced, saved into ``request.out`` with its figures,
    as a :class:`LocusReport`."""
    hook = spec.hooks.get("locus")
    if hook is not None:
        return hook(request)
    return _generic.locus(spec, request)
