"""The interface a periodic-gait model implements for the gait layer.

A model is a small, immutable :class:`equinox.Module` whose fields are its *numerical options*
(static: two models compare equal when their options do, so compiled functions are shared).
It tells the layer

- the names of its take-off (or apex, or start-of-step) state, :attr:`GaitModel.state_names`;
- which state coordinate is **pinned** while a cycle is solved (``None``: none) — for McGeer's
  runner θ_CT, which sets the energy level and the speed (1989 §4); for his walker α0;
- which **parameter is solved** as an unknown alongside the free state entries (``None``:
  none) — the slope γ for both of McGeer's models (1989 eq 5; 1988 eq 41);
- the stride map ``(x, params) → (x⁺, outputs, status)`` (:meth:`GaitModel.stride`);
- a default initial guess and the labelling of its stride-to-stride modes.

The cycle equations are ``S(x; p) − x = 0`` over the *unknowns* ``z = (x[free], p_solved)``;
a model is well posed for the layer when the number of unknowns equals the state size.

Everything else is optional and grouped in *capabilities* that a model opts into by
subclassing them (:mod:`jaxgait.gait._capabilities`: :class:`~jaxgait.gait.ResumableStride`,
:class:`~jaxgait.gait.LighterIterations`, :class:`~jaxgait.gait.GaitKinds`,
:class:`~jaxgait.gait.FamilyOutputs`, :class:`~jaxgait.gait.SurveyKeys`,
:class:`~jaxgait.gait.LandingMap`).  Drivers read the optional members through
:func:`hooks` — the model's own, or what a model without the capability gets — and ask
:func:`~jaxgait.gait.supports` where a capability changes what they do.  The optional members
that :class:`GaitModel` itself had are kept one release as deprecated stand-ins.
A model module may declare itself the default model of its
params type (:func:`register_default_model`), so that a driver given a params object alone
finds it (:func:`default_model`) without importing the model's package.
"""
from __future__ import annotations

import abc
import math
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _deprecate


class WholeStride(eqx.Module):
    """Progress of a model without resumable phases: 0 not started, 1 finished."""

    stage: jax.Array


def defines(model, name: str) -> bool:
    """Whether ``model``'s class (or a capability it declares) has its own ``name``, rather
    than :class:`GaitModel`'s deprecated stand-in.  A model written before the capabilities
    that defines a hook (``family_outputs``, ``classify`` …) without declaring its capability
    has it honoured all the same (:func:`hooks`, :func:`~jaxgait.gait.supports`)."""
    for cls in type(model).__mro__:
        if name in cls.__dict__:
            return cls is not GaitModel
    return False


class Hooks:
    """A model's optional members as a driver reads them (:func:`hooks`): the model's own where
    it has them, else what a model without the capability gets — the defaults below."""

    __slots__ = ("_model",)

    def __init__(self, model):
        object.__setattr__(self, "_model", model)

    def __getattribute__(self, name):
        if name in HOOK_NAMES:
            model = object.__getattribute__(self, "_model")
            if defines(model, name):
                return getattr(model, name)
        return object.__getattribute__(self, name)

    # ResumableStride: without it, strides run whole (the queue runs whole trials)
    phases: tuple = ()
    coarse_dt_scale: float = 1.0

    def stride_start(self):
        return WholeStride(stage=jnp.asarray(0, jnp.int32))

    def stage(self, progress):
        return progress.stage

    def phase_time(self, progress):
        return jnp.zeros(())

    def advance(self, x, params, progress, *, max_steps=None, phases=None, dt_scale=None,
                max_time=None):
        out = self._model.stride(x, params)
        return WholeStride(stage=jnp.asarray(1, jnp.int32)), out

    def phase_durations(self, outputs):
        return None

    def phase_dt(self):
        return ()

    def max_time(self):
        return ()

    # LighterIterations: without it, Newton iterates with the model itself
    def for_iterations(self):
        return self._model

    # GaitKinds: without it, every converged cycle is gait 0, "periodic gait"
    gait_names: tuple = ("periodic gait",)

    def classify(self, x, solved, outputs):
        return jnp.asarray(0, jnp.int32)

    # FamilyOutputs: without it, families record no outputs and end only on failures
    def family_outputs(self, outputs, params):
        return {}

    def family_stop(self, extras):
        return None

    def regime(self, extras):
        return None

    # SurveyKeys: without it, boxes around the default guess, cycles told apart on the state
    # and the solved parameter, the float family outputs reported
    def survey_ranges(self):
        return {}

    def survey_key(self, x, solved, gait):
        x = np.asarray(x, np.float64)
        return x if self._model.solved is None else np.append(x, solved)

    def survey_outputs(self, outputs, params):
        return {k: v for k, v in self.family_outputs(outputs, params).items()
                if jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating)}

    # LandingMap: without it, none (foot placement refuses the model)
    landing_state_names: tuple = ()

    @property
    def has_landing_map(self):
        return bool(self.landing_state_names)

    def landing_stride(self, y, params, *, flight_params=None):
        raise NotImplementedError(f"{type(self._model).__name__} has no landing-to-landing map")

    def takeoff_to_landing(self, x, params):
        raise NotImplementedError(f"{type(self._model).__name__} has no landing-to-landing map")


#: the optional members, by capability (:mod:`jaxgait.gait._capabilities`)
HOOKS_BY_CAPABILITY = {
    "ResumableStride": ("phases", "coarse_dt_scale", "stride_start", "stage", "phase_time",
                        "advance", "phase_durations", "phase_dt", "max_time"),
    "LighterIterations": ("for_iterations",),
    "GaitKinds": ("gait_names", "classify"),
    "FamilyOutputs": ("family_outputs", "family_stop", "regime"),
    "SurveyKeys": ("survey_ranges", "survey_key", "survey_outputs"),
    "LandingMap": ("landing_state_names", "landing_stride", "takeoff_to_landing",
                   "has_landing_map"),
}
HOOK_NAMES = frozenset(n for names in HOOKS_BY_CAPABILITY.values() for n in names)


def hooks(model) -> Hooks:
    """``model``'s optional members (those of the capabilities, :mod:`jaxgait.gait`) as the
    drivers read them: ``hooks(model).family_outputs(out, params)`` is the model's own where it
    declares :class:`~jaxgait.gait.FamilyOutputs` (or defines the method), else the default
    (``{}``).  The defaults are what a model gets without the capability."""
    return Hooks(model)


def _deprecated(name: str, capability: str, new: str | None = None):
    """A stand-in on :class:`GaitModel` for an optional member that moved to ``capability``:
    warns, then gives the default (the model's class does not define ``name``)."""

    def get(self):
        _deprecate.warn(f"jaxgait.gait.GaitModel.{name}",
                        new or f"jaxgait.gait.hooks(model).{name}, or declare "
                               f"jaxgait.gait.{capability}", stacklevel=3)
        return getattr(Hooks(self), name)

    return property(get, doc=f"Deprecated: see :class:`jaxgait.gait.{capability}`.")


class GaitModel(eqx.Module):
    """Abstract periodic-gait model (see the module docstring).

    Subclasses define the class attributes ``state_names``, ``pinned``, ``solved``,
    ``pinned_name``, ``mode_names``, ``neutral_modes`` and ``param_names`` and the methods
    :meth:`stride`, :meth:`default_guess`; the rest have defaults.  The optional members of
    the drivers (resumable strides, gait kinds, family and survey outputs, a landing map)
    belong to the capabilities (:mod:`jaxgait.gait`), subclasses of this class.
    """

    #: names of the state entries (``x``), e.g. ``("theta_c", "theta_f", …)``
    state_names: ClassVar[tuple] = ()
    #: index of the pinned state coordinate, or ``None``
    pinned: ClassVar[int | None] = None
    #: the name the pinned coordinate goes by as a continuation parameter (e.g. ``"theta_ct"``)
    pinned_name: ClassVar[str | None] = None
    #: open interval of admissible pinned values, and the default one
    pinned_range: ClassVar[tuple] = (-math.inf, math.inf)
    default_pinned: ClassVar[float | None] = None
    #: name of the parameter solved as an unknown (e.g. ``"gamma"``), or ``None``
    solved: ClassVar[str | None] = None
    #: names of the continuable model parameters
    param_names: ClassVar[tuple] = ()
    #: names of the parameters that can be varied from one stride to the next as *controls*
    #: (McGeer 1989 eq 22: ``l_theta`` and ``T_T`` for the runner; McGeer 1988 eq 30: ``T_C``
    #: and ``T_H`` for the walker); each must be in :attr:`param_names`.  ``()``: none.
    control_names: ClassVar[tuple] = ()
    #: names of the mode labels returned by :meth:`label_modes` (label ``i`` → name ``i``)
    mode_names: ClassVar[tuple] = ()
    #: labels whose eigenvalue does not count for stability (the neutral speed mode)
    neutral_modes: ClassVar[tuple] = ()

    # ------------------------------------------------------------------ required
    @abc.abstractmethod
    def stride(self, x, params):
        """One stride: ``(x⁺, outputs, status)`` — next state, a pytree of outputs (any),
        and an int32 status code (see :mod:`jaxgait._status`).  Pure, jittable, vmappable,
        forward-mode differentiable in ``x`` and ``params``."""

    @abc.abstractmethod
    def default_guess(self, params, pinned_value=None):
        """Default initial guess ``(x0, solved0)`` for one parameter set (``solved0`` is
        ignored when the model solves no parameter)."""

    # ------------------------------------------------------------------ defaults
    @property
    def state_size(self) -> int:
        return len(self.state_names)

    @property
    def free(self) -> tuple:
        """Indices of the state entries that are unknowns."""
        return tuple(i for i in range(self.state_size) if i != self.pinned)

    @property
    def n_unknowns(self) -> int:
        return len(self.free) + (self.solved is not None)

    def validate(self, params):
        """Check ``params`` at the API boundary (raise ``ValueError``); return them."""
        return params

    def get_param(self, params, name):
        return getattr(params, name)

    def set_param(self, params, name, value):
        """``params`` with ``name`` set to ``value`` (traceable)."""
        if hasattr(params, "replace"):
            return params.replace(**{name: value})
        return eqx.tree_at(lambda q: getattr(q, name), params, value)

    def label_modes(self, eigenvalues, eigenvectors, tangent):
        """Integer label per eigenvalue (into :attr:`mode_names`).  ``tangent`` is the unit
        tangent ``dx*/d(pinned)`` of the cycle family (``None`` without a pinned coordinate
        and a solved parameter).  Default: every mode 0."""
        return jnp.zeros(eigenvalues.shape, jnp.int32)

    def finish(self, x, solved, outputs, status):
        """Model-specific post-processing of a converged or failed cycle: returns
        ``(x, solved, status)`` (e.g. wrap a slope to (−π, π], refuse |γ| ≥ π/2)."""
        return x, solved, status

    # ------------------------------------------------ deprecated (one release)
    # The optional members of the old single class, kept one release: each warns and gives
    # what a model without the capability gets (:class:`Hooks`).  Drivers read them through
    # :func:`hooks`, which never reaches these.
    phases = _deprecated("phases", "ResumableStride")
    coarse_dt_scale = _deprecated("coarse_dt_scale", "ResumableStride")
    stride_start = _deprecated("stride_start", "ResumableStride")
    stage = _deprecated("stage", "ResumableStride")
    phase_time = _deprecated("phase_time", "ResumableStride")
    advance = _deprecated("advance", "ResumableStride")
    phase_durations = _deprecated("phase_durations", "ResumableStride")
    phase_dt = _deprecated("phase_dt", "ResumableStride")
    max_time = _deprecated("max_time", "ResumableStride")
    for_iterations = _deprecated("for_iterations", "LighterIterations")
    gait_names = _deprecated("gait_names", "GaitKinds")
    classify = _deprecated("classify", "GaitKinds")
    family_outputs = _deprecated("family_outputs", "FamilyOutputs")
    family_stop = _deprecated("family_stop", "FamilyOutputs")
    regime = _deprecated("regime", "FamilyOutputs")
    survey_ranges = _deprecated("survey_ranges", "SurveyKeys")
    survey_key = _deprecated("survey_key", "SurveyKeys")
    survey_outputs = _deprecated("survey_outputs", "SurveyKeys")
    landing_state_names = _deprecated("landing_state_names", "LandingMap")
    landing_stride = _deprecated("landing_stride", "LandingMap")
    takeoff_to_landing = _deprecated("takeoff_to_landing", "LandingMap")
    has_landing_map = _deprecated("has_landing_map", "LandingMap",
                                  "jaxgait.gait.supports(model, LandingMap)")

    def __check_init__(self):
        unknown = [n for n in self.control_names if n not in self.param_names]
        if unknown:
            raise ValueError(f"{type(self).__name__}: control_names {unknown} are not among "
                             f"param_names {self.param_names}")
        if self.pinned is not None and not (0 <= self.pinned < self.state_size):
            raise ValueError(f"pinned must index the state ({self.state_size} entries), got "
                             f"{self.pinned}")
        if self.n_unknowns != self.state_size:
            raise ValueError(
                f"{type(self).__name__}: {self.n_unknowns} unknowns (free state entries + "
                f"solved parameter) for {self.state_size} cycle equations; pin a coordinate "
                "or solve a parameter so that they match")


#: params type -> the factory of its default model (:func:`register_default_model`)
_DEFAULT_MODELS: dict = {}


def register_default_model(params_type: type, factory) -> None:
    """Declare ``factory`` (``factory()`` or ``factory(options)`` → a :class:`GaitModel`, e.g.
    the model class itself) the default model of the params objects of ``params_type``, for
    :func:`default_model`.  Called once by the module that defines the model."""
    if not isinstance(params_type, type):
        raise ValueError(f"params_type must be a class, got {params_type!r}")
    _DEFAULT_MODELS[params_type] = factory


def default_model(params, options=None) -> GaitModel:
    """The default model of ``params`` (by its type, :func:`register_default_model`), built
    with its default options or with ``options``.  ``ValueError`` if none is registered."""
    for cls in type(params).__mro__:
        if cls in _DEFAULT_MODELS:
            f = _DEFAULT_MODELS[cls]
            return f() if options is None else f(options)
    known = ", ".join(sorted(c.__name__ for c in _DEFAULT_MODELS)) or "none"
    raise ValueError(f"params of type {type(params).__name__} have no default model (types "
                     f"with one: {known}); pass model=")
