"""Status codes born in the control package (transients)."""
from __future__ import annotations

import enum

from .._status import register_status


class ControlStatus(enum.IntEnum):
    """Per-stride outcomes of a transient that are not the model's own."""

    NOT_RUN = 40  #: a stride after the trajectory's failure (its numbers are NaN)


register_status(ControlStatus, {
    ControlStatus.NOT_RUN: "not run: an earlier stride of this transient failed, so the "
    "trajectory stops there (its later entries are NaN)",
})
