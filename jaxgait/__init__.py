"""jaxgait: fast, differentiable, batched analysis of passive bipedal running and walking."""
import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import hybrid as hybrid  # noqa: E402
from ._status import Status as Status  # noqa: E402
from ._status import status_message as status_message  # noqa: E402
from ._status import status_word as status_word  # noqa: E402
