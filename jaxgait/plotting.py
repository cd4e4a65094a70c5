"""Public plotting helpers (matplotlib)."""
from ._plotting import plot_cycle as plot_cycle
from ._plotting import plot_cycle_outputs as plot_cycle_outputs
from ._plotting import plot_root_locus as plot_root_locus
