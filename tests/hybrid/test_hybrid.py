"""The model-agnostic hybrid layer (item 10): events, exact event sensitivities, statuses,
vmap, and a cross-check against diffrax on the running biped's flight phase."""
from __future__ import annotations

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxgait  # noqa: F401
from jaxgait import Status
from jaxgait.hybrid import Phase, PhaseOptions, integrate_phase
from jaxgait.running import _dynamics as dyn
from jaxgait.running import _stride as st
from jaxgait.running import default_params


#: These tests found a bug in ``_locate`` (a converged root was bisected away because the bracket
#: check used non-strict inequalities); it is fixed, and the tests below guard against it.


# ------------------------------------------------------------------ falling / bouncing ball
def ball_field(x, g):
    return jnp.stack([x[1], -g * jnp.ones_like(x[0])])


def ball_guard(x, g):
    return jnp.stack([x[0]])  # height, downward crossing


BALL = Phase(ball_field, ball_guard, (-1,), "ball")
#: RK4 integrates the quadratic trajectory exactly, so the located event is exact up to
#: rounding and the Newton location (4 iterations on a quadratic: converged to ~1e-16).
BALL_OPTS = PhaseOptions(dt=0.1, max_time=10.0, tableau="rk4")


def fall_time(h, v, g):
    return (v + np.sqrt(v**2 + 2 * g * h)) / g


@pytest.fixture(scope="module")
def ball():
    run = jax.jit(lambda x, g: integrate_phase(BALL, x, g, BALL_OPTS))

    def outputs(x, g):
        s = integrate_phase(BALL, x, g, BALL_OPTS)
        return s.t, s.x

    jac = jax.jit(jax.jacfwd(outputs, argnums=(0, 1)))
    return run, jac


@pytest.mark.parametrize("h, v, g", [pytest.param(1.0, 0.0, 1.0),
                                     (2.3, 1.7, 1.0), (0.4, -0.9, 9.81), (1.0, 3.0, 2.0)])
def test_falling_ball_event_time_and_state(ball, h, v, g):
    run, _ = ball
    s = run(jnp.array([h, v]), g)
    t = fall_time(h, v, g)
    assert int(s.status) == Status.OK and int(s.event) == 0
    np.testing.assert_allclose(float(s.t), t, rtol=1e-13)
    np.testing.assert_allclose(np.asarray(s.x), [0.0, v - g * t], atol=1e-12)
    assert int(s.num_steps) == int(t // BALL_OPTS.dt)


@pytest.mark.parametrize("h, v, g", [pytest.param(1.0, 0.0, 1.0),
                                     (2.3, 1.7, 1.0), (0.4, -0.9, 9.81)])
def test_falling_ball_exact_event_sensitivities(ball, h, v, g):
    """d t*/d(h, v, g) and d x*/d(h, v, g) from jacfwd vs the analytic formulas:
    t* = (v + D)/g, D = √(v² + 2gh);  ∂t*/∂h = 1/D, ∂t*/∂v = (1 + v/D)/g,
    ∂t*/∂g = h/(g D) − t*/g;  v* = v − g t* = −D: ∂v*/∂h = −g/D, ∂v*/∂v = −v/D,
    ∂v*/∂g = −h/D;  h* ≡ 0."""
    _, jac = ball
    (dt_dx, dt_dg), (dx_dx, dx_dg) = jac(jnp.array([h, v]), g)
    D = np.sqrt(v**2 + 2 * g * h)
    t = (v + D) / g
    np.testing.assert_allclose(np.asarray(dt_dx), [1 / D, (1 + v / D) / g], rtol=1e-12)
    np.testing.assert_allclose(float(dt_dg), h / (g * D) - t / g, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(dx_dx), [[0.0, 0.0], [-g / D, -v / D]], atol=1e-12)
    np.testing.assert_allclose(np.asarray(dx_dg), [0.0, -h / D], atol=1e-12)


@pytest.mark.parametrize("h, v", [(1.0, 0.0), (2.3, 1.7), (0.4, -0.9)])
def test_falling_ball_exact_second_order_event_sensitivities(h, v):
    """Second derivatives (jacfwd∘jacfwd, as derivatives of ∇S with respect to a design
    need) against the analytic ones, g = 1, D = √(v² + 2h): t* = v + D gives
    ∂²t*/∂h² = −1/D³, ∂²t*/∂h∂v = −v/D³, ∂²t*/∂v² = 2h/D³; v* = −D gives
    ∂²v*/∂h² = 1/D³, ∂²v*/∂h∂v = v/D³, ∂²v*/∂v² = −2h/D³.  The guard is quadratic along a
    step (G_σσ = −g ≠ 0): an event correction exact only to first order misses these
    terms (measured: errors of order 1)."""

    def out(x):
        s = integrate_phase(BALL, x, 1.0, BALL_OPTS)
        return jnp.stack([s.t, s.x[1]])

    H = np.asarray(jax.jit(jax.jacfwd(jax.jacfwd(out)))(jnp.array([h, v])))
    D3 = np.sqrt(v**2 + 2 * h) ** 3
    np.testing.assert_allclose(H[0], [[-1 / D3, -v / D3], [-v / D3, 2 * h / D3]], atol=1e-11)
    np.testing.assert_allclose(H[1], [[1 / D3, v / D3], [v / D3, -2 * h / D3]], atol=1e-11)


def test_event_locator_keeps_a_converged_root():
    """The minimal demonstration: a ball dropped from h = 1 (g = 1) hits at √2, and RK4 is
    exact for it, so for *every* number of event iterations the located time must be √2 to
    rounding.  Observed: 1e-15 (1 and 2 iterations), 1.6e-8 (4, the default), 6e-11 (8)."""
    errs = {}
    for it in (1, 2, 3, 4, 6, 8, 16):
        opts = PhaseOptions(dt=0.1, max_time=10.0, tableau="rk4", event_iterations=it)
        s = jax.jit(lambda x: integrate_phase(BALL, x, 1.0, opts))(jnp.array([1.0, 0.0]))
        errs[it] = abs(float(s.t) - np.sqrt(2.0))
    assert max(errs.values()) < 1e-13, errs


def test_guard_that_dips_through_zero_early_in_a_step():
    """A guard that crosses zero early in a step and turns back up, still negative at the
    step's end (``y = y0 + v0 t + a t²/2`` with roots t1 = 0.012 inside the first step of
    h = 0.1 and t2 = 0.12 beyond it).  The secant through the step's end values puts the
    root at 0.045 and a bracketed Newton from there needs bisections; the Hermite cubic
    from the end values and rates is exact for this quadratic, so 3 Newton iterations give
    the root to rounding (from the secant start, 3 iterations left an error of 2e-9).
    RK4 integrates the quadratic exactly, so the reference is the analytic root and its
    sensitivities dt1/dy0 = −1/ẏ(t1), dt1/dv0 = −t1/ẏ(t1)."""
    a, t1, t2 = 20.0, 0.012, 0.12
    v0, y0 = -a * (t1 + t2) / 2, a * t1 * t2 / 2
    field = lambda x, acc: jnp.stack([x[1], acc * jnp.ones_like(x[0])])  # noqa: E731
    phase = Phase(field, lambda x, acc: jnp.stack([x[0]]), (-1,), "dip")
    opts = PhaseOptions(dt=0.1, max_time=1.0, tableau="rk4", event_iterations=3)

    def event_time(x):
        return integrate_phase(phase, x, a, opts).t

    x0 = jnp.array([y0, v0])
    sol = integrate_phase(phase, x0, a, opts)
    assert int(sol.status) == Status.OK and int(sol.num_steps) == 0
    assert abs(float(sol.t) - t1) < 1e-14
    ydot = v0 + a * t1
    np.testing.assert_allclose(np.asarray(jax.jacfwd(event_time)(x0)),
                               [-1.0 / ydot, -t1 / ydot], rtol=1e-12)


def test_guard_starting_at_zero_does_not_fire(ball):
    """Thrown up from the ground (h = 0, guard = 0 at t = 0): the event is the landing at
    2v/g, not t = 0.  Dropped from the ground moving down, the guard never crosses from the
    'before' side: NO_EVENT."""
    run, _ = ball
    s = run(jnp.array([0.0, 2.0]), 1.0)
    assert int(s.status) == Status.OK
    np.testing.assert_allclose(float(s.t), 4.0, rtol=1e-13)
    s = run(jnp.array([0.0, -1.0]), 1.0)
    assert int(s.status) == Status.NO_EVENT and int(s.event) == -1


def test_bouncing_ball_event_times_and_sensitivities():
    """A bouncing ball (reset v → −e v) composed from phases in a lax.fori_loop: n-th impact
    time t_n = t_1 + Σ_{k=1}^{n−1} 2 eᵏ u/g (t_1 = √(2h/g), u = √(2gh)), and its derivatives
    with respect to h and e (through every event and reset)."""
    g = 1.0

    def bounces(h, e, n=4):
        def body(_, c):
            x, t = c
            s = integrate_phase(BALL, x, g, BALL_OPTS)
            return jnp.stack([s.x[0], -e * s.x[1]]), t + s.t

        _, t = jax.lax.fori_loop(0, n, body, (jnp.stack([h, 0.0 * h]), 0.0 * h))
        return t

    def exact(h, e, n=4):
        u = np.sqrt(2 * g * h)
        return np.sqrt(2 * h / g) + sum(2 * e**k * u / g for k in range(1, n))

    val_and_jac = jax.jit(lambda h, e: (bounces(h, e), jax.jacfwd(bounces, argnums=(0, 1))(h, e)))
    for h, e in ((1.0, 0.8), (0.5, 0.5)):
        t, (dh, de) = val_and_jac(h, e)
        np.testing.assert_allclose(float(t), exact(h, e), rtol=1e-12)
        eps = 1e-6  # the exact formula is smooth: its central differences are accurate to ~1e-11
        np.testing.assert_allclose(float(dh), (exact(h + eps, e) - exact(h - eps, e)) / (2 * eps),
                                   rtol=1e-8)
        np.testing.assert_allclose(float(de), (exact(h, e + eps) - exact(h, e - eps)) / (2 * eps),
                                   rtol=1e-8)


def test_vmap_equals_loop(ball):
    run, _ = ball
    xs = jnp.array([[1.0, 0.0], [2.0, 1.0], [0.3, -2.0], [5.0, 0.5], [0.0, -1.0]])
    gs = jnp.array([1.0, 2.0, 9.81, 0.3, 1.0])
    batch = jax.jit(jax.vmap(lambda x, g: integrate_phase(BALL, x, g, BALL_OPTS)))(xs, gs)
    for i in range(xs.shape[0]):
        single = run(xs[i], gs[i])
        for a, b in zip(jax.tree.leaves(single), jax.tree.leaves(batch)):
            np.testing.assert_allclose(np.asarray(b)[i], np.asarray(a), rtol=1e-14, atol=1e-15)
    # the lanes have different outcomes: the last never fires
    assert np.asarray(batch.status).tolist() == [0, 0, 0, 0, int(Status.NO_EVENT)]


def test_no_event_when_max_time_too_short():
    opts = PhaseOptions(dt=0.1, max_time=1.0, tableau="rk4")
    s = jax.jit(lambda x: integrate_phase(BALL, x, 1.0, opts))(jnp.array([2.0, 0.0]))
    assert int(s.status) == Status.NO_EVENT and int(s.event) == -1
    assert float(s.t) == pytest.approx(1.0) and int(s.num_steps) == 10
    np.testing.assert_allclose(np.asarray(s.x), [2.0 - 0.5, -1.0], atol=1e-13)  # state at t = 1


def test_traced_max_time_caps_each_lane():
    """A traced per-lane cap: 0 takes no step, a cap before the event stops there (state =
    the free fall at the cap's last whole step), a cap after it changes nothing."""
    xs = jnp.array([[2.0, 0.0]] * 3)
    t_fall = fall_time(2.0, 0.0, 1.0)  # 2.0
    caps = jnp.array([0.0, 1.0, 3.0])
    capped = jax.jit(jax.vmap(lambda x, c: integrate_phase(BALL, x, 1.0, BALL_OPTS,
                                                            max_time=c)))(xs, caps)
    free = jax.jit(lambda x: integrate_phase(BALL, x, 1.0, BALL_OPTS))(xs[0])
    assert np.asarray(capped.status).tolist() == [Status.NO_EVENT, Status.NO_EVENT, Status.OK]
    assert np.asarray(capped.num_steps).tolist() == [0, 10, int(free.num_steps)]
    np.testing.assert_allclose(np.asarray(capped.x[1]), [2.0 - 0.5, -1.0], atol=1e-13)
    np.testing.assert_allclose(float(capped.t[2]), t_fall, rtol=1e-13)
    # (vmapped vs unbatched: equal up to rounding of the located zero, ~1e-33 here)
    np.testing.assert_allclose(np.asarray(capped.x[2]), np.asarray(free.x), atol=1e-15)


def test_step_budget_pauses_and_resumes_exactly():
    """A step budget pauses the phase (status RUNNING, t = budget·dt, the analytic free fall
    there); resuming from the paused state with the rest of the time cap gives the one-shot
    event time and state, and the forward-mode derivative of the event time w.r.t. the
    initial height through the pause equals the one-shot one (analytic: dt*/dh = 1/(g t*))."""
    opts = BALL_OPTS

    def resumed(h):
        x0 = jnp.stack([h, 0.0])
        a = integrate_phase(BALL, x0, 1.0, opts, max_time=opts.max_time, max_steps=7)
        b = integrate_phase(BALL, a.x, 1.0, opts, max_time=opts.max_time - a.t, max_steps=100)
        return a, b

    a, b = jax.jit(resumed)(2.0)
    assert int(a.status) == Status.RUNNING and int(a.num_steps) == 7
    np.testing.assert_allclose(float(a.t), 0.7, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(a.x), [2.0 - 0.5 * 0.7**2, -0.7], atol=1e-13)
    one = jax.jit(lambda h: integrate_phase(BALL, jnp.stack([h, 0.0]), 1.0, opts))(2.0)
    assert int(b.status) == Status.OK
    np.testing.assert_allclose(float(a.t + b.t), float(one.t), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(b.x), np.asarray(one.x), atol=1e-14)
    dt_dh = jax.jacfwd(lambda h: (lambda a, b: a.t + b.t)(*resumed(h)))(2.0)
    np.testing.assert_allclose(float(dt_dh), 1.0 / fall_time(2.0, 0.0, 1.0), rtol=1e-12)
    # a budget that outlasts the cap still ends with NO_EVENT, not RUNNING
    c = jax.jit(lambda x: integrate_phase(BALL, x, 1.0, opts, max_time=1.0, max_steps=50))(
        jnp.array([2.0, 0.0]))
    assert int(c.status) == Status.NO_EVENT


def test_traced_step_per_lane():
    """``dt`` passed traced (one per lane under ``vmap``) gives what the static
    ``PhaseOptions(dt=…)`` gives, lane by lane (same arithmetic: to rounding), and the step
    count follows ``max_time / dt``: RK4 integrates the free fall exactly, so every lane's
    event time is the analytic √(2h/g) whatever its step, with ⌊t*/dt⌋ full steps."""
    dts = np.array([0.1, 0.05, 0.3])
    x0 = jnp.array([1.7, 0.0])  # t* = √3.4 ≈ 1.844: no lane's step lands on it
    lanes = jax.jit(jax.vmap(lambda h: integrate_phase(BALL, x0, 1.0, BALL_OPTS, dt=h)))(dts)
    t_star = fall_time(1.7, 0.0, 1.0)
    for i, h in enumerate(dts):
        one = integrate_phase(BALL, x0, 1.0, PhaseOptions(dt=float(h), max_time=10.0,
                                                          tableau="rk4"))
        np.testing.assert_allclose(float(lanes.t[i]), float(one.t), rtol=1e-14)
        np.testing.assert_allclose(float(lanes.t[i]), t_star, rtol=1e-12)
        assert int(lanes.num_steps[i]) == int(one.num_steps) == int(t_star // h)
    capped = jax.jit(lambda h: integrate_phase(BALL, x0, 1.0, BALL_OPTS, dt=h,
                                               max_time=1.0))(0.3)
    assert int(capped.status) == Status.NO_EVENT and int(capped.num_steps) == 4  # ⌈1/0.3⌉
    with pytest.raises(ValueError, match="record"):
        integrate_phase(BALL, x0, 1.0, BALL_OPTS, dt=0.1, record=True)


def test_quadrature_entries_skip_the_stages():
    """A state entry declared a quadrature (``dynamic_size``) is integrated from its rates
    alone.  The free fall's ∫ y dt = h t − g t³/6 is exact under RK4 (the stage heights are
    exact and RK4 integrates a cubic exactly, like Simpson's rule), at the event too; and the
    quadrature path gives what integrating the same entry as an ordinary state gives (to
    rounding), with stages in a scan or unrolled."""
    field = lambda x, g: jnp.stack([x[1], -g, x[0]])  # noqa: E731
    guard = lambda x, g: jnp.stack([x[0]])  # noqa: E731
    x0 = jnp.array([1.7, 0.0, 0.0])
    t_star = fall_time(1.7, 0.0, 1.0)
    for scan in (True, False):
        opts = PhaseOptions(dt=0.1, max_time=10.0, tableau="rk4", scan_stages=scan)
        quad = integrate_phase(Phase(field, guard, (-1,), "ball", dynamic_size=2), x0, 1.0, opts)
        plain = integrate_phase(Phase(field, guard, (-1,), "ball"), x0, 1.0, opts)
        np.testing.assert_allclose(float(quad.x[2]), 1.7 * t_star - t_star**3 / 6, rtol=1e-12)
        np.testing.assert_allclose(np.asarray(quad.x), np.asarray(plain.x), rtol=0, atol=1e-14)
        np.testing.assert_allclose(float(quad.t), float(plain.t), rtol=1e-15)


def test_nonfinite_status():
    blow = Phase(lambda x, a: jnp.stack([x[0] ** 2, 0.0 * x[1]]), lambda x, a: jnp.stack([x[1]]),
                 (-1,), "blow-up")
    opts = PhaseOptions(dt=0.1, max_time=10.0, tableau="rk4")
    s = jax.jit(lambda x: integrate_phase(blow, x, None, opts))(jnp.array([1.0, 1.0]))
    assert int(s.status) == Status.NONFINITE  # x' = x² blows up at t = 1
    s = jax.jit(lambda x: integrate_phase(BALL, x, 1.0, opts))(jnp.array([jnp.nan, 0.0]))
    assert int(s.status) == Status.NONFINITE


def test_bad_phase_and_options_raise():
    with pytest.raises(ValueError, match="guards"):
        integrate_phase(Phase(ball_field, ball_guard, (-1, -1), "bad"), jnp.array([1.0, 0.0]),
                        1.0, BALL_OPTS)
    with pytest.raises(ValueError, match="dt"):
        PhaseOptions(dt=0.0)
    with pytest.raises(ValueError, match="max_time"):
        PhaseOptions(dt=0.1, max_time=0.05)
    with pytest.raises(ValueError, match="tableau"):
        PhaseOptions(tableau="euler")
    with pytest.raises(ValueError, match="event_iterations"):
        PhaseOptions(event_iterations=0)


def test_two_guards_first_crossing_wins():
    """Two guards crossing in the same step: the earlier one is reported."""
    ph = Phase(ball_field, lambda x, g: jnp.stack([x[0] - 0.5, x[0]]), (-1, -1), "two")
    opts = PhaseOptions(dt=2.0, max_time=10.0, tableau="rk4")  # one step covers both
    s = jax.jit(lambda x: integrate_phase(ph, x, 1.0, opts))(jnp.array([1.0, 0.0]))
    assert int(s.event) == 0
    np.testing.assert_allclose(float(s.t), 1.0, rtol=1e-12)  # h = 1 − t²/2 = 0.5


# ------------------------------------------------------------------ harmonic oscillator
def test_oscillator_event_sensitivities():
    """x'' = −x, downward zero crossing: t* = φ + π/2 with φ = atan2(v0, x0), state (0, −A),
    A = √(x0² + v0²).  Here the integrator is not exact (dopri8, dt 0.1: error ~1e-12), so
    this checks that the derivatives of the discrete map (event-time sensitivity via the IFT
    correction) converge to the exact ones: ∂t*/∂(x0, v0) = (−v0, x0)/A²,
    ∂v*/∂(x0, v0) = −(x0, v0)/A, ∂x* = 0."""
    ph = Phase(lambda x, a: jnp.stack([x[1], -x[0]]), lambda x, a: jnp.stack([x[0]]), (-1,), "sho")
    opts = PhaseOptions(dt=0.1, max_time=10.0, tableau="dopri8")

    def out(x):
        s = integrate_phase(ph, x, None, opts)
        return jnp.concatenate([s.t[None], s.x])

    f = jax.jit(lambda x: (out(x), jax.jacfwd(out)(x)))
    for x0, v0 in ((1.0, 0.5), (0.3, -2.0), (2.0, 1.0)):
        val, J = f(jnp.array([x0, v0]))
        A2 = x0**2 + v0**2
        A = np.sqrt(A2)
        t = np.arctan2(v0, x0) + np.pi / 2
        np.testing.assert_allclose(np.asarray(val), [t, 0.0, -A], atol=1e-10)
        np.testing.assert_allclose(np.asarray(J), [[-v0 / A2, x0 / A2], [0.0, 0.0],
                                                   [-x0 / A, -v0 / A]], atol=1e-9)


# ------------------------------------------------------------------ diffrax cross-check
def _flight_initial_state():
    p = default_params()
    x = jnp.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])  # the default cycle's take-off
    return st.stance_to_flight(st.takeoff_to_stance(x, p), p), p


def _diffrax_flight(xf0, p):
    """diffrax reference: adaptive Dopri8 at rtol = atol = 1e-14, event = swing-foot strike,
    root found by Newton to 1e-14, forward-mode differentiable.  (Its forward-mode Jacobian
    converges only like the tolerance: measured max deviation from the library 8e-7, 4e-8,
    1e-8, 2e-10 at rtol = 1e-10, 1e-12, 1e-13, 1e-14 — hence the very tight setting.)"""
    term = diffrax.ODETerm(lambda t, y, args: dyn.flight_vector_field(y, args))
    event = diffrax.Event(lambda t, y, args, **kw: dyn.swing_foot_height(y, args),
                          root_finder=optx.Newton(rtol=1e-14, atol=1e-14), direction=False)
    sol = diffrax.diffeqsolve(term, diffrax.Dopri8(), t0=0.0, t1=6.0, dt0=0.01, y0=xf0, args=p,
                              stepsize_controller=diffrax.PIDController(rtol=1e-14, atol=1e-14),
                              event=event, adjoint=diffrax.ForwardMode(), max_steps=100000,
                              saveat=diffrax.SaveAt(t1=True))
    return jnp.concatenate([sol.ts[-1:], sol.ys[-1]])


def _jaxgait_flight(xf0, p):
    s = integrate_phase(st.FLIGHT, xf0, p, st.DEFAULT_OPTIONS.flight)
    return jnp.concatenate([s.t[None], s.x[:8]])


def test_flight_phase_matches_diffrax():
    """Event time and state at foot strike, and their jacfwd derivatives w.r.t. the initial
    flight state, from the library's default flight options (fixed-step dopri8 + located event) vs
    diffrax (adaptive, tight).  Measured: values agree to 1.4e-11, derivatives to 2e-10; the
    tolerances (1e-9 values, 1e-8 derivatives — the brief's ~1e-9) keep a factor ≥ 50."""
    xf0, p = _flight_initial_state()
    ref_fn = jax.jit(lambda x: (_diffrax_flight(x, p), jax.jacfwd(_diffrax_flight)(x, p)))
    lib_fn = jax.jit(lambda x: (_jaxgait_flight(x, p), jax.jacfwd(_jaxgait_flight)(x, p)))
    ref, ref_j = ref_fn(xf0)
    lib, lib_j = lib_fn(xf0)
    np.testing.assert_allclose(np.asarray(lib), np.asarray(ref), atol=1e-9, rtol=0)
    assert abs(float(dyn.swing_foot_height(ref[1:], p))) < 1e-12
    np.testing.assert_allclose(np.asarray(lib_j), np.asarray(ref_j), atol=1e-8, rtol=0)
    # the event-time row is non-trivial (sensitivity to every initial coordinate but y_H)
    assert np.sum(np.abs(np.asarray(ref_j)[0]) > 1e-3) >= 5
