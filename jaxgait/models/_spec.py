"""What a model says about itself: its parameters, the names it pins and solves, the
quantities objectives and reports can name, its controls, and how to build it."""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

from ._drawing import Drawing


def range_string(lower: float, upper: float, lower_inclusive: bool, upper_inclusive: bool) -> str:
    """``"[0, 1)"`` for ``(0, 1, True, False)``."""
    return (f"{'[' if lower_inclusive else '('}{lower:g}, {upper:g}"
            f"{']' if upper_inclusive else ')'}")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter a model takes: its ``name`` (as ``--set NAME=VALUE`` and the params
    pytree spell it), ``symbol`` (the paper's), ``default`` (``None``: none of its own, e.g.
    an alternative to another parameter), the allowed range ``[lower, upper]`` with
    ``lower_inclusive`` / ``upper_inclusive``, and its ``meaning``."""

    name: str
    symbol: str
    default: float | None
    lower: float = -math.inf
    upper: float = math.inf
    lower_inclusive: bool = False
    upper_inclusive: bool = False
    meaning: str = ""

    @property
    def allowed(self) -> str:
        """The allowed range in words, e.g. ``"(0, inf)"``."""
        return range_string(self.lower, self.upper, self.lower_inclusive, self.upper_inclusive)

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the allowed range (NaN never does)."""
        v = float(value)
        above = v >= self.lower if self.lower_inclusive else v > self.lower
        below = v <= self.upper if self.upper_inclusive else v < self.upper
        return bool(above and below)

    def check(self, value: float) -> float:
        """``value`` as a float; ``ValueError`` naming the parameter and its allowed range
        if it lies outside."""
        if not self.contains(value):
            raise ValueError(f"{self.name} must lie in {self.allowed}, got {float(value):g}")
        return float(value)


@dataclasses.dataclass(frozen=True)
class Quantity:
    """A scalar of a steady cycle that objectives, constraints and reports can name:
    ``function(model, solution, params)`` (traceable and differentiable through the cycle;
    ``solution`` a :class:`jaxgait.gait.CycleSolution`)."""

    name: str
    description: str
    function: Callable[[Any, Any, Any], Any]


@dataclasses.dataclass(frozen=True)
class Controls:
    """A model's controls for ``lqr`` / ``transient`` / ``basin``: the ``default`` controls
    (``None``: all of the model's ``control_names``), the ``mode`` a perturbation follows by
    default, a ``note`` for help texts, ``refuse(values)`` (``ValueError`` for parameter
    values the controlled model does not take; or ``None``), ``printed`` (``None``, or a
    zero-argument callable returning ``(gradient, control_gradient, state_names,
    control_names, title)``: matrices printed in the model's paper, for ``lqr --matrices``),
    ``title`` (the controlled model in words) and ``symbols`` (``{state name: symbol}``)."""

    default: tuple[str, ...] | None = None
    mode: str | None = None
    note: str = ""
    refuse: Callable[[dict], None] | None = None
    printed: Callable[[], tuple] | None = None
    title: str = ""
    symbols: Mapping[str, str] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Built:
    """A model ready to solve: the :class:`jaxgait.gait.GaitModel` instance, its params
    pytree and the pinned value (``None`` where the model pins nothing)."""

    model: Any
    params: Any
    pinned: float | None


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """A gait model, described for the command line and the registry.

    - ``name`` (``--model NAME``), ``title`` (e.g. ``"running biped"``), ``citation``;
    - ``parameters``: the :class:`Parameter` records ``--set`` takes;
    - ``make(values) -> (model, params)``: the :class:`~jaxgait.gait.GaitModel` instance and
      its params pytree from a dict of parameter values (the others at their defaults);
      raises ``ValueError`` for values the model refuses;
    - ``pinned``: the :class:`Parameter` of the pinned coordinate, or ``None``;
      ``pinned_option``: the option that sets it (e.g. ``"--theta-ct"``), or ``None`` when it
      is one of ``parameters`` (given by ``--set``);
    - ``solved``: the name of the parameter the cycle solves for, or ``None``;
      ``solved_note``: how it is fixed instead, in words (for refusals);
    - ``quantities``: the model's own :class:`Quantity` records (name → record), beside the
      standard ones (:func:`jaxgait.models.quantities`);
    - ``controls``: :class:`Controls` or ``None`` (no ``lqr`` / ``transient`` / ``basin``);
    - ``locus_parameters``: the names ``locus --param`` takes (``None``: every parameter,
      the pinned coordinate and the solved parameter);
    - ``hints(values, pinned) -> [str]``: what to try after a failed solve (or ``None``);
    - ``symbols``: ``{name: symbol}`` of state entries (and other names) for tables;
    - ``not_variables``: ``{name: why}`` of parameters that cannot be design variables;
    - ``help``: texts for the command line's help and reports (keys ``"cycle_head"``,
      ``"cycle"``, ``"locus"``, ``"survey"``; each optional);
    - ``cycle_flags``: ``{flag: help}`` of ``cycle``'s model-specific switches;
    - ``hooks``: optional replacements of the generic reports (each may be left out):
      ``"check_cycle"(values, pinned, options, plot)`` (``ValueError`` for a request it
      refuses), ``"cycle"(values, pinned, options) -> CycleReport``,
      ``"cycle_figure"(report) -> matplotlib figure`` (without it the model draws no cycle),
      ``"check_locus"(spec, request)``, ``"locus"(request) -> LocusReport``,
      ``"survey_words"(family, survey) -> str`` (a survey's family in words); see
      :func:`jaxgait.models.cycle_report` and :func:`jaxgait.models.locus_report`;
    - ``drawing``: a :class:`jaxgait.models.Drawing` (one stride from a start-of-stride state
      as a :class:`jaxgait.models.StickFigure`), or ``None``: the model is not drawn
      (:func:`jaxgait.plotting.animate` and ``jaxgait animate`` refuse it).
    """

    name: str
    title: str
    citation: str
    parameters: tuple[Parameter, ...]
    make: Callable[[dict], tuple]
    pinned: Parameter | None = None
    pinned_option: str | None = None
    solved: str | None = None
    solved_note: str = ""
    quantities: Mapping[str, Quantity] = dataclasses.field(default_factory=dict)
    controls: Controls | None = None
    locus_parameters: tuple[str, ...] | None = None
    hints: Callable[[dict, float | None], list] | None = None
    symbols: Mapping[str, str] = dataclasses.field(default_factory=dict)
    not_variables: Mapping[str, str] = dataclasses.field(default_factory=dict)
    help: Mapping[str, str] = dataclasses.field(default_factory=dict)
    cycle_flags: Mapping[str, str] = dataclasses.field(default_factory=dict)
    hooks: Mapping[str, Callable] = dataclasses.field(default_factory=dict)
    drawing: Drawing | None = None

    def __post_init__(self):
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"ModelSpec.name must be a word of letters, digits, _ or -, got "
                             f"{self.name!r}")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"ModelSpec {self.name}: parameter names repeat: {names}")
        if self.pinned_option is not None and self.pinned is None:
            raise ValueError(f"ModelSpec {self.name}: pinned_option needs a pinned Parameter")
        if self.drawing is not None and not isinstance(self.drawing, Drawing):
            raise ValueError(f"ModelSpec {self.name}: drawing must be a jaxgait.models.Drawing "
                             f"or None, got {type(self.drawing).__name__}")

    # ------------------------------------------------------------------ parameters
    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def parameter(self, name: str) -> Parameter:
        """The :class:`Parameter` ``name`` (the pinned one too); ``ValueError`` listing the
        known names otherwise."""
        for p in self.parameters + ((self.pinned,) if self.pinned is not None else ()):
            if p.name == name:
                return p
        raise ValueError(f"unknown {self.name} parameter {name!r}; known: "
                         f"{', '.join(self.parameter_names)}")

    def defaults(self) -> dict:
        """``{name: default}`` of the parameters that have one."""
        return {p.name: p.default for p in self.parameters if p.default is not None}

    def check_value(self, name: str, value: float) -> float:
        """One parameter value against the model's own classes and its allowed range;
        ``ValueError`` naming the parameter and its range."""
        p = self.parameter(name)
        if p is self.pinned and self.pinned_option is not None:
            return p.check(value)
        try:
            self.make({name: float(value)})
        except (TypeError, ValueError) as e:
            raise ValueError(f"{' '.join(str(e).split())} (allowed {name} in {p.allowed})") \
                from None
        return p.check(value)

    def pinned_value(self, values: dict, given: float | None = None) -> float | None:
        """The pinned value: ``given`` (from ``pinned_option``) or ``values``' entry, else
        the default; range-checked (``ValueError``)."""
        if self.pinned is None:
            return None
        if self.pinned_option is None:
            v = values.get(self.pinned.name, self.pinned.default)
        else:
            v = self.pinned.default if given is None else given
        return self.pinned.check(v)

    def build(self, values: dict, pinned: float | None = None) -> Built:
        """The model, its params pytree and the pinned value from ``values`` (a dict of
        parameter values; the pinned value from ``pinned`` when the model has a
        ``pinned_option``); ``ValueError`` for names it does not know or values it
        refuses."""
        unknown = [k for k in values if k not in self.parameter_names]
        if unknown:
            raise ValueError(f"unknown {self.name} parameter(s) {unknown}; known: "
                             f"{', '.join(self.parameter_names)}")
        pv = self.pinned_value(values, pinned)
        model, params = self.make(dict(values))
        return Built(model, params, pv)
