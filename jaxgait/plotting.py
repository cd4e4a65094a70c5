"""Public plotting helpers (matplotlib): the cycle (figure 2), root loci, and animations of a
model's stick figure over N strides (:func:`animate`)."""
from ._plotting import plot_cycle as plot_cycle
from ._plotting import plot_cycle_outputs as plot_cycle_outputs
from ._plotting import plot_root_locus as plot_root_locus
from ._animate import AnimationFrames as AnimationFrames
from ._animate import animate as animate
from ._animate import animation_frames as animation_frames
from ._animate import check_output as check_animation_output
from ._animate import stride_figures as stride_figures
