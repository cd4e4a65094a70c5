"""The gradient matrices printed in McGeer 1989 §9 (eqs 24–25).

They belong to the cycle of figure 2 (a biped matched to human jogging, with an unstable
totter mode: Table 2), not to the Table 1 biped (see ``shared/seeds/README.md``), and the
state has 5 entries since sliding is disallowed: ``(θ_CT, θ_FT, Ω_CT, Ω_FT, l̇_CT)``.  The
controls are ``(l_θ, T_T)`` (eq 22).  Printed to two or three figures: eigenvalues of
:data:`EQ24_GRADIENT` are Table 2's (totter 1.65 e^{±2.42i}, swing 0.22 e^{±1.62i}, speed 1)
to those figures.
"""
import numpy as np

#: ∇S of the figure-2 cycle as printed (eq 24)
EQ24_GRADIENT = np.array([
    [-1.36, 0.002, 0.01, 0.013, 0.59],
    [-1.26, 1.39, 0.52, 0.70, 0.91],
    [-1.73, 0.47, 0.26, 0.27, 1.46],
    [-6.34, -3.37, -2.92, -1.49, -0.06],
    [0.51, -0.67, 0.70, -0.38, -0.30],
])

#: ∇_c S of the figure-2 cycle as printed (eq 25), columns (∂S/∂l_θ, ∂S/∂T_T)
EQ25_CONTROL_GRADIENT = np.array([
    [1.88, 0.12],
    [1.16, 6.0],
    [-0.41, 0.85],
    [6.27, -0.22],
    [3.60, 0.32],
])

#: names of the rows of eqs 24–25 (the running biped's zero-slip take-off state)
EQ24_STATE_NAMES = ("theta_c", "theta_f", "omega_c", "omega_f", "ldot_c")
#: names of the columns of eq 25
EQ25_CONTROL_NAMES = ("l_theta", "T_T")
