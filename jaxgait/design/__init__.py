"""Gradient-based design optimisation through the steady cycle (any gait model), on optax.

- :class:`DesignSpace`: design variables (model parameters and the pinned coordinate) in a
  box, reparametrised to unconstrained coordinates;
- :func:`optimise`: multi-start augmented-Lagrangian optimisation with optax steps, each
  iterate's cycle re-solved warm from the previous one, steps that lose the cycle refused and
  shortened; :class:`DesignResult` (history, save/load);
- :func:`equal`, :func:`at_most`, :func:`at_least`: constraint terms;
- :func:`identify`: least-squares identification of a design from printed cycle quantities
  (∇S, ∇_c S, outputs) by Levenberg–Marquardt on the exact Jacobian through the cycle, all
  starts in one batch; :class:`IdentificationProblem`, :class:`IdentificationResult`
  (distinct minima, save/load), :func:`printed`, :class:`Target`, :func:`stride_jacobian`,
  :func:`control_jacobian`, :func:`output`;
- :func:`verify` (and :meth:`DesignResult.verify`): independent verification of a design —
  re-solved from the model's default guess, and a nonlinear simulation of ``strides`` strides
  from perturbed take-off states whose observed decay rate is compared with the predicted
  max |z|; :class:`Verification`, :func:`fit_rate`;
- :func:`soft_spectral_radius` (smooth upper bound of max |z| over the modes that count),
  :func:`max_abs_z`, :func:`deflated_jacobian`.

Derivatives come from :func:`jaxgait.gait.steady_cycle` (implicit function theorem at the
cycle, forward mode through the stride; exact).
"""
from ._objectives import deflated_jacobian as deflated_jacobian
from ._objectives import max_abs_z as max_abs_z
from ._objectives import soft_spectral_radius as soft_spectral_radius
from ._identify import CycleFeatures as CycleFeatures
from ._identify import IdentificationProblem as IdentificationProblem
from ._identify import IdentificationResult as IdentificationResult
from ._identify import Quantity as Quantity
from ._identify import Target as Target
from ._identify import control_jacobian as control_jacobian
from ._identify import identify as identify
from ._identify import output as output
from ._identify import printed as printed
from ._identify import stride_jacobian as stride_jacobian
from ._optimise import Constraint as Constraint
from ._optimise import DesignResult as DesignResult
from ._optimise import at_least as at_least
from ._optimise import at_most as at_most
from ._optimise import equal as equal
from ._optimise import optimise as optimise
from ._space import DesignSpace as DesignSpace
from ._verify import Verification as Verification
from ._verify import fit_rate as fit_rate
from ._verify import verify as verify
