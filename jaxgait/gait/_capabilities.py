"""Optional capabilities of a gait model, which a model opts into by subclassing them.

The core :class:`~jaxgait.gait.GaitModel` is what every driver needs: names, the pinned
coordinate and the solved parameter, the stride map, a default guess, parameter access and
validation, :meth:`~jaxgait.gait.GaitModel.finish` and the mode labels.  Each class here adds
one optional concern; its abstract methods must be implemented (an instance of a class that
misses one is refused at construction, ``TypeError`` naming it), its other members have the
defaults of a model without the capability.  Each is itself a ``GaitModel``, so a model
declares what it implements by its bases::

    class MyRunner(ResumableStride, FamilyOutputs):   # a GaitModel that can pause its strides
        ...

Drivers read the optional members through :func:`~jaxgait.gait.hooks` (the model's own, or
the default) and ask :func:`supports` where a capability changes what they do.  A model
written before the capabilities that defines the members on a plain ``GaitModel`` (e.g.
``family_outputs``) has them honoured all the same.
"""
from __future__ import annotations

import abc
from typing import ClassVar

from ._model import HOOKS_BY_CAPABILITY, GaitModel, Hooks, defines


class ResumableStride(GaitModel):
    """Strides that can pause after a budget of RK steps and resume exactly, phase by phase.

    Used by the work-queue driver (:func:`~jaxgait.gait.solve_queue`, ``find_cycle``'s
    ``driver="queue"``): each call advances one phase of its lanes by a per-lane step budget,
    so lanes of unequal cost do not wait for each other; and by Newton's trial-time caps
    (:meth:`phase_durations`) and coarse first trials (:attr:`coarse_dt_scale`).  Without it a
    model's strides run whole: the queue runs whole trials, no caps, no coarse map.

    Implement :meth:`stride_start` and :meth:`advance`, and list the :attr:`phases`.
    """

    #: names of the phases a stride can pause in (at least one), e.g. ``("flight", "stance")``
    phases: ClassVar[tuple] = ()
    #: RK steps × this give a coarser stride map for the first Newton trials (1: none)
    coarse_dt_scale: ClassVar[float] = 1.0
    members: ClassVar[tuple] = HOOKS_BY_CAPABILITY["ResumableStride"]

    @abc.abstractmethod
    def stride_start(self):
        """Progress of a stride not started (a pytree whose float leaves are differentiable
        functions of the stride's inputs)."""

    @abc.abstractmethod
    def advance(self, x, params, progress, *, max_steps=None, phases=None, dt_scale=None,
                max_time=None):
        """Advance a stride by at most ``max_steps`` RK steps per phase (``None``: to its
        end) in the ``phases`` named, with RK steps × ``dt_scale`` and phase durations capped
        at ``max_time``: ``(progress, (x⁺, outputs, status))``."""

    def stage(self, progress):
        """0 not started, ``i`` in phase ``i − 1``, ``len(phases) + 1`` finished (default:
        ``progress.stage``)."""
        return Hooks.stage(Hooks(self), progress)

    def phase_time(self, progress):
        """Time spent so far in the current phase of a paused stride (default 0)."""
        return Hooks.phase_time(Hooks(self), progress)

    def phase_durations(self, outputs):
        """Durations of the phases of a finished stride (one per :attr:`phases`), used to
        cap and budget trial strides; ``None`` (default): no caps."""
        return Hooks.phase_durations(Hooks(self), outputs)

    def phase_dt(self) -> tuple:
        """The RK step of each phase (for step budgets; default ``()``: none)."""
        return Hooks.phase_dt(Hooks(self))

    def max_time(self) -> tuple:
        """The time limit of each phase (default ``()``)."""
        return Hooks.max_time(Hooks(self))

    def __check_init__(self):
        if not (isinstance(self.phases, tuple) and self.phases):
            raise ValueError(f"{type(self).__name__} declares ResumableStride: phases must "
                             f"name at least one phase, got {self.phases!r}")


class LighterIterations(GaitModel):
    """A lighter model for the Newton iterates, with the same next state (e.g. without an
    energy ledger, which does not feed back into the motion).

    Used by every Newton driver (``find_cycle``, surveys, design, control's derivatives and
    transients): they iterate with :meth:`for_iterations` and re-evaluate the converged cycle
    with the model itself.  Without it, Newton iterates with the model itself.
    """

    members: ClassVar[tuple] = HOOKS_BY_CAPABILITY["LighterIterations"]

    @abc.abstractmethod
    def for_iterations(self) -> GaitModel:
        """The model Newton iterates with; its strides must give the same next state."""


class GaitKinds(GaitModel):
    """Converged cycles told apart by kind (e.g. forward running, backward running, hopping).

    Used by :func:`~jaxgait.gait.find_cycle` (each solution's ``gait``, its ``gaits=``
    filter), surveys (families are of one kind) and sweeps (the store's ``gait`` array).
    Without it, every converged cycle is gait 0, ``"periodic gait"``.
    """

    #: names of the kinds :meth:`classify` tells apart (at least one)
    gait_names: ClassVar[tuple] = ()
    members: ClassVar[tuple] = HOOKS_BY_CAPABILITY["GaitKinds"]

    @abc.abstractmethod
    def classify(self, x, solved, outputs):
        """Which of :attr:`gait_names` a converged cycle is (int32, traceable)."""

    def __check_init__(self):
        if not (isinstance(self.gait_names, tuple) and self.gait_names):
            raise ValueError(f"{type(self).__name__} declares GaitKinds: gait_names must "
                             f"name at least one gait, got {self.gait_names!r}")


class FamilyOutputs(GaitModel):
    """Scalars recorded at every point of a family, a model's own reasons to end one, and the
    regimes of a piecewise-smooth model.

    Used by :func:`~jaxgait.gait.trace_family` (the family's ``outputs``, ``family_stop``,
    ``regime`` special points), sweeps (one array per output), control transients, model
    reports and surveys (:meth:`~SurveyKeys.survey_outputs`' default).  Without it, families
    record no outputs and end only where a stride fails or the range ends.
    """

    members: ClassVar[tuple] = HOOKS_BY_CAPABILITY["FamilyOutputs"]

    @abc.abstractmethod
    def family_outputs(self, outputs, params) -> dict:
        """Scalars recorded at every point of a family (traceable), e.g. the speed and the
        period."""

    def family_stop(self, extras: dict) -> str | None:
        """Host-side: a reason (words) to end a family at a point whose stride is otherwise
        fine (``extras``: the point's recorded values, NumPy), or ``None`` (default)."""
        return Hooks.family_stop(Hooks(self), extras)

    def regime(self, extras: dict):
        """Host-side: a label of the point's piecewise-smooth regime (e.g. the sequence of
        contact phases), or ``None`` (default) for a smooth model.  Where it changes along a
        family the branch may have a kink: continuation steps across and reports a
        ``"regime_change"`` special point (``continuation.trace``'s ``regime_fn``)."""
        return Hooks.regime(Hooks(self), extras)


class SurveyKeys(GaitModel):
    """The ranges of a survey's random starts and the coordinates on which it tells cycles
    apart (:func:`~jaxgait.gait.survey`, McGeer 1989 Table 1's procedure).

    Without it, each unknown's starts are a box around the default guess, cycles are told
    apart on the state and the solved parameter, and a survey reports the float scalars of
    the family outputs (:class:`FamilyOutputs`).
    """

    members: ClassVar[tuple] = HOOKS_BY_CAPABILITY["SurveyKeys"]

    @abc.abstractmethod
    def survey_ranges(self) -> dict:
        """Ranges ``{name: (low, high)}`` of the random initial guesses, by state name or the
        solved parameter's name; an unknown without one gets a box around the default guess."""

    def survey_key(self, x, solved, gait):
        """Host-side: the coordinates on which a survey tells cycles apart (NumPy, one cycle).
        Default: the state and the solved parameter.  A model whose fixed points of one kind
        form a continuum (not isolated: Newton lands on an arbitrary member) drops the
        continuum's direction here, so that they count as one family."""
        return Hooks.survey_key(Hooks(self), x, solved, gait)

    def survey_outputs(self, outputs, params) -> dict:
        """Scalars reported per family by a survey (traceable or NumPy; a batch of outputs
        gives arrays).  Default: the float scalars of the family outputs."""
        return Hooks.survey_outputs(Hooks(self), outputs, params)


class LandingMap(GaitModel):
    """A landing-to-landing map beside the stride (McGeer 1989, end of §9: the running
    biped), for foot placement (:func:`jaxgait.control.stepping_stones` and its kin).

    Without it, the foot-placement drivers refuse the model (``ValueError``).
    """

    #: names of the landing state (just after a landing; at least one)
    landing_state_names: ClassVar[tuple] = ()
    members: ClassVar[tuple] = HOOKS_BY_CAPABILITY["LandingMap"]

    @property
    def has_landing_map(self) -> bool:
        return True

    @abc.abstractmethod
    def landing_stride(self, y, params, *, flight_params=None):
        """The landing-to-landing stride from landing state ``y`` (one parameter set; pure,
        jittable, forward-mode differentiable in ``y`` and ``params``): an object with at
        least ``state`` (the next landing state), ``step`` (the distance from this
        touchdown's contact point to the next one's) and ``status``.  ``flight_params``:
        other parameters from take-off to the next landing (default ``params``: controls
        that act in the stance only)."""

    @abc.abstractmethod
    def takeoff_to_landing(self, x, params):
        """From the stride's state ``x`` (take-off) to the next landing: ``(y, distance,
        status)``, ``y`` the landing state."""

    def __check_init__(self):
        if not (isinstance(self.landing_state_names, tuple) and self.landing_state_names):
            raise ValueError(f"{type(self).__name__} declares LandingMap: landing_state_names "
                             f"must name the landing state, got {self.landing_state_names!r}")


#: the capabilities, in the order of the module docstring
CAPABILITIES = (ResumableStride, LighterIterations, GaitKinds, FamilyOutputs, SurveyKeys,
                LandingMap)


def supports(model, capability: type) -> bool:
    """Whether ``model`` has ``capability`` (one of :data:`CAPABILITIES`): it subclasses it,
    or — a model written before the capabilities — its class defines one of its members."""
    if capability not in CAPABILITIES:
        names = ", ".join(c.__name__ for c in CAPABILITIES)
        raise ValueError(f"capability must be one of {names}, got {capability!r}")
    if isinstance(model, capability):
        return True
    return any(defines(model, name) for name in capability.members)
