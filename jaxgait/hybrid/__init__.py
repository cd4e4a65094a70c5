"""The model-agnostic hybrid-system layer: phases, guards, resets, exact event sensitivities."""
from ._integrate import Phase as Phase
from ._integrate import PhaseOptions as PhaseOptions
from ._integrate import PhaseSolution as PhaseSolution
from ._integrate import PhaseTrajectory as PhaseTrajectory
from ._integrate import integrate_phase as integrate_phase
from ._tableau import TABLEAUS as TABLEAUS
from ._tableau import Tableau as Tableau
from ._tableau import rk_step as rk_step
