"""The periodic-gait layer: what every gait model shares.

A model implements :class:`GaitModel` (state names, pinned coordinate, solved parameter,
stride map, default guess, mode labels); the layer gives it the cycle problem
``S(x; p) − x = 0`` (:func:`pack`/:func:`unpack`), one Newton iteration in
``init / step / finish`` form, stability (:func:`modes`), drivers for batches
(:func:`find_cycle` with ``driver="queue"`` or ``"while"``), families and root loci through
:mod:`continuation` (:func:`trace_family`), mode tracking along a branch and saving/loading
of branches, random-start surveys of the cycles (:func:`survey`, McGeer 1989 Table 1).

Beyond the core, a model opts into the capabilities it implements by subclassing them (each
is a ``GaitModel``; a model without one gets the defaults named here):

- :class:`ResumableStride` — strides that pause and resume phase by phase (the work queue
  regroups lanes per phase; Newton caps trial times, coarse first trials); without: whole
  strides, whole trials in the queue.
- :class:`LighterIterations` — a lighter model for the Newton iterates (no energy ledger);
  without: the model itself.
- :class:`GaitKinds` — kinds of converged cycle (``gait_names``, ``classify``: ``find_cycle``'s
  ``gaits=``, surveys, sweeps); without: one kind, ``"periodic gait"``.
- :class:`FamilyOutputs` — scalars recorded along families and sweeps, a model's reasons to
  end a family, piecewise-smooth regimes; without: none.
- :class:`SurveyKeys` — a survey's start ranges and the key that tells cycles apart; without:
  boxes around the default guess, the state and the solved parameter.
- :class:`LandingMap` — a landing-to-landing map (foot placement, :mod:`jaxgait.control`);
  without: foot placement refuses the model.

Drivers read the optional members with :func:`hooks` (the model's own or the default) and
test a capability with :func:`supports`.
"""
from ._model import GaitModel as GaitModel
from ._model import Hooks as Hooks
from ._model import hooks as hooks
from ._capabilities import CAPABILITIES as CAPABILITIES
from ._capabilities import FamilyOutputs as FamilyOutputs
from ._capabilities import GaitKinds as GaitKinds
from ._capabilities import LandingMap as LandingMap
from ._capabilities import LighterIterations as LighterIterations
from ._capabilities import ResumableStride as ResumableStride
from ._capabilities import SurveyKeys as SurveyKeys
from ._capabilities import supports as supports
from ._model import WholeStride as WholeStride
from ._model import default_model as default_model
from ._model import register_default_model as register_default_model
from ._newton import CycleSolution as CycleSolution
from ._newton import NewtonOptions as NewtonOptions
from ._newton import NewtonState as NewtonState
from ._newton import evaluate as evaluate
from ._newton import mask_failed as mask_failed
from ._newton import newton_finish as newton_finish
from ._newton import newton_init as newton_init
from ._newton import newton_step as newton_step
from ._newton import solve_cycle as solve_cycle
from ._newton import stride_and_jacobian as stride_and_jacobian
from ._problem import pack as pack
from ._problem import unpack as unpack
from ._stability import Modes as Modes
from ._stability import family_tangent as family_tangent
from ._stability import modes as modes
from ._stability import normalise_eigenvectors as normalise_eigenvectors
from ._implicit import steady_cycle as steady_cycle
from ._api import DRIVERS as DRIVERS
from ._api import batch_size as batch_size
from ._api import default_guesses as default_guesses
from ._api import find_cycle as find_cycle
from ._queue import LANE_BUCKETS as LANE_BUCKETS
from ._queue import QueueOptions as QueueOptions
from ._queue import QueueResult as QueueResult
from ._queue import lane_bucket as lane_bucket
from ._queue import solve_pool as solve_pool
from ._queue import solve_queue as solve_queue
from ._warm import WARM_TRIALS as WARM_TRIALS
from ._warm import WarmStart as WarmStart
from ._family import FamilyExtras as FamilyExtras
from ._family import FamilyProblem as FamilyProblem
from ._family import GaitFamily as GaitFamily
from ._family import family_from_branch as family_from_branch
from ._family import family_problem as family_problem
from ._family import trace_family as trace_family
from ._family import track_modes as track_modes
from ._survey import Survey as Survey
from ._survey import SurveyFamily as SurveyFamily
from ._survey import survey as survey
from ._survey import check_survey as check_survey
from ._survey import _check_ranges as check_survey_ranges
