"""Step-to-step control of the gait models (McGeer 1989 §9).

Foot placement (end of §9): the running biped's landing-to-landing stride, its exact
linearisation in the state and the controls, the Newton refinement of the control that
lands the next foot at a target distance, and stepping-stone runs.
"""
from ._placement import LandingLinearisation as LandingLinearisation
from ._placement import Placement as Placement
from ._placement import SteppingStones as SteppingStones
from ._placement import linearise_landing as linearise_landing
from ._placement import place_foot as place_foot
from ._placement import random_stones as random_stones
from ._placement import stepping_stones as stepping_stones
from ._placement import placement_feedback as placement_feedback
