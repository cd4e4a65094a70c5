"""The passive running biped of McGeer 1989 (*Passive bipedal running*).

Public API: parameters (:class:`RunningParams`), the stride function :func:`stride` (eq 1) and
its exact Jacobian, steady cycles :func:`find_cycle` (eqs 3–5), stability :func:`modes` (§6).
"""
from ._model import DEFAULT_GUESS_LDOT as DEFAULT_GUESS_LDOT
from ._model import DEFAULT_GUESS_SPEED as DEFAULT_GUESS_SPEED
from ._model import RunningModel as RunningModel
from ._model import running_model as running_model
from ._api import CycleTrajectory as CycleTrajectory
from ._api import find_cycle as find_cycle
from ._api import stride_trajectory as stride_trajectory
from ._cycle import CycleSolution as CycleSolution
from ._cycle import NewtonOptions as NewtonOptions
from ._cycle import paper_guess as paper_guess
from ._cycle import solve_cycle as solve_cycle
from ._cycle import stride_and_jacobian as stride_and_jacobian
from ._dynamics import scissor_frequency as scissor_frequency
from ._params import PARAM_NAMES as PARAM_NAMES
from ._params import RunningParams as RunningParams
from ._params import default_params as default_params
from ._params import parameter_table as parameter_table
from ._stability import MODE_NAMES as MODE_NAMES
from ._stability import Modes as Modes
from ._stability import modes as modes
from ._status import RunningStatus as RunningStatus
from ._stride import STATE_NAMES as STATE_NAMES
from ._stride import STATE_SYMBOLS as STATE_SYMBOLS
from ._stride import StrideOptions as StrideOptions
from ._stride import FRICTION_OPTIONS as FRICTION_OPTIONS
from ._stride import StrideResult as StrideResult
from ._friction import slip_sequence_string as slip_sequence_string
from ._stride import stride as stride
from ._stride import StrideProgress as StrideProgress
from ._stride import advance_stride as advance_stride
from ._stride import stride_start as stride_start
from ._family import CONTINUABLE as CONTINUABLE
from ._family import GaitFamily as GaitFamily
from ._family import family_problem as family_problem
from ._family import constant_scissor_k_hip as constant_scissor_k_hip
from ._family import trace_family as trace_family
from ._family import track_modes as track_modes
from ._approximations import FootMassLoss as FootMassLoss
from ._approximations import aerodynamic_resistance as aerodynamic_resistance
from ._approximations import equilibrium_extension as equilibrium_extension
from ._approximations import foot_mass_loss as foot_mass_loss
from ._approximations import specific_resistance as specific_resistance
from ._approximations import stance_equation_solution as stance_equation_solution
from ._approximations import stance_frequency as stance_frequency
from ._approximations import stance_rebound_parameter as stance_rebound_parameter
from ._approximations import stance_time_approximation as stance_time_approximation
from ._approximations import stance_time_arcsin as stance_time_arcsin
from ._approximations import thrust_estimate as thrust_estimate
from ._approximations import thrust_estimate_refined as thrust_estimate_refined
from ._approximations import torso_lean_angle as torso_lean_angle
from ._approximations import torso_lean_for_slope as torso_lean_for_slope
from ._approximations import torso_torque as torso_torque
from ._approximations import torso_torque_estimate as torso_torque_estimate
