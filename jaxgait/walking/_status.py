"""Status codes of the walking biped (McGeer 1988)."""
from __future__ import annotations

import enum

from .._status import register_status


class WalkingStatus(enum.IntEnum):
    """Per-element outcomes specific to the walker."""

    FELL = 30  #: the stance leg passed the fall angle before heel strike


register_status(WalkingStatus, {
    WalkingStatus.FELL: "fell: the stance leg passed θ_C = ±1.2 rad before heel strike",
})
