"""Generic pseudo-arclength continuation (knows nothing of bipeds).

Trace solution branches of ``F(u, p) = 0`` (:func:`trace`, :func:`trace_batch`), locate folds and
map bifurcations (:func:`fixed_point_problem`), and continue them in a second parameter
(:func:`trace_fold`, :func:`trace_flip`, :func:`trace_neimark_sacker`).  The numerical options
(step size, tolerances, step budget, progress) are one :class:`ContinuationOptions`.  float64
throughout.
"""
import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._batch import trace_batch as trace_batch  # noqa: E402
from ._branch import Branch as Branch  # noqa: E402
from ._branch import SpecialPoint as SpecialPoint  # noqa: E402
from ._branch import plot_branch as plot_branch  # noqa: E402
from ._events import TestFunction as TestFunction  # noqa: E402
from ._options import ContinuationOptions as ContinuationOptions  # noqa: E402
from ._fixed_point import NS_MODULUS_TOL as NS_MODULUS_TOL  # noqa: E402
from ._fixed_point import compound2 as compound2  # noqa: E402
from ._fixed_point import fixed_point_problem as fixed_point_problem  # noqa: E402
from ._fixed_point import fixed_point_tests as fixed_point_tests  # noqa: E402
from ._palc import ContinuationError as ContinuationError  # noqa: E402
from ._palc import trace as trace  # noqa: E402
from ._twoparam import trace_codim1 as trace_codim1  # noqa: E402
from ._twoparam import trace_flip as trace_flip  # noqa: E402
from ._twoparam import trace_fold as trace_fold  # noqa: E402
from ._twoparam import trace_neimark_sacker as trace_neimark_sacker  # noqa: E402
