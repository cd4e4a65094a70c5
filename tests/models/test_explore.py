"""The live explorer (:class:`jaxgait.models.Explorer`, the ``explore`` notebook's callback),
headless: warm updates against the session's cold batched solve, no re-trace per update, a
failed update keeping the last good cycle, refusals, the sliders' ranges against the spec,
the ipywidgets wiring and the stick figures' geometry against the take-off state.

One program is compiled here (the explorer's warm ``solve_cycle``); the cold reference is the
session fixture ``conservative_cycles`` (the work-queue driver from the default guesses)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from jaxgait.models import (Explorer, ExplorerView, explorer_widgets, get_model, running_poses,
                            slider_range)
from jaxgait.models import _explore

from running_helpers import CONSERVATIVE_CASES


@pytest.fixture(scope="module")
def explorer():
    return Explorer()


#: from each of CONSERVATIVE_CASES to the next, one parameter per update (as a hand on the
#: sliders moves them)
PATH = [(1, [("theta_ct", 0.5), ("K_leg", 15.0), ("K_hip", 0.15)]),
        (2, [("K_leg", 20.0), ("K_hip", 0.3), ("theta_ct", 0.55)]),
        (3, [("theta_ct", 0.45), ("K_hip", 0.2), ("R", 0.1), ("m_T", 0.6), ("c", 0.5)]),
        (0, [("R", 0.0), ("m_T", 0.8), ("c", 0.7)])]


def test_updates_equal_cold_solves(explorer, conservative_cycles):
    # The reference solved each case cold from the default guess (the work-queue driver,
    # other programs).  Both stop at max|S(x) − x| < 1e-10 (NewtonOptions.tol) after a
    # quadratically convergent last step (residuals ~1e-14), and (∂(S − x)/∂z)⁻¹ is of
    # order 10 at these cycles: the solutions agree to ~1e-12; 1e-8 leaves room for
    # conditioning without hiding a different cycle (the cases differ by 1e-2 and more, the
    # flagged branch a large move can reach has γ ≈ 4e-3).  The eigenvalues move by amounts
    # of the same order: 1e-7.
    _, theta, sol = conservative_cycles
    starts = []
    for i, moves in PATH:
        for name, value in moves:
            r = explorer.update(**{name: value})
            assert r.converged and r.word == "converged", (name, value, r.message)
            starts.append(r.start)
        assert r.pinned == pytest.approx(float(theta[i]))
        np.testing.assert_allclose(r.cycle.state, np.asarray(sol.state[i]), atol=1e-8)
        np.testing.assert_allclose(r.solved, float(sol.solved[i]), atol=1e-8)
        np.testing.assert_allclose(r.eigenvalues, np.asarray(sol.modes.eigenvalues[i]),
                                   atol=1e-7)
        assert r.labels == tuple(("speed", "swing", "totter", "slip")[k]
                                 for k in np.asarray(sol.modes.labels[i]))
        assert r.cycle is explorer.cycle
    # moves this large (K_leg 20 → 15 in one, the second) land some warm solves on the
    # flagged branch (a landing impulse paid by γ > 0), and the default guess finds the
    # unflagged cycle (6 of these 14 moves); the others are solved warm
    assert starts[0] == "warm" and starts[1] == "default guess"


def test_a_small_move_is_solved_warm(explorer):
    explorer.update(K_leg=20.0, K_hip=0.2, theta_ct=0.45)
    r = explorer.update(K_leg=20.5)
    assert r.start == "warm" and r.converged
    cold = Explorer(values={"K_leg": 20.5})  # the same program, from the default guess
    assert cold.history[-1].start == "default guess"
    np.testing.assert_allclose(r.cycle.state, cold.cycle.state, atol=1e-10)
    np.testing.assert_allclose(r.eigenvalues, cold.history[-1].eigenvalues, atol=1e-8)
    assert r.iterations < cold.history[-1].iterations


def test_no_retrace_per_update(explorer):
    explorer.update(K_hip=0.2)
    traces, programs = explorer.traces, len(_explore._PROGRAMS)
    assert traces <= 1  # 0 when the lowered program came from the store
    for k in range(3):
        assert explorer.update(K_hip=0.2 + 0.002 * (k + 1)).converged
    assert (explorer.traces, len(_explore._PROGRAMS)) == (traces, programs)


@pytest.mark.parametrize("fallback", [True, False])
def test_failed_update_keeps_the_last_good_cycle(explorer, fallback):
    explorer.fallback = fallback  # the default guess fails there too
    good = explorer.update(K_leg=20.0, K_hip=0.2, theta_ct=0.45)
    assert good.converged
    bad = explorer.update(K_leg=0.5)  # a leg this soft collapses: no running cycle
    assert not bad.converged and bad.kind == "fatal" and bad.word != "converged"
    assert bad.cycle is None and bad.eigenvalues is None and bad.solved is None
    assert bad.word in bad.summary() and "last good cycle" in bad.summary()
    assert explorer.cycle is good.cycle and explorer.good_values == good.values
    assert explorer.values["K_leg"] == 0.5  # what was asked for is kept for the next move
    back = explorer.update(K_leg=20.0)  # warm from the kept cycle, not from NaN
    assert back.converged
    np.testing.assert_allclose(back.cycle.state, good.cycle.state, atol=1e-10)
    explorer.fallback = True


def test_without_fallback_a_large_move_stays_on_the_flagged_branch(explorer):
    explorer.update(K_leg=20.0, K_hip=0.2, theta_ct=0.5)
    explorer.fallback = False
    try:
        r = explorer.update(K_leg=15.0)
    finally:
        explorer.fallback = True
    assert r.converged and r.kind == "flag" and r.start == "warm"
    assert r.word == "swing foot touches down before lift-off" and r.solved > 1e-3
    assert explorer.cycle is r.cycle  # valid numbers of a cycle: the next warm start


def test_bad_input_is_refused_before_solving(explorer):
    n, values = len(explorer.history), dict(explorer.values)
    with pytest.raises(ValueError, match="unknown running parameter 'K_knee'"):
        explorer.update(K_knee=1.0)
    with pytest.raises(ValueError, match=r"K_leg must lie in \(0, inf\), got -1"):
        explorer.update(K_leg=-1.0)
    with pytest.raises(ValueError, match=r"theta_ct must lie in \(0, 1.5708\), got 2"):
        explorer.update(theta_ct=2.0)
    with pytest.raises(ValueError, match="gamma is solved for"):
        explorer.update(gamma=0.01)
    with pytest.raises(ValueError, match="c must be a number"):
        explorer.update(c="soft")
    with pytest.raises(ValueError, match="unknown running parameter 'K_knee'"):
        Explorer(values={"K_knee": 1.0})
    assert len(explorer.history) == n and explorer.values == values


def test_slider_ranges_lie_in_the_allowed_ranges(explorer):
    spec = explorer.spec
    names = [p.name for p in explorer.parameters]
    assert "gamma" not in names and "mu" not in names and names[-1] == "theta_ct"
    for p in explorer.parameters:
        lo, hi = explorer.slider_range(p.name)
        assert lo < hi and p.contains(lo) and p.contains(hi), (p.name, lo, hi)
        assert lo <= p.default <= hi, p.name
    assert spec.parameter("K_leg").contains(slider_range(spec.parameter("K_leg"))[0])
    with pytest.raises(ValueError, match="mu has no finite default"):
        slider_range(spec.parameter("mu"))


def test_widgets_call_the_update(explorer):
    # ipywidgets is in the test extra: a missing one is a broken install, a failure, not a skip
    import ipywidgets  # noqa: F401
    view = ExplorerView(explorer)
    ui = explorer_widgets(explorer, view)
    assert set(ui.sliders) == {p.name for p in explorer.parameters}
    n = len(explorer.history)
    ui.sliders["K_hip"].value = 0.21  # as a hand on the slider would
    r = explorer.history[-1]
    assert len(explorer.history) == n + 1 and r.values["K_hip"] == pytest.approx(0.21)
    assert r.converged and "converged" in ui.status.value
    z = np.asarray(view._points.get_offsets())
    np.testing.assert_array_equal(z, np.stack([r.eigenvalues.real, r.eigenvalues.imag], 1))
    bad = ui.on_change("K_leg", 0.5)  # what a slider calls; no cycle there
    assert not bad.converged and explorer.history[-1] is bad
    assert "crimson" in ui.status.value and bad.word in ui.status.value
    assert "no cycle" in view.locus_ax.get_title()
    assert not np.asarray(view._points.get_facecolor()).any()  # hollow: not this update's
    assert ui.sliders["K_leg"].value == ui.sliders["K_leg"].min  # moved, clipped, no update
    assert explorer.history[-1] is bad
    ui.sliders["K_leg"].value = 20.0
    assert explorer.history[-1].converged


def _centre_of_mass(hip, theta_c, theta_f, omega_c, omega_f, hip_velocity, c, m_t):
    """Position and velocity of the biped's mass centre (w = 0): the hip mass m_T, each leg's
    (1 − m_T)/2 at 1 − c from the hip along the leg (rigidly: the leg mass is above its
    spring), angles from the surface normal, coordinates (along the ground, up)."""
    m_leg = (1 - m_t) / 2
    u_c = np.array([math.sin(theta_c), math.cos(theta_c)])  # hip → foot C is −u_c
    u_f = np.array([math.sin(theta_f), math.cos(theta_f)])  # hip → foot F is +u_f
    d_c = np.array([math.cos(theta_c), -math.sin(theta_c)])
    d_f = np.array([math.cos(theta_f), -math.sin(theta_f)])
    pos = m_t * hip + m_leg * (2 * hip - (1 - c) * u_c + (1 - c) * u_f)
    vel = m_t * hip_velocity + m_leg * (2 * hip_velocity - (1 - c) * omega_c * d_c
                                        + (1 - c) * omega_f * d_f)
    return pos, vel


def test_stick_figures_follow_the_take_off_state(explorer):
    # In flight only gravity acts (γ ≈ 0 here: along −up), so the mass centre flies a
    # parabola: from the take-off pose and the take-off state's rates (Ω_C, Ω_F, l̇_C) to
    # the landing pose, which running_poses places from the landing state's angles and the
    # stride length alone.  Agreement to the stride's integration and event accuracy (1e-6)
    # checks the poses' positions and angle conventions; the hip itself is not ballistic
    # (the legs swing), so its drawn arc is checked only at its ends.
    r = explorer.update(K_leg=20.0, K_hip=0.3, theta_ct=0.47)
    c, st = r.cycle, r.cycle.stride
    assert r.converged and abs(r.solved) < 1e-9
    poses, hip = running_poses(c.state, st.landing_state, float(st.s), float(st.tau_b))
    th, th_f, om, om_f, ld = c.state[:5]
    hip_v = om * np.array([math.cos(th), -math.sin(th)]) + ld * np.array([math.sin(th),
                                                                          math.cos(th)])
    cv, mt = r.values["c"], r.values["m_T"]
    p0, v0 = _centre_of_mass(poses[0][0][0], th, th_f, om, om_f, hip_v, cv, mt)
    land = st.landing_state
    p1, _ = _centre_of_mass(poses[1][0][0], land[0], land[1], land[2], land[3], hip_v, cv, mt)
    t = float(st.tau_b)
    np.testing.assert_allclose(p0 + v0 * t - np.array([0.0, t ** 2 / 2]), p1, atol=1e-6)
    for stance, other in poses:
        assert np.linalg.norm(stance[0] - stance[1]) == pytest.approx(1.0)
        assert np.linalg.norm(other[0] - other[1]) == pytest.approx(1.0)
        assert stance[1][1] == 0.0
    np.testing.assert_allclose(poses[2][1], poses[0][1] + [float(st.s), 0.0])
    np.testing.assert_allclose(hip[0], poses[0][0][0])
    np.testing.assert_allclose(hip[-1], poses[2][0][0])
