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


def _values(case):
    defaults = get_model("running").defaults()
    return {k: case[1].get(k, defaults[k]) for k in ("K_leg", "K_hip", "R", "m_T", "c")}


def test_warm_updates_equal_cold_solves(explorer, conservative_cycles):
    # Each update starts from the previous case's cycle; the reference solved each case cold
    # from the default guess (another driver, another program).  Both stop at
    # max|S(x) − x| < 1e-10 (NewtonOptions.tol) after a quadratically convergent last step
    # (residuals ~1e-14), and (∂(S − x)/∂z)⁻¹ is of order 10 at these cycles: the two
    # solutions agree to ~1e-12; 1e-8 leaves room for conditioning without hiding a
    # different cycle (neighbouring cases differ by 1e-2 and more).  The eigenvalues move by
    # ‖∇S‖-conditioned amounts of the same order: 1e-7.
    _, theta, sol = conservative_cycles
    for i in (1, 2, 3, 0):
        r = explorer.update(theta_ct=float(theta[i]), **_values(CONSERVATIVE_CASES[i]))
        assert r.converged and r.word == "converged", r.message
        np.testing.assert_allclose(r.cycle.state, np.asarray(sol.state[i]), atol=1e-8)
        np.testing.assert_allclose(r.solved, float(sol.solved[i]), atol=1e-8)
        np.testing.assert_allclose(r.eigenvalues, np.asarray(sol.modes.eigenvalues[i]),
                                   atol=1e-7)
        assert r.labels == tuple(("speed", "swing", "totter", "slip")[k]
                                 for k in np.asarray(sol.modes.labels[i]))
        assert r.cycle is explorer.cycle and r.iterations < int(sol.iterations[i]) + 3


def test_no_retrace_per_update(explorer):
    explorer.update(K_hip=0.2)
    traces, programs = explorer.traces, len(_explore._PROGRAMS)
    assert traces <= 1  # 0 when the lowered program came from the store
    for k in range(3):
        assert explorer.update(K_hip=0.2 + 0.002 * (k + 1)).converged
    assert (explorer.traces, len(_explore._PROGRAMS)) == (traces, programs)


def test_failed_update_keeps_the_last_good_cycle(explorer):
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
    pytest.importorskip("ipywidgets")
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
    ui.sliders["K_leg"].value = 20.0
    assert explorer.history[-1].converged


def test_stick_figures_follow_the_take_off_state(explorer):
    # the flight's ballistic arc from the take-off hip, with the hip velocity of the
    # take-off state (Ω_C, l̇_C), reaches the landing pose's hip, which is placed from the
    # landing state and the stride length alone (γ ≈ 0 at this conservative cycle)
    r = explorer.update(K_leg=20.0, K_hip=0.2, theta_ct=0.45)
    c, st = r.cycle, r.cycle.stride
    assert abs(r.solved) < 1e-9
    poses, hip = running_poses(c.state, st.landing_state, float(st.s), float(st.tau_b))
    th, om, ld = c.state[0], c.state[2], c.state[4]
    v = om * np.array([math.cos(th), -math.sin(th)]) + ld * np.array([math.sin(th),
                                                                      math.cos(th)])
    t = float(st.tau_b)
    h0 = poses[0][0][0]
    landing_hip = h0 + v * t + np.array([0.0, -t ** 2 / 2])
    np.testing.assert_allclose(landing_hip, poses[1][0][0], atol=1e-6)
    for stance, other in poses:
        assert np.linalg.norm(stance[0] - stance[1]) == pytest.approx(1.0)
        assert stance[1][1] == 0.0
    np.testing.assert_allclose(hip[0], h0)
    np.testing.assert_allclose(hip[-1], poses[2][0][0])
