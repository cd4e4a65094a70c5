"""Least-squares identification through the cycle (:func:`jaxgait.design.identify`), on
McGeer's rimless wheel (``tests/rimless_wheel_example.py``: a stance phase ended by an event,
then an impact) as a gait model with the structure of the running biped: the speed ω (after
impact) pinned, the slope γ solved, and the spoke half-angle α a parameter — and formally the
*control* (``control_names``), so ∇_c S = ∂S/∂α.  The design variables are α and the pinned ω.

Closed forms (energy from θ = −α to +α, then the impact ω → cos 2α ω): the stride
``F(ω; α, γ) = cos 2α √(ω² + 4 sin α sin γ)`` and the cycle's slope
``sin γ* = ω² tan² 2α / (4 sin α)``.  They share no code with the stride, so the quantities
``(∇S, ∇_c S, γ*, ∂S/∂γ)`` at the cycle and *their exact Jacobian* with respect to the design
(second derivatives of F — ∂²F/∂ω∂α, ∂²F/∂α², … — through the cycle that moves with the
design) have an independent reference by ``jax.jacfwd`` of these formulas; central
differences of re-solved cycles are a second one.  One problem (one compilation) serves every
test here: the targets enter on the host.
"""
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, design, gait
from rimless_wheel_example import rimless_wheel_step


class Wheel(eqx.Module):
    alpha: jax.Array
    gamma: jax.Array


class WheelAtSpeed(gait.GaitModel):
    """ω pinned, slope solved; the spoke half-angle is the (formal) control."""

    state_names: ClassVar[tuple] = ("omega",)
    pinned: ClassVar[int] = 0
    pinned_name: ClassVar[str] = "omega"
    pinned_range: ClassVar[tuple] = (0.0, np.inf)
    default_pinned: ClassVar[float] = 1.0
    solved: ClassVar[str] = "gamma"
    param_names: ClassVar[tuple] = ("alpha",)
    control_names: ClassVar[tuple] = ("alpha",)

    def stride(self, x, params):
        w, sol = rimless_wheel_step(x[0], params.alpha, params.gamma)
        return w[None], {"omega_minus": sol.x[1]}, sol.status

    def default_guess(self, params, pinned_value=None):
        return jnp.ones(1), jnp.asarray(0.1)


def _F(omega, alpha, gamma):
    return jnp.cos(2 * alpha) * jnp.sqrt(omega**2 + 4 * jnp.sin(alpha) * jnp.sin(gamma))


def _gamma_star(alpha, omega):
    return jnp.arcsin(omega**2 * jnp.tan(2 * alpha) ** 2 / (4 * jnp.sin(alpha)))


def _closed_form(alpha, omega):
    """(∇S, ∇_c S = ∂F/∂α, γ*, ∂F/∂γ) at the cycle of (α, ω)."""
    g = _gamma_star(alpha, omega)
    dF = jax.grad(_F, argnums=(0, 1, 2))(omega, alpha, g)
    return jnp.stack([dF[0], dF[1], g, dF[2]])


TRUE = np.array([0.3, 0.8])  # (α, ω): γ* ≈ 0.095


@pytest.fixture(scope="module")
def prob():
    model = WheelAtSpeed()
    space = design.DesignSpace(model, Wheel(jnp.asarray(0.4), jnp.asarray(0.0)),
                               {"alpha": (0.1, 0.6), "omega": (0.3, 1.5)})
    return design.IdentificationProblem(
        space, [design.stride_jacobian(model), design.control_jacobian(model),
                design.output("gamma", lambda f: f.sol.solved),
                design.output("dS_dgamma", lambda f: f.dS_dsolved[0])])


def _rounded(q, digits):
    return [[f"{q:.{digits}f}"]]


def test_labels_and_printed_tolerances():
    """Half a unit of the last printed digit; ValueErrors name what is wrong."""
    t = design.printed([["-1.36", "0.002"], ["6.0", "10"]])
    np.testing.assert_array_equal(t.value, [[-1.36, 0.002], [6.0, 10.0]])
    np.testing.assert_allclose(t.tol, [[0.005, 0.0005], [0.05, 0.5]], rtol=1e-12)
    with pytest.raises(ValueError, match="decimal"):
        design.printed(["1.2x"])
    with pytest.raises(ValueError, match="tolerances must be > 0"):
        design.Target(1.0, 0.0)


def test_quantities_and_exact_jacobian_match_closed_form_and_central_differences(prob):
    """Quantities and their Jacobian dq/du with respect to the unconstrained design, at two
    designs, against ``jax.jacfwd`` of the closed forms composed with the box map (tolerance
    1e-9: dopri8 at dt = 0.05 is ~1e-13 from the exact flow, the cycle solved to ~1e-12), and
    against central differences of re-solved cycles' quantities (h = 1e-4 in u: truncation
    ~h² q‴/6 ≲ 1e-8, re-solved cycles' noise ~1e-12/h; tolerance 1e-6)."""
    theta = np.array([TRUE, [0.45, 0.6], TRUE, TRUE])
    u = prob.space.unconstrained(theta)
    g, s = prob.default_guesses(u)
    ev = prob.evaluate(u, g, s)
    assert np.all(ev["status"] == Status.OK)
    space = prob.space

    def ref(u1):
        th = space.values(u1)
        return _closed_form(th[0], th[1])

    assert prob.labels == ("grad_S[omega,omega]", "grad_c_S[omega,alpha]", "gamma", "dS_dgamma")
    for i in range(2):
        np.testing.assert_allclose(ev["q"][i], np.asarray(ref(jnp.asarray(u[i]))), atol=1e-10)
        np.testing.assert_allclose(ev["dq_du"][i],
                                   np.asarray(jax.jacfwd(ref)(jnp.asarray(u[i]))), atol=1e-9)
    h = 1e-4
    eye = np.eye(2)
    pert = np.concatenate([u[0] + h * eye, u[0] - h * eye])
    ev2 = prob.evaluate(pert, np.ones((4, 1)), np.full(4, 0.1))
    assert np.all(ev2["status"] == Status.OK)
    cd = (ev2["q"][:2] - ev2["q"][2:]).T / (2 * h)
    np.testing.assert_allclose(ev["dq_du"][0], cd, atol=1e-6)


def test_recovers_a_known_design_from_its_rounded_gradients(prob, tmp_path):
    """Known answer: the wheel (α, ω) = (0.3, 0.8) from its own ∇S and ∇_c S rounded to two
    decimals (σ = 0.005), four starts perturbed by up to ±30 %.  The exact design lies within
    the rounding, so every start must end with all |r| ≤ 1 and within 3 Gauss–Newton standard
    errors (which follow from σ and the Jacobian) of it; the unfitted γ* is reported (closed
    form at the identified design); the result survives a save/load round trip."""
    q = np.asarray(_closed_form(*TRUE))
    targets = {"grad_S": design.printed(_rounded(q[0], 2)),
               "grad_c_S": design.printed(_rounded(q[1], 2))}
    starts = TRUE * np.array([[1.3, 0.7], [0.75, 1.25], [1.2, 1.3], [0.8, 0.75]])
    res = design.identify(prob, targets, starts=starts, iterations=25, progress=False,
                          history=str(tmp_path / "wheel"))
    assert np.all(res.status == Status.OK)
    assert np.all(res.max_abs_residual() <= 1.0), res.residual
    assert np.all(np.abs(res.theta - TRUE) <= 3 * res.std_error), (res.theta, res.std_error)
    np.testing.assert_allclose(res.q[:, 2], np.asarray(jax.vmap(
        lambda t: _gamma_star(t[0], t[1]))(jnp.asarray(res.theta))), atol=1e-9)
    assert not res.fitted[2] and np.all(res.residual[:, 2] == 0)
    back = design.IdentificationResult.load(str(tmp_path / "wheel"))
    for k in design.IdentificationResult._ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(res, k))
    assert back.labels == res.labels and back.names == res.names
    assert len(res.minima(rtol=0.05)) == 1


def test_unidentifiable_directions_show_as_distinct_minima(prob):
    """With ∇S = cos² 2α alone (three decimals) ω is not identifiable: the starts end at the
    same α but their own ω, reported as distinct minima, each within the printed precision,
    with an infinite (unidentified) standard error of ω."""
    lam = float(np.cos(2 * TRUE[0]) ** 2)
    starts = np.array([[0.25, 0.7], [0.35, 0.9], [0.27, 1.0], [0.32, 0.6]])
    res = design.identify(prob, {"grad_S": design.printed(_rounded(lam, 3))}, starts=starts,
                          iterations=25, progress=False)
    assert np.all(res.status == Status.OK)
    assert np.all(res.max_abs_residual() <= 1.0)
    assert np.all(np.abs(res.theta[:, 0] - TRUE[0]) <= 3 * res.std_error[:, 0])
    assert len(res.minima(rtol=1e-2)) >= 2
    assert np.all(np.isinf(res.std_error[:, 1]))
    sv, vt = res.directions(0)  # the unidentified direction is ω itself
    assert sv[-1] <= 1e-10 * sv[0] and abs(abs(vt[-1, 1]) - 1.0) < 1e-9


def test_a_start_without_a_cycle_carries_no_numbers(prob):
    """Issue 28: a start where the wheel has no cycle (α = 0.55, ω = 1.4: the closed form's
    sin γ* = ω² tan² 2α / (4 sin α) ≈ 3.6 > 1) is carried as a copy of a live lane and
    reported with status −1; none of that copy's numbers are reported as its own (NaN), its
    start is (theta0).  The same 4-start batch as the other tests (one compilation)."""
    assert np.isnan(float(_gamma_star(0.55, 1.4)))  # arcsin of 3.6: no slope has a cycle
    starts = np.array([[0.25, 0.7], [0.35, 0.9], [0.27, 1.0], [0.55, 1.4]])
    q = np.asarray(_closed_form(*TRUE))
    res = design.identify(prob, {"grad_S": design.printed(_rounded(q[0], 2))}, starts=starts,
                          iterations=2, progress=False)
    np.testing.assert_array_equal(res.status, [Status.OK] * 3 + [-1])
    np.testing.assert_array_equal(res.theta0, starts)
    for name in ("theta", "q", "residual", "cost", "std_error", "residual_jacobian", "state",
                 "solved", "jacobian", "dS_dsolved"):
        a = np.asarray(getattr(res, name)).reshape(4, -1)
        assert np.all(np.isnan(a[3])), name
        assert np.all(~np.isnan(a[:3])), name
    assert np.all(np.isnan(res.cost_history[:, 3]))
    assert np.all(np.isfinite(res.cost_history[:, :3]))
    assert res.best() in (0, 1, 2) and res.meta["stop_reason"][3] == "no cycle at the start"


class _NoControls(gait.GaitModel):
    state_names: ClassVar[tuple] = ("omega",)

    def stride(self, x, params):
        return x, {}, jnp.asarray(0, jnp.int32)

    def default_guess(self, params, pinned_value=None):
        return jnp.ones(1), jnp.zeros(())


def test_bad_requests_are_refused(prob):
    with pytest.raises(ValueError, match="unknown quantities"):
        prob.target_vectors({"nope": design.Target(1.0, 0.1)})
    with pytest.raises(ValueError, match="shape"):
        prob.target_vectors({"grad_S": design.Target([1.0, 2.0], 0.1)})
    with pytest.raises(ValueError, match="Target"):
        prob.target_vectors({"grad_S": 1.0})
    with pytest.raises(ValueError, match="no control_names"):
        design.control_jacobian(_NoControls())
    with pytest.raises(ValueError, match="iterations"):
        design.identify(prob, {"grad_S": design.printed([["0.5"]])}, iterations=-1)
