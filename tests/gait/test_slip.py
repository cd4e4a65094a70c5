"""The SLIP runner (:mod:`jaxgait.slip`, the third built-in model: a user's model on the
public gait API) against SciPy.

The tests solve what the README's SLIP example does — ``cycle`` (queue driver, one set),
``batch`` (queue driver, the 4 sets ``sets``) and ``locus`` (``trace_family`` in the
touchdown angle) — on the library's :class:`jaxgait.slip.SlipModel`, and check it against an
independent computation: SciPy ``solve_ivp`` (DOP853, ``rtol = atol = 1e-12``, terminal
events) on the same equations in *Cartesian* coordinates — both flights integrated too, the
foot a fixed point on the ground, the spring force ``k(1 − r)`` along the leg — with the
fixed point of its apex map found by ``brentq``; they add one-by-one solves and the
``while`` driver (each executable compiled once).

Tolerances (measured differences on this machine in brackets):

- the JAX stance is dopri8 at a fixed step 0.02 (≈ 30 steps), SciPy's adaptive at 1e-12; the
  apex map's discretisation error is ~1e-12, amplified in the fixed point by 1/|1 − λ| ≤ 2:
  apex height, take-off state and stance time to 1e-9 [≤ 2.3e-12, 7.1e-12, 2.5e-12];
- the eigenvalue against a five-point central difference (O(h⁴)) of SciPy's map, h = 1e-4 or
  1 % of the apex's height above touchdown (the map has a square-root singularity where they
  meet): truncation ≲ 1e-9 relative, noise ~1e-12/h ≤ 1e-8 relative: 1e-6·max(1, |λ|)
  [≤ 2e-10; 6.4e-8 at λ = −9.8, 1e-4 above touchdown];
- energy: the fixed-step stance conserves ½|v|² + y + ½k(1 − r)² to the method's local error,
  ~1e-12 per step: 1e-9;
- batch against one-by-one and ``while``: the same Newton iterations in different vmapped
  compilations, so equal to rounding: 1e-12;
- the flip of the locus (continuation's test-function zero) against SciPy's (λ = −1 by
  ``brentq`` in α0): dλ/dα0 ≈ −80 turns the FD error in λ (1e-9) into ~1e-11 in α0: 1e-8
  [3.2e-11].
"""
from __future__ import annotations

import ast
import inspect
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import jaxgait
from jaxgait.gait import find_cycle, trace_family

_NS = {}


@pytest.fixture(scope="module")
def slip():
    """What the README's SLIP example computes, on the library's model (once per process)."""
    if not _NS:
        from jaxgait import slip as lib

        model, p = lib.SlipModel(), lib.SlipParams(k=20.0, alpha0=1.15, E=2.0)
        sets = lib.SlipParams(k=np.linspace(18, 24, 4), alpha0=np.linspace(1.13, 1.19, 4),
                              E=2.0)
        _NS.update(model=model, p=p, sets=sets, SlipParams=lib.SlipParams,
                   STANCE=lib.STANCE, OPTIONS=lib.OPTIONS,
                   cycle=find_cycle(model, p), batch=find_cycle(model, sets),
                   locus=trace_family(model, "alpha0", 1.15, 1.19, p))
    return _NS


def test_module_is_a_small_user_model(slip):
    """``jaxgait/slip/_model.py`` is the docs' example of a user's model: small (≈ 60 lines
    of code besides its docstrings and comments) and on public jaxgait names only."""
    from jaxgait.slip import _model

    src = inspect.getsource(_model)
    tree = ast.parse(src)
    doc_lines = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef)) and node.body and \
                isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value,
                                                                   ast.Constant):
            doc = node.body[0]
            doc_lines.update(range(doc.lineno, doc.end_lineno + 1))
    code = [line for i, line in enumerate(src.splitlines(), 1)
            if i not in doc_lines and line.strip() and not line.strip().startswith("#")]
    assert len(code) < 62, len(code)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and "jaxgait" in node.module:
            assert re.fullmatch(r"jaxgait(\.gait|\.hybrid)?", node.module), node.module
            assert all(not a.name.startswith("_") for a in node.names), node.module
        assert not (isinstance(node, ast.ImportFrom) and node.level), "relative import"
    model = slip["model"]
    assert model.pinned is None and model.solved is None and model.state_size == 1


# ------------------------------------------------------------------------- the SciPy reference
TOL = dict(method="DOP853", rtol=1e-12, atol=1e-12)


def _event(fun, direction):
    fun.terminal, fun.direction = True, direction
    return fun


def scipy_stride(y0, k, alpha0, E):
    """Apex → apex in Cartesian coordinates (hip ``(x, y)``, velocity ``(ẋ, ẏ)``): flight until
    ``y`` falls to ``sin α0``, the foot then fixed at ``(x + cos α0, 0)``; stance under gravity
    and the spring force ``k (1 − r)`` along the leg until ``r`` rises to 1; flight until ``ẏ``
    falls to 0.  **Returns** ``(y_apex, take-off (y, ẋ, ẏ), stance time)``."""
    s = np.sin(alpha0)
    flight = lambda t, u: [u[2], u[3], 0.0, -1.0]  # noqa: E731
    down = solve_ivp(flight, (0, 10), [0.0, y0, np.sqrt(2 * (E - y0)), 0.0],
                     events=[_event(lambda t, u: u[1] - s, -1)], **TOL)
    assert down.status == 1, "no touchdown"
    td = down.y_events[0][0]
    foot = td[0] + np.cos(alpha0)

    def stance(t, u):
        dx, dy = u[0] - foot, u[1]
        r = np.hypot(dx, dy)
        f = k * (1 - r) / r
        return [u[2], u[3], f * dx, f * dy - 1.0]

    st = solve_ivp(stance, (0, 10), td, events=[
        _event(lambda t, u: np.hypot(u[0] - foot, u[1]) - 1, 1),
        _event(lambda t, u: u[1], -1)], **TOL)
    assert st.status == 1 and len(st.t_events[0]) == 1, "no take-off"
    to = st.y_events[0][0]
    up = solve_ivp(flight, (0, 10), to, events=[_event(lambda t, u: u[3], -1)], **TOL)
    assert up.status == 1, "no apex"
    return up.y_events[0][0][1], to[1:], st.t_events[0][0]


def scipy_map(y0, k, alpha0, E):
    return scipy_stride(y0, k, alpha0, E)[0]


def scipy_cycle(k, alpha0, E, near, width=3e-3):
    """SciPy's fixed point in ``[near − width, near + width]`` (the bracket must change sign:
    a JAX cycle off by more than ``width`` fails here; narrower near touchdown height) and
    ``λ = dy'/dy`` there by a central difference."""
    g = lambda y: scipy_map(y, k, alpha0, E) - y  # noqa: E731
    width = min(width, 0.5 * (near - np.sin(alpha0)))  # the apex stays above touchdown
    lo, hi = near - width, near + width
    assert g(lo) * g(hi) < 0, f"no SciPy fixed point within {width} of {near}"
    y = brentq(g, lo, hi, xtol=1e-14, rtol=1e-15)
    # five-point central difference, O(h⁴); the map has a square-root singularity where the
    # apex sinks to touchdown height, so h shrinks with the gap
    h = min(1e-4, 0.01 * (y - np.sin(alpha0)))
    f = [scipy_map(y + j * h, k, alpha0, E) for j in (-2, -1, 1, 2)]
    return y, (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)


@pytest.fixture(scope="module")
def batch_sets(slip):
    """The example's batch parameters ``sets`` and its sets one by one."""
    sets, n = slip["sets"], slip["batch"].state.shape[0]
    return sets, [slip["SlipParams"](*(float(np.broadcast_to(np.asarray(a, float), (n,))[i])
                                      for a in sets)) for i in range(n)]


# ----------------------------------------------------------------------------------- the tests
def test_cycle_matches_scipy(slip, batch_sets):
    """(a) the steady cycle (apex height, take-off state, stance time) of the example's single
    set and its 4 batch sets against SciPy's fixed point; (b) the eigenvalue against a
    five-point central difference of SciPy's apex map."""
    cases = [(slip["p"], slip["cycle"])]
    _, sets = batch_sets
    cases += [(q, jax.tree.map(lambda a, i=i: a[i], slip["batch"])) for i, q in enumerate(sets)]
    for q, sol in cases:
        assert int(sol.status) == 0, jaxgait.status_word(sol.status)
        y = float(sol.state[0])
        y_ref, lam_ref = scipy_cycle(q.k, q.alpha0, q.E, y)
        _, to_ref, t_ref = scipy_stride(y_ref, q.k, q.alpha0, q.E)
        assert abs(y - y_ref) < 1e-9, (q, y, y_ref)
        np.testing.assert_allclose(np.asarray(sol.stride["takeoff"]), to_ref, rtol=0, atol=1e-9)
        assert abs(float(sol.stride["t_stance"]) - t_ref) < 1e-9
        lam = complex(sol.modes.eigenvalues[0])
        assert lam.imag == 0 and abs(lam.real - lam_ref) < 1e-6, (q, lam, lam_ref)
        # ∇S of the layer is the map's derivative, not something else of size 1
        assert abs(float(sol.jacobian[0, 0]) - lam.real) < 1e-14
    # the README's headline numbers (its short version of this model)
    assert abs(float(slip["cycle"].state[0]) - 0.935733) < 1e-6
    assert abs(float(slip["cycle"].modes.eigenvalues[0].real) - 0.3522) < 1e-4


def test_energy_is_conserved(slip):
    """(c) ½|v|² + y + ½k(1 − r)² stays E along the stance (recorded at every step) and at
    take-off; so the next apex (y', ẋ' = take-off ẋ) is at energy E too."""
    p, sol = slip["p"], slip["cycle"]
    y, phi = float(sol.state[0]), p.alpha0 - np.pi / 2
    vx, vy = np.sqrt(2 * (p.E - y)), -np.sqrt(2 * (y - np.sin(p.alpha0)))
    s, c = np.sin(phi), np.cos(phi)
    u0 = jnp.array([1.0, phi, vx * s + vy * c, vx * c - vy * s])  # polar, about the foot
    pj = jax.tree.map(jnp.asarray, p)
    traj = jax.jit(lambda u, q: jaxgait.hybrid.integrate_phase(
        slip["STANCE"], u, q, slip["OPTIONS"], record=True))(u0, pj)
    xs = np.asarray(traj.xs)
    xs = xs[np.all(np.isfinite(xs), axis=1)]
    assert len(xs) > 10 and int(traj.solution.status) == 0 and int(traj.solution.event) == 0
    r, ph, dr, dph = xs.T
    energy = 0.5 * (dr ** 2 + (r * dph) ** 2) + r * np.cos(ph) + 0.5 * p.k * (1 - r) ** 2
    assert np.max(np.abs(energy - p.E)) < 1e-9, np.max(np.abs(energy - p.E))
    assert np.min(r) < 0.95  # a real compression, not a trivial check
    y_to, vx_to, vy_to = np.asarray(sol.stride["takeoff"])
    assert abs(0.5 * (vx_to ** 2 + vy_to ** 2) + y_to - p.E) < 1e-9
    assert abs(0.5 * vx_to ** 2 + float(sol.state[0]) - p.E) < 1e-9  # the apex it maps to


def test_batch_queue_equals_one_by_one_and_while(slip, batch_sets):
    """(d) the example's 4-set batch through the work queue equals the 4 sets solved one by
    one (queue, unbatched) and the batch through the ``while`` driver."""
    params, sets = batch_sets
    model, batch = slip["model"], slip["batch"]
    singles = [find_cycle(model, q) for q in sets]
    whole = find_cycle(model, params, driver="while")
    for other in (jax.tree.map(lambda *a: jnp.stack(a), *singles), whole):
        assert np.all(np.asarray(other.status) == 0)
        np.testing.assert_allclose(np.asarray(other.state), np.asarray(batch.state),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(other.modes.eigenvalues),
                                   np.asarray(batch.modes.eigenvalues), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(np.asarray(other.iterations), np.asarray(batch.iterations))
    # distinct sets: the comparison is not of one cycle with itself
    assert np.ptp(np.asarray(batch.state[:, 0])) > 1e-2


def test_root_locus_matches_scipy(slip):
    """(e) the example's root locus in the touchdown angle (``trace_family``): cycles and
    eigenvalues at points along it against SciPy, and its flip (λ = −1) against SciPy's."""
    p, locus = slip["p"], slip["locus"]
    a = np.asarray(locus.p)
    assert a[0] == pytest.approx(p.alpha0) and np.all(np.diff(a) > 0)
    assert locus.end == "reached the end of the range" and a[-1] == pytest.approx(1.19)
    lam = np.asarray(locus.eigenvalues)[:, 0]
    assert np.all(lam.imag == 0) and lam[0].real > 0 and lam[-1].real < -1
    for i in (len(a) // 3, 2 * len(a) // 3, len(a) - 1):
        y_ref, lam_ref = scipy_cycle(p.k, a[i], p.E, float(locus.states[i, 0]))
        assert abs(float(locus.states[i, 0]) - y_ref) < 1e-9
        assert abs(lam[i].real - lam_ref) < 1e-6 * max(1.0, abs(lam_ref))
    flips = [sp.p for sp in locus.branch.special_points if sp.kind == "flip"]
    assert len(flips) == 1

    def lam_plus_one(alpha0):
        y0 = float(np.interp(alpha0, a, np.asarray(locus.states[:, 0])))
        return scipy_cycle(p.k, alpha0, p.E, y0)[1] + 1.0

    flip_ref = brentq(lam_plus_one, flips[0] - 2e-3, flips[0] + 2e-3, xtol=1e-11)
    assert abs(flips[0] - flip_ref) < 1e-8, (flips[0], flip_ref)


def test_failures_carry_statuses(slip):
    """The model's failure statuses come through the layer (a first stride that fails ends the
    solve with that stride's status): apex below the touchdown height; a stiff leg at a steep
    angle, slowly, bounces the runner back; a soft leg at a shallow angle lets the hip reach
    the ground; a very soft leg takes off moving down.  (One batch of 4: the executables of
    the example's batch.)"""
    model, q = slip["model"], slip["SlipParams"]
    params = q(k=np.array([20.0, 30.0, 5.0, 2.0]), alpha0=np.array([1.15, 1.3, 0.6, 1.15]),
               E=np.array([2.0, 1.1, 3.0, 2.0]))
    guess = np.array([[np.sin(1.15) - 0.01], [1.095], [1.0], [0.95]])
    sol = find_cycle(model, params, guess=guess)
    assert jaxgait.status_words(sol.status) == ["no touchdown", "backwards", "fell", "no apex"]
    assert [jaxgait.status_kind(s) for s in sol.status] == ["fatal"] * 4
    with pytest.raises(ValueError, match="alpha0"):
        find_cycle(model, slip["p"]._replace(alpha0=2.0))
