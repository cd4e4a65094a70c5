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

Optional, for speed (the work-queue driver, :mod:`jaxgait.gait`): a model whose strides can
pause and resume exactly lists its :attr:`GaitModel.phases` and implements
:meth:`GaitModel.stride_start` / :meth:`GaitModel.advance`; one that supports a coarser map
for the first Newton trials sets :attr:`GaitModel.coarse_dt_scale`; one whose iterates can
skip work (an energy ledger) returns a lighter model from :meth:`GaitModel.for_iterations`.

Optional, for foot placement (:mod:`jaxgait.control`): a model with a landing-to-landing map
lists its :attr:`GaitModel.landing_state_names` and implements
:meth:`GaitModel.landing_stride` and :meth:`GaitModel.takeoff_to_landing` (McGeer 1989, end
of §9: the running biped).  A model module may declare itself the default model of its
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


class WholeStride(eqx.Module):
    """Progress of a model without resumable phases: 0 not started, 1 finished."""

    stage: jax.Array


class GaitModel(eqx.Module):
    """Abstract periodic-gait model (see the module docstring).

    Subclasses define the class attributes ``state_names``, ``pinned``, ``solved``,
    ``pinned_name``, ``mode_names``, ``neutral_modes`` and ``param_names`` and the methods
    :meth:`stride`, :meth:`default_guess`; the rest have defaults.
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
    #: names of the kinds of gait :meth:`classify` tells apart (e.g. forward / backward running)
    gait_names: ClassVar[tuple] = ("periodic gait",)
    #: names of the phases a stride can pause in (``()``: strides run whole)
    phases: ClassVar[tuple] = ()
    #: RK steps × this give a coarser stride map for the first Newton trials (1: none)
    coarse_dt_scale: ClassVar[float] = 1.0
    #: names of the landing state (just after a landing), ``()``: no landing-to-landing map
    #: (:meth:`landing_stride`)
    landing_state_names: ClassVar[tuple] = ()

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

    def family_outputs(self, outputs, params) -> dict:
        """Scalars recorded at every point of a family (traceable), e.g. the speed and the
        period; default none."""
        return {}

    def family_stop(self, extras: dict) -> str | None:
        """Host-side: a reason (words) to end a family at a point whose stride is otherwise
        fine (``extras``: the point's recorded values, NumPy), or ``None``."""
        return None

    def classify(self, x, solved, outputs):
        """Which of :attr:`gait_names` a converged cycle is (int32, traceable); default 0."""
        return jnp.asarray(0, jnp.int32)

    def regime(self, extras: dict):
        """Host-side: a label of the point's piecewise-smooth regime (e.g. the sequence of
        contact phases), or ``None`` for a smooth model.  Where it changes along a family the
        branch may have a kink: continuation steps across and reports a ``"regime_change"``
        special point (``continuation.trace``'s ``regime_fn``)."""
        return None

    def survey_ranges(self) -> dict:
        """Default ranges ``{name: (low, high)}`` of the random initial guesses of a survey
        (:func:`jaxgait.gait.survey`, McGeer 1989 Table 1's procedure), by state name or the
        solved parameter's name; an unknown without one gets a box around the default guess.
        Default: none."""
        return {}

    def survey_key(self, x, solved, gait):
        """Host-side: the coordinates on which a survey tells cycles apart (NumPy, one cycle).
        Default: the state and the solved parameter.  A model whose fixed points of one kind
        form a continuum (not isolated: Newton lands on an arbitrary member) drops the
        continuum's direction here, so that they count as one family."""
        x = np.asarray(x, np.float64)
        return x if self.solved is None else np.append(x, solved)

    def survey_outputs(self, outputs, params) -> dict:
        """Scalars reported per family by a survey (traceable or NumPy; a batch of outputs
        gives arrays).  Default: the float scalars of :meth:`family_outputs`."""
        return {k: v for k, v in self.family_outputs(outputs, params).items()
                if jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating)}

    def for_iterations(self) -> "GaitModel":
        """The model Newton iterates with (e.g. without an energy ledger); its strides must
        give the same next state.  :func:`newton_finish` re-evaluates with ``self``."""
        return self

    def phase_durations(self, outputs):
        """Durations of the phases of a finished stride (one per :attr:`phases`), used to
        cap and budget trial strides; ``None``: no caps."""
        return None

    def phase_dt(self) -> tuple:
        """The RK step of each phase (for step budgets)."""
        return ()

    def max_time(self) -> tuple:
        """The time limit of each phase."""
        return ()

    # -------------------------------------------------------- resumable strides
    def stride_start(self):
        """Progress of a stride not started (a pytree whose float leaves are differentiable
        functions of the stride's inputs)."""
        return WholeStride(stage=jnp.asarray(0, jnp.int32))

    def stage(self, progress):
        """0 not started, ``i`` in phase ``i − 1``, ``len(phases) + 1`` finished."""
        return progress.stage

    def phase_time(self, progress):
        """Time spent so far in the current phase of a paused stride."""
        return jnp.zeros(())

    def advance(self, x, params, progress, *, max_steps=None, phases=None, dt_scale=None,
                max_time=None):
        """Advance a stride by at most ``max_steps`` RK steps per phase (``None``: to its
        end) in the ``phases`` named: ``(progress, (x⁺, outputs, status))``.  The default runs
        whole strides (models without :attr:`phases` ignore the budget)."""
        out = self.stride(x, params)
        return WholeStride(stage=jnp.asarray(1, jnp.int32)), out

    # -------------------------------------------------------- landing map
    @property
    def has_landing_map(self) -> bool:
        """Whether the model implements :meth:`landing_stride` / :meth:`takeoff_to_landing`."""
        return bool(self.landing_state_names)

    def landing_stride(self, y, params, *, flight_params=None):
        """The landing-to-landing stride from landing state ``y`` (one parameter set; pure,
        jittable, forward-mode differentiable in ``y`` and ``params``): an object with at
        least ``state`` (the next landing state), ``step`` (the distance from this
        touchdown's contact point to the next one's) and ``status``.  ``flight_params``:
        other parameters from take-off to the next landing (default ``params``: controls
        that act in the stance only).  Models without one raise ``NotImplementedError``."""
        raise NotImplementedError(f"{type(self).__name__} has no landing-to-landing map")

    def takeoff_to_landing(self, x, params):
        """From the stride's state ``x`` (take-off) to the next landing: ``(y, distance,
        status)``, ``y`` the landing state.  Models without a landing map raise
        ``NotImplementedError``."""
        raise NotImplementedError(f"{type(self).__name__} has no landing-to-landing map")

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
