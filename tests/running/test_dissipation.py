"""Dissipative cycles (McGeer 1989 §6, §7): they need a downhill slope, and their speed mode
becomes a slow convergence (|z_speed| < 1), more so with more damping (fig. 9)."""
import numpy as np

from jaxgait import Status
from jaxgait.running import RunningParams, find_cycle


def test_damped_cycles_need_slope_and_speed_mode_converges():
    # K_hip = 0.3 (near-neutral totter, as in fig. 9); ζ = 0 (conservative), 0.02, 0.05, 0.08
    params = RunningParams.create(K_hip=0.3, zeta=np.array([0.0, 0.02, 0.05, 0.08]))
    sol = find_cycle(params)
    assert np.all(np.asarray(sol.status) == Status.OK), np.asarray(sol.status)
    gamma = np.asarray(sol.gamma)
    speed = np.abs(np.asarray(sol.modes.eigenvalues))[np.asarray(sol.modes.labels) == 0]
    assert abs(gamma[0]) < 1e-8 and abs(speed[0] - 1) < 1e-6  # conservative reference
    assert np.all(gamma[1:] > 1e-4)  # dissipation needs a slope (SR = sin γ > 0, eq 7)
    assert np.all(speed[1:] < 1 - 1e-4)  # unique amplitude: the speed mode converges
    assert speed[3] < speed[2] < speed[1]  # more damping, faster convergence
    # the energy ledger closes and the gravity work pays for the losses
    e = sol.stride.energy
    assert np.all(np.abs(np.asarray(e["closure"])) < 1e-8)
    losses = (np.asarray(e["leg_damping"]) + np.asarray(e["hip_damping"])
              + np.asarray(e["landing_impulse"]) + np.asarray(e["takeoff_spring"]))
    np.testing.assert_allclose(np.asarray(e["gravity"])[1:], -losses[1:], rtol=1e-6)
