"""Active stabilisation and large perturbations of periodic gaits (McGeer 1989 §9–§10).

Written once on the gait layer, for any :class:`~jaxgait.gait.GaitModel` that declares
``control_names`` (the runner's ``l_theta``, ``T_T``; the exact walker's ``T_C``, ``T_H``):

- :func:`linearise`: ∇S and the control derivatives ∇_c S (eqs 22–23) at a cycle, exact by
  forward-mode autodiff (:func:`stride_and_control_jacobian` for any state);
- :func:`lqr`: the discrete LQR gain (eq 26) by SciPy's Riccati solver, with the residual and
  the closed-loop modes (Table 4), from a model's cycle or from given matrices (the printed
  eqs 24–25: :data:`EQ24_GRADIENT`, :data:`EQ25_CONTROL_GRADIENT`);
- :func:`transient`: N strides of the nonlinear map from perturbed take-off states, open or
  closed loop (control set from the take-off state only), with per-trajectory failure
  statuses and the linearised prediction (figures 15–16); perturbations along eigenvectors
  by amplitude and phase (:func:`mode_perturbation`, :func:`mode_direction`);
- :func:`stumbling_limits` (bisection, batched over directions) and :func:`basin_slice`
  (2-D grids of perturbations);
- plots: :func:`plot_transient` (figures 15–16 style), :func:`plot_basin`,
  :func:`plot_linear_error`;
- foot placement (end of §9): a model's landing-to-landing stride (the running biped's,
  :meth:`~jaxgait.gait.LandingMap.landing_stride`, ``model=`` or the params' default model)
  linearised in the state and the controls (:func:`linearise_landing`), the Newton
  refinement of the control that lands the next foot at a target distance
  (:func:`place_foot`), stepping-stone runs (:func:`stepping_stones` over
  :func:`random_stones`).

The package sits on the gait layer only: it imports no model package
(``tests/test_source_structure.py``).  (The walker's closed-form stepping-stone controller of
McGeer 1988 eqs 29–30 is :func:`jaxgait.walking.stepping_stone_walk`.)
"""
from ._derivatives import Linearisation as Linearisation
from ._derivatives import linearise as linearise
from ._derivatives import stride_and_control_jacobian as stride_and_control_jacobian
from ._lqr import LQRResult as LQRResult
from ._lqr import eigen_table as eigen_table
from ._lqr import lqr as lqr
from ._lqr import riccati_residual as riccati_residual
from ._printed import EQ24_GRADIENT as EQ24_GRADIENT
from ._printed import EQ24_STATE_NAMES as EQ24_STATE_NAMES
from ._printed import EQ25_CONTROL_GRADIENT as EQ25_CONTROL_GRADIENT
from ._printed import EQ25_CONTROL_NAMES as EQ25_CONTROL_NAMES
from ._status import ControlStatus as ControlStatus
from ._transient import Transient as Transient
from ._transient import mode_direction as mode_direction
from ._transient import mode_perturbation as mode_perturbation
from ._transient import transient as transient
from ._transient import transient_function as transient_function
from ._limits import BasinSlice as BasinSlice
from ._limits import StumblingLimits as StumblingLimits
from ._limits import basin_slice as basin_slice
from ._limits import stumbling_limits as stumbling_limits
from ._plotting import plot_basin as plot_basin
from ._plotting import plot_linear_error as plot_linear_error
from ._plotting import plot_transient as plot_transient
from ._placement import LandingLinearisation as LandingLinearisation
from ._placement import Placement as Placement
from ._placement import SteppingStones as SteppingStones
from ._placement import linearise_landing as linearise_landing
from ._placement import place_foot as place_foot
from ._placement import random_stones as random_stones
from ._placement import stepping_stones as stepping_stones
from ._placement import placement_feedback as placement_feedback
