"""Active stabilisation and transients (jaxgait.control; McGeer 1989 §9–§10, issue 16).

Cost: everything on the runner shares the session's default cycle (tests/conftest.py), one
compiled ``linearise`` (stride + forward-mode Jacobian in state and controls), one compiled
transient (batch of 4 trajectories, 40 strides: open and closed loop share it, the gain is an
input) and the session's jitted stride for the central differences.  The toy models compile
in about a second each.
"""
from __future__ import annotations

from typing import ClassVar, NamedTuple

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, control as C, gait
from jaxgait import running as R

STRIDES = 40  # one transient length for every runner test (one compilation)
LANES = 4  # one batch size for every runner transient (one compilation)


# ------------------------------------------------------------------ a toy with controls
class TP(NamedTuple):
    u: float
    v: float


#: an unstable affine map x⁺ = A x + B c + d (eigenvalues 1.1, 0.6); fatal (DIVERGED) once
#: |x₀| > 1, flagged (OTHER_GAIT, a registered flag) where x₁ > 0.6
TOY_A = np.array([[1.2, 0.3], [-0.2, 0.5]])
TOY_B = np.array([[1.0, 0.0], [0.5, 0.2]])
TOY_D = np.array([-0.05, 0.0])


class ToyControlled(gait.GaitModel):
    state_names: ClassVar[tuple] = ("x0", "x1")
    param_names: ClassVar[tuple] = ("u", "v")
    control_names: ClassVar[tuple] = ("u", "v")
    mode_names: ClassVar[tuple] = ("mode",)

    def stride(self, x, p):
        c = jnp.stack([jnp.asarray(p.u, jnp.float64), jnp.asarray(p.v, jnp.float64)])
        xn = jnp.asarray(TOY_A) @ x + jnp.asarray(TOY_B) @ c + jnp.asarray(TOY_D)
        st = jnp.where(jnp.abs(xn[0]) > 1.0, Status.DIVERGED,
                       jnp.where(xn[1] > 0.6, Status.OTHER_GAIT, Status.OK)).astype(jnp.int32)
        return xn, {"x0": xn[0]}, st

    def default_guess(self, p, pinned_value=None):
        return jnp.zeros(2), jnp.zeros(())

    def set_param(self, params, name, value):
        return params._replace(**{name: value})

    def family_outputs(self, outputs, params):
        return {"x0": outputs["x0"]}


@pytest.fixture(scope="module")
def toy():
    model = ToyControlled()
    p = TP(u=0.05, v=-0.1)
    cyc = gait.find_cycle(model, p, driver="while", progress=False)
    return model, p, C.linearise(model, cyc, p)


def test_toy_linearisation_and_fixed_point(toy):
    model, p, lin = toy
    # the affine map's fixed point and derivatives in closed form
    x_star = np.linalg.solve(np.eye(2) - TOY_A, TOY_B @ np.array([p.u, p.v]) + TOY_D)
    np.testing.assert_allclose(lin.state, x_star, atol=1e-12)
    np.testing.assert_allclose(lin.A, TOY_A, atol=1e-14)
    np.testing.assert_allclose(lin.B, TOY_B, atol=1e-14)
    np.testing.assert_allclose(lin.controls, [p.u, p.v])


def test_toy_transient_is_the_linear_map_and_stops_at_the_failure(toy):
    model, p, lin = toy
    K = C.lqr(lin)
    dx = np.array([[0.2, 0.02], [-0.3, 0.1]])
    closed = C.transient(lin, dx, strides=30, gain=K)
    opened = C.transient(lin, dx, strides=30)
    # an affine map: the transient *is* its linearisation (rounding only)
    np.testing.assert_allclose(closed.deviations, closed.linear, atol=1e-12)
    np.testing.assert_allclose(closed.controls, closed.linear_controls, atol=1e-12)
    assert np.all(closed.status == Status.OK)
    # open loop: iterate the map by hand and find the first stride with |x₀| > 1
    for b in range(2):
        x = lin.state + dx[b]
        first = -1
        for k in range(30):
            x = TOY_A @ x + TOY_B @ lin.controls + TOY_D
            if abs(x[0]) > 1.0:
                first = k
                break
            np.testing.assert_allclose(opened.states[b, k + 1], x, atol=1e-12)
        assert first >= 0, "the open loop of an unstable map must leave |x0| ≤ 1"
        assert opened.failed_at[b] == first and opened.status[b] == Status.DIVERGED
        assert opened.survived[b] == first
        # frozen after the failure: NaN states, later strides not run
        assert np.all(np.isnan(opened.states[b, first + 1:]))
        assert np.all(opened.stride_status[b, first + 1:] == C.ControlStatus.NOT_RUN)
        assert opened.stride_status[b, first] == Status.DIVERGED
        assert np.all(opened.stride_status[b, :first] == Status.OK)


def test_toy_flags_end_a_transient_only_when_asked(toy):
    model, p, lin = toy
    dx = np.array([0.0, 1.5])  # x₁ after the first stride ≈ 0.5·1.5 + … > 0.6: flagged
    go_on = C.transient(lin, dx, strides=3)
    stop = C.transient(lin, dx, strides=3, stop_on=(Status.OTHER_GAIT,))
    assert go_on.stride_status[0] == Status.OTHER_GAIT and go_on.status == Status.OK
    assert np.all(np.isfinite(go_on.states))
    assert stop.status == Status.OTHER_GAIT and stop.failed_at == 0
    assert np.all(np.isnan(stop.states[1:])) and np.isfinite(stop.states[0]).all()


def test_toy_stumbling_limit_by_bisection(toy):
    model, p, lin = toy
    d = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    lim = C.stumbling_limits(lin, d, strides=6, max_amplitude=4.0, iterations=30,
                             progress=False)

    def survives(a, direction):  # by hand
        x = lin.state + a * direction
        for _ in range(6):
            x = TOY_A @ x + TOY_B @ lin.controls + TOY_D
            if abs(x[0]) > 1.0:
                return False
        return True

    for i in range(3):
        # the bracket is [survives, fails] and 4/2**30 wide
        assert survives(lim.amplitude[i], d[i]) and not survives(lim.upper[i], d[i])
        assert lim.upper[i] - lim.amplitude[i] <= 4.0 / 2**30 * 1.01
        assert lim.status[i] == Status.DIVERGED


def _toy_survives(lin, dx, strides):
    x = lin.state + dx
    for k in range(strides):
        x = TOY_A @ x + TOY_B @ lin.controls + TOY_D
        if abs(x[0]) > 1.0:
            return k
    return strides


def test_toy_basin_slice_matches_survival_by_hand(toy):
    model, p, lin = toy
    d = np.eye(2)
    a1 = np.linspace(-1.2, 1.2, 7)
    a2 = np.linspace(-2.0, 2.0, 5)
    bs = C.basin_slice(lin, d, a1, a2, strides=6, chunk_size=8, progress=False)  # 5 chunks
    for i, y in enumerate(a2):
        for j, x in enumerate(a1):
            k = _toy_survives(lin, np.array([x, y]), 6)
            assert bs.survived[i, j] == k
            assert (bs.status[i, j] == Status.OK) == (k == 6)


def test_toy_plots(toy):
    model, p, lin = toy
    tr = C.transient(lin, np.array([[0.2, 0.0], [0.3, 0.1]]), strides=30, gain=C.lqr(lin))
    fig = C.plot_transient(tr, index=1, outputs=("x0",))
    # one panel per state, one per control (closed loop), one per requested output
    assert len(fig.axes) == 2 + 2 + 1
    bs = C.basin_slice(lin, np.eye(2), np.linspace(-1, 1, 4), np.linspace(-1, 1, 3),
                       strides=6, chunk_size=8, progress=False)
    fig = C.plot_basin(bs)
    assert fig.axes[1].images[0].get_array().shape == (3, 4)


# ------------------------------------------------------------------ printed eqs 24–25
def test_printed_eq24_has_table2_eigenvalues():
    # the constants as typed: Table 2 (seeds README) — totter 1.65 e^{±2.42i}, swing
    # 0.22 e^{±1.62i}, speed 1, to the printed two or three figures
    z, _ = C.eigen_table(C.EQ24_GRADIENT)
    np.testing.assert_allclose(np.abs(z), [1.65, 1.65, 1.0, 0.22, 0.22], atol=0.01)
    np.testing.assert_allclose(np.abs(np.angle(z[[0, 1, 3, 4]])), [2.42, 2.42, 1.62, 1.62],
                               atol=0.01)


@pytest.mark.parametrize("controls", [("l_theta",), ("l_theta", "T_T")])
def test_lqr_on_printed_eqs_24_25(controls):
    A, B = C.EQ24_GRADIENT, C.EQ25_CONTROL_GRADIENT
    res = C.lqr((A, B), controls=controls, control_names=C.EQ25_CONTROL_NAMES)
    cols = [C.EQ25_CONTROL_NAMES.index(c) for c in controls]
    Bs = B[:, cols]
    P, K = res.riccati, res.gain
    # the DARE residual, written out here independently of the library's formula
    G = np.linalg.inv(np.eye(len(cols)) + Bs.T @ P @ Bs)
    resid = A.T @ P @ A - P - A.T @ P @ Bs @ G @ Bs.T @ P @ A + np.eye(5)
    # SciPy's Schur method: residual ~1e-11 on this O(1–10) pair; 1e-8 leaves room
    assert np.max(np.abs(resid)) < 1e-8 and res.riccati_residual < 1e-8
    np.testing.assert_allclose(K, G @ Bs.T @ P @ A, rtol=1e-10, atol=1e-12)
    # reported closed-loop eigenvalues are those of A − BK (computed here)
    z = np.linalg.eigvals(A - Bs @ K)
    np.testing.assert_allclose(np.sort_complex(res.eigenvalues), np.sort_complex(z),
                               atol=1e-10)
    assert res.stable and np.max(np.abs(z)) < 1.0
    # eigenvectors: columns of A − BK's eigen-decomposition, unit norm, θ_CT part real ≥ 0
    M = A - Bs @ K
    v = res.eigenvectors
    np.testing.assert_allclose(M @ v, v * res.eigenvalues[None, :], atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(v, axis=0), 1.0, atol=1e-12)
    assert np.all(np.abs(v[0].imag) < 1e-12) and np.all(v[0].real >= 0)
    # optimality: the cost of the closed loop from x0 is x0ᵀ P x0 (sum of stage costs)
    x0 = np.array([0.01, -0.02, 0.03, 0.0, 0.01])
    x, cost = x0.copy(), 0.0
    for _ in range(400):
        c = -K @ x
        cost += x @ x + c @ c
        x = M @ x
    np.testing.assert_allclose(cost, x0 @ P @ x0, rtol=1e-9)


def test_lqr_refuses_bad_input():
    A, B = C.EQ24_GRADIENT, C.EQ25_CONTROL_GRADIENT
    with pytest.raises(ValueError, match="B must have shape"):
        C.lqr((A, B[:4]))
    with pytest.raises(ValueError, match="A must be a square"):
        C.lqr((A[:, :4], B))
    with pytest.raises(ValueError, match="R must be positive definite"):
        C.lqr((A, B), R=0.0)
    with pytest.raises(ValueError, match="Q must be a scalar"):
        C.lqr((A, B), Q=np.eye(3))
    # an unstable mode the control cannot reach: not stabilisable
    A2 = np.diag([1.5, 0.5])
    with pytest.raises(ValueError, match="not stabilisable"):
        C.lqr((A2, np.array([[0.0], [1.0]])))


# ------------------------------------------------------------------ the default runner
@pytest.fixture(scope="module")
def runner(default_cycle):
    p = R.default_params()
    model = R.running_model(p)
    return model, p, C.linearise(model, default_cycle, p)


def test_control_derivatives_agree_with_central_differences(runner, default_cycle, stride_fn):
    model, p, lin = runner
    # A from the same pass as B equals the cycle's ∇S (two routes, rounding only)
    np.testing.assert_allclose(lin.A, np.asarray(default_cycle.jacobian), atol=1e-11)
    x = jnp.asarray(lin.state)
    pg = p.replace(gamma=float(default_cycle.gamma))
    h = 1e-5  # central differences: truncation ~h²·S''' ~1e-10, rounding ~1e-16/h ~1e-11
    for j, name in enumerate(lin.control_names):
        up = stride_fn(x, pg.replace(**{name: h})).state
        dn = stride_fn(x, pg.replace(**{name: -h})).state
        fd = (np.asarray(up) - np.asarray(dn)) / (2 * h)
        np.testing.assert_allclose(lin.B[:, j], fd, atol=1e-7 * np.max(np.abs(lin.B)))


@pytest.fixture(scope="module")
def runner_lqr(runner):
    return C.lqr(runner[2], controls=("l_theta",))


def test_runner_lqr_with_l_theta_only(runner, runner_lqr):
    model, p, lin = runner
    res = runner_lqr
    A, B = lin.A, lin.B[:, :1]
    # the open loop: the default biped's totter mode is unstable, its speed mode neutral (1)
    totter = np.asarray(lin.modes.labels) == model.mode_names.index("totter")
    assert np.all(np.abs(np.asarray(lin.modes.eigenvalues)[totter]) > 1.0)
    assert res.unit_open
    # Riccati equation and A − BK, computed here
    P, K = res.riccati, res.gain
    resid = A.T @ P @ A - P - (A.T @ P @ B) @ np.linalg.solve(1.0 + B.T @ P @ B,
                                                              B.T @ P @ A) + np.eye(5)
    assert np.max(np.abs(resid)) < 1e-8 * max(1.0, np.max(np.abs(P)))
    z = np.linalg.eigvals(A - B @ K)
    np.testing.assert_allclose(np.sort_complex(res.eigenvalues), np.sort_complex(z),
                               atol=1e-10)
    # closed loop stable in the linear model, the speed eigenvalue moved off 1
    assert np.max(np.abs(z)) < 1.0 and not res.unit_closed


@pytest.fixture(scope="module")
def totter(runner):
    d, z = C.mode_direction(runner[2], "totter")
    return d


def test_closed_loop_brings_the_runner_back_where_the_open_loop_diverges(runner, runner_lqr,
                                                                         totter):
    model, p, lin = runner
    a = 0.02
    dx = np.stack([a * totter, -a * totter, a * totter, -a * totter])
    opened = C.transient(lin, dx, strides=STRIDES, controls=("l_theta",))
    closed = C.transient(lin, dx, strides=STRIDES, gain=runner_lqr)
    start = np.max(np.abs(dx), axis=1)
    assert np.all(closed.status == Status.OK)
    # closed loop: back on the cycle — |z|max ≈ 0.88 predicts ~0.88^40 ≈ 6e-3 of the start
    end_closed = np.max(np.abs(closed.deviations[:, -1]), axis=1)
    assert np.all(end_closed < 0.02 * start)
    # open loop: the totter oscillation grows (|z| ≈ 1.048: ×6.5 in 40 strides) or stumbles
    end_open = np.max(np.abs(opened.deviations[:, -1]), axis=1)
    grew = np.where(opened.status == Status.OK, end_open > 3.0 * start, True)
    assert np.all(grew)
    # the control applied is −K Δx measured at each take-off
    k = closed.controls[0, :, 0]
    np.testing.assert_allclose(k, -(closed.deviations[0, :-1] @ runner_lqr.gain[0]),
                               atol=1e-14)


def test_transient_departs_from_the_linear_prediction_at_second_order(runner, runner_lqr,
                                                                      totter):
    model, p, lin = runner
    amps = np.array([5e-4, 1e-3, 2e-3, 4e-3])
    closed = C.transient(lin, amps[:, None] * totter, strides=STRIDES, gain=runner_lqr)
    err = closed.linear_error
    slope = np.polyfit(np.log(amps), np.log(err), 1)[0]
    # second order: slope 2; the cubic term and integration noise (~1e-10, far below the
    # smallest error ~1e-6) move it by a few per cent at these amplitudes
    assert abs(slope - 2.0) < 0.1, (slope, err)


def test_transient_refuses_bad_input(runner, runner_lqr):
    model, p, lin = runner
    with pytest.raises(ValueError, match="perturbation must have shape"):
        C.transient(lin, np.zeros(4), strides=3)
    with pytest.raises(ValueError, match="gain must have shape"):
        C.transient(lin, np.zeros(5), strides=3, gain=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="strides must be a positive integer"):
        C.transient(lin, np.zeros(5), strides=0)
    with pytest.raises(ValueError, match="mode must be one of"):
        C.mode_direction(lin, "wobble")
