"""jaxgait: fast, differentiable, batched analysis of passive bipedal running and walking.

Models from McGeer 1989 (*Passive bipedal running*, :mod:`jaxgait.running`) and McGeer 1988
(*Stability and control of two-dimensional biped walking*, :mod:`jaxgait.walking`) on a
model-agnostic hybrid-system layer (:mod:`jaxgait.hybrid`).  float64 throughout.
"""
import jax as _jax

_jax.config.update("jax_enable_x64", True)
# JAX's persistent compilation cache is not turned on by the import: call
# jaxgait.enable_compile_cache() (the command line does); nor are XLA's flags changed
# (jaxgait.enable_fast_compile()).
from ._config import enable_compile_cache as enable_compile_cache  # noqa: E402
from ._config import enable_fast_compile as enable_fast_compile  # noqa: E402
from ._signals import sigterm_as_interrupt as sigterm_as_interrupt  # noqa: E402

from . import hybrid as hybrid  # noqa: E402
from . import gait as gait  # noqa: E402
from . import running as running  # noqa: E402
from . import design as design  # noqa: E402
from . import sweep as sweep  # noqa: E402
from . import control as control  # noqa: E402
from ._status import SolveError as SolveError  # noqa: E402
from ._status import Status as Status  # noqa: E402
from ._status import register_status as register_status  # noqa: E402
from ._status import status_kind as status_kind  # noqa: E402
from ._status import all_statuses as all_statuses  # noqa: E402
from ._status import status_message as status_message  # noqa: E402
from ._status import status_word as status_word  # noqa: E402
from ._status import status_words as status_words  # noqa: E402
from ._status import codes_of_kind as codes_of_kind  # noqa: E402
# the front doors' own checks, for callers that refuse bad input before any work (the CLI)
from ._validate import cycle_inputs as cycle_inputs  # noqa: E402
from ._validate import fits_in_memory as fits_in_memory  # noqa: E402
from ._validate import model_params as model_params  # noqa: E402
from ._validate import npz_json as npz_json  # noqa: E402
from ._validate import writable_dir as writable_dir  # noqa: E402
from ._validate import writable_files as writable_files  # noqa: E402
from . import models as models  # noqa: E402
from .running import RunningParams as RunningParams  # noqa: E402
from .running import find_cycle as find_cycle  # noqa: E402
from .running import stride as stride  # noqa: E402

from ._version import __version__ as __version__  # noqa: E402
