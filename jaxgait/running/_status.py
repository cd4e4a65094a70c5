"""Status codes of the running biped's stride (born in the stride map, flight and stance)."""
from __future__ import annotations

import enum

from .._status import register_status


class RunningStatus(enum.IntEnum):
    """Per-element outcomes specific to the running biped (McGeer 1989)."""

    NO_LANDING = 1  #: the swing foot did not strike within the flight time limit
    NO_TAKEOFF = 2  #: the leg force did not vanish within the stance time limit
    FELL = 3  #: the hip reached the ground (or the stance leg bottomed out on its foot)
    SWING_CLEARANCE = 4  #: flag: the swing foot is below the ground at take-off (cannot clear)
    NEGATIVE_IMPULSE = 5  #: flag: the landing impulse would need the ground to pull on the foot
    FRICTION_JAM = 10  #: slipping contact force has no solution (cos θ ∓ μ sin θ ≤ 0)
    MAX_SWITCHES = 11  #: too many stick/slip switches in one stance


register_status(RunningStatus, {
    RunningStatus.NO_LANDING: "no landing: the swing foot did not strike the ground within the "
    "flight time limit (try a larger max_flight_time, or a less energetic initial guess)",
    RunningStatus.NO_TAKEOFF: "no take-off: the leg force did not vanish within the stance "
    "time limit",
    RunningStatus.FELL: "fell: the hip reached the ground or the stance leg collapsed onto its "
    "foot",
    RunningStatus.SWING_CLEARANCE: "swing foot touches down before lift-off: the swing foot is "
    "below the ground at take-off, by more than 1e-9 leg lengths, in a stride that otherwise "
    "completed (the failure of the paper's figure 4)",
    RunningStatus.NEGATIVE_IMPULSE: "negative impulse: stopping the landing foot would need "
    "the ground to pull on it (physically impossible; see §7.3 and §11 of McGeer 1989)",
    RunningStatus.FRICTION_JAM: "friction jam: the slipping contact force has no solution "
    "(cos θ_C ∓ μ sin θ_C ≤ 0)",
    RunningStatus.MAX_SWITCHES: "too many stick/slip switches within one stance",
}, {RunningStatus.SWING_CLEARANCE: "flag", RunningStatus.NEGATIVE_IMPULSE: "flag"})
