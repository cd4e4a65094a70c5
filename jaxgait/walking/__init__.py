"""McGeer's walking biped (McGeer 1988, *Stability and control of two-dimensional biped
walking*): the paper's linearised-stance analysis, energy input and control, torso models,
stepping-stone control, the synthetic wheel, and an exact nonlinear walker."""
from .._deprecate import module_getattr as _module_getattr
from ._status import WalkingStatus as WalkingStatus
from ._control import SteppingStoneWalk as SteppingStoneWalk
from ._control import alpha_for_step_length as alpha_for_step_length
from ._control import length_change_estimate as length_change_estimate
from ._control import level_walking_torque as level_walking_torque
from ._control import random_stones as random_stones
from ._control import stepping_stone_torques as stepping_stone_torques
from ._control import step_length as step_length
from ._control import stepping_stone_walk as stepping_stone_walk
from ._control import stone_gap as stone_gap
from ._control import torque_sensitivity as torque_sensitivity
from ._cycle import StepResult as StepResult
from ._cycle import WalkingCycle as WalkingCycle
from ._cycle import cycle_residual as cycle_residual
from ._cycle import fixed_angle_impulse as fixed_angle_impulse
from ._cycle import implicit_stability_matrix as implicit_stability_matrix
from ._cycle import slope_independent_impulse as slope_independent_impulse
from ._cycle import linear_steady_cycle as linear_steady_cycle
from ._cycle import step_function as step_function
from ._cycle import step_to_step as step_to_step
from ._exact_cycle import ExactCycle as ExactCycle
from ._exact import ExactStep as ExactStep
from ._exact import accelerations as exact_accelerations
from ._exact import exact_step as exact_step
from ._exact import exact_step_trajectory as exact_step_trajectory
from ._exact_cycle import exact_steady_cycle as exact_steady_cycle
from ._exact_cycle import exact_steady_cycle_at_slope as exact_steady_cycle_at_slope
from ._exact import mechanical_energy as mechanical_energy
from ._exact import simplest_walker_params as simplest_walker_params
from ._model import MODE_NAMES as EXACT_MODE_NAMES
from ._model import ExactWalker as ExactWalker
from ._model import ExactWalkerAtSlope as ExactWalkerAtSlope
from ._model import ExactWalkerParams as ExactWalkerParams
from ._linear import equilibrium_terms as equilibrium_terms
from ._linear import reference_inertia as reference_inertia
from ._linear import static_equilibrium as static_equilibrium
from ._linear import stiffness as stiffness
from ._linear import swing_frequency as swing_frequency
from ._linear import system_matrix as system_matrix
from ._linear import transition_matrix as transition_matrix
from ._params import PARAMETER_NAMES as PARAMETER_NAMES
from ._params import WalkerParams as WalkerParams
from ._report import walking_cycle_report as walking_cycle_report
from ._table import DEFAULT_ALPHA0 as DEFAULT_ALPHA0
from ._table import PARAMETER_INFO as PARAMETER_INFO
from ._table import PARAMETER_RANGES as PARAMETER_RANGES
from ._table import parameter_table as parameter_table
from ._report import walking_fixed_point_residual as walking_fixed_point_residual
from ._report import walking_locus_problem as walking_locus_problem
from ._report import walking_parameter_names as walking_parameter_names
from ._torso import impulse_for_cycle as impulse_for_cycle
from ._torso import swaying_impulse_for_cycle as swaying_impulse_for_cycle
from ._torso import torso_gains as torso_gains
from ._torso import torso_steady_state as torso_steady_state
from ._torso import vertical_torso_cycle as vertical_torso_cycle
from ._transfer import impulse_coupling as impulse_coupling
from ._transfer import impulse_energy as impulse_energy
from ._transfer import impulse_from_energy as impulse_from_energy
from ._transfer import minimum_impulse_time as minimum_impulse_time
from ._transfer import reaction_matrix as reaction_matrix
from ._transfer import start_angles as start_angles
from ._transfer import trailing_angle as trailing_angle
from ._transfer import transfer_matrix as transfer_matrix
from ._transfer import transfer_matrix_at as transfer_matrix_at
from ._wheel import synthetic_wheel as synthetic_wheel
from ._wheel import synthetic_wheel_period as synthetic_wheel_period

#: deprecated names (one release): the linearised walker's cycle and stepping-stone walk are
#: not the gait layer's ``gait.steady_cycle`` / ``control.stepping_stones`` (see their
#: docstrings), so they were renamed to say what they are
_DEPRECATED = {
    "steady_cycle": (linear_steady_cycle, "jaxgait.walking.linear_steady_cycle (the "
                     "linearised walker; jaxgait.gait.steady_cycle is any GaitModel's)"),
    "stepping_stones": (stepping_stone_walk, "jaxgait.walking.stepping_stone_walk"),
    "SteppingStones": (SteppingStoneWalk, "jaxgait.walking.SteppingStoneWalk"),
}
__getattr__ = _module_getattr(__name__, _DEPRECATED)
