"""jaxgait: fast, differentiable, batched analysis of passive bipedal running and walking.

Models from McGeer 1989 (*Passive bipedal running*, :mod:`jaxgait.running`) and McGeer 1988
(*Stability and control of two-dimensional biped walking*, :mod:`jaxgait.walking`) on a
model-agnostic hybrid-system layer (:mod:`jaxgait.hybrid`).  float64 throughout.
"""
import os as _os

import jax as _jax

_jax.config.update("jax_enable_x64", True)
if not _os.environ.get("JAXGAIT_NO_COMPILE_CACHE"):
    # JAX's persistent compilation cache: the stride/Newton functions take tens of seconds to
    # compile; later processes reuse them.  Set JAXGAIT_NO_COMPILE_CACHE=1 to disable.
    _cache = _os.environ.get("JAXGAIT_COMPILE_CACHE",
                             _os.path.join(_os.path.expanduser("~"), ".cache", "jaxgait", "xla"))
    try:
        _jax.config.update("jax_compilation_cache_dir", _cache)
        _jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    except Exception:  # pragma: no cover - cache is an optimisation only
        pass

from . import hybrid as hybrid  # noqa: E402
from . import running as running  # noqa: E402
from ._status import SolveError as SolveError  # noqa: E402
from ._status import Status as Status  # noqa: E402
from ._status import register_status as register_status  # noqa: E402
from ._status import status_kind as status_kind  # noqa: E402
from ._status import all_statuses as all_statuses  # noqa: E402
from ._status import status_message as status_message  # noqa: E402
from ._status import status_word as status_word  # noqa: E402
from ._status import status_words as status_words  # noqa: E402
from .running import RunningParams as RunningParams  # noqa: E402
from .running import find_cycle as find_cycle  # noqa: E402
from .running import stride as stride  # noqa: E402

__version__ = "0.1.0"
