"""The work-queue driver behind ``find_cycle``: worker threads, lanes handed from finished
problems to new ones, interruption, warm starts from converged neighbours.

Independent yardsticks: ``jit(solve_cycle)`` per element (the same Newton iteration as one
``lax.while_loop``, no queue), the same batch solved with one worker, and a cold start.
All batches here use ``chunk_size=2`` so that one compiled Newton step (2 lanes) serves them
all, the same one as the session's ``conservative_cycles`` fixture (4 sets, 2 workers).
"""
from __future__ import annotations

import numpy as np
import pytest

import jaxgait
from jaxgait import running as R
from jaxgait.gait import _queue
from jaxgait.running import StrideOptions

from running_helpers import stack_params

#: a K_hip sweep of the default biped plus two sets that fail (stiff hip: Newton leaves the
#: half-scissor basin; a leg too soft to bounce), so finished lanes leave at different times
SWEEP = [{"K_hip": k} for k in (0.16, 0.18, 0.2, 0.22, 0.24, 0.26)] + [
    {"K_hip": 3.0}, {"K_leg": 0.5}]


def _solve(params, **kw):
    return R.find_cycle(params, 0.45, chunk_size=2, progress=False, **kw)


@pytest.fixture(scope="module")
def sweep():
    params = stack_params(SWEEP)
    return params, _solve(params, workers=2)


def test_queue_has_successes_and_failures(sweep):
    _, sol = sweep
    status = np.asarray(sol.status)
    assert (status[:6] == 0).all(), jaxgait.status_words(status)
    assert (status[6:] != 0).all(), jaxgait.status_words(status)


def test_one_worker_gives_the_same_cycles(sweep):
    """Which problems share a vmapped call, and in which order they are taken, differs with
    the worker count; each lane's arithmetic does not (tolerance: bitwise up to 1e-13)."""
    params, sol = sweep
    one = _solve(params, workers=1)
    np.testing.assert_array_equal(np.asarray(one.status), np.asarray(sol.status))
    np.testing.assert_array_equal(np.asarray(one.iterations), np.asarray(sol.iterations))
    ok = np.asarray(sol.status) == 0
    for a, b in ((one.state, sol.state), (one.gamma, sol.gamma), (one.jacobian, sol.jacobian),
                 (one.stride.energy["closure"], sol.stride.energy["closure"])):
        np.testing.assert_allclose(np.asarray(a)[ok], np.asarray(b)[ok], rtol=0, atol=1e-13)


def test_queue_equals_while_loop_solve(sweep, solve_fn):
    """``find_cycle`` (host-driven steps) vs ``jit(solve_cycle)`` (one while loop) on the
    converged elements: same iterations, same cycle to 1e-12, same energy ledger."""
    params, sol = sweep
    for i in (0, 3, 5):
        p = R.RunningParams.create(**SWEEP[i])
        ref = solve_fn(np.array([0.45, np.pi - 0.45, 1.6, -1.6, 0.8]), 0.0, p)
        assert int(ref.status) == int(sol.status[i]) == 0
        assert int(ref.iterations) == int(sol.iterations[i])
        np.testing.assert_allclose(np.asarray(sol.state[i]), np.asarray(ref.state), atol=1e-12)
        np.testing.assert_allclose(float(sol.stride.energy["thrust"][i]),
                                   float(ref.stride.energy["thrust"]), atol=1e-12)


def test_energy_ledger_is_reattached(sweep):
    """Newton iterates without the ledger; the reported stride has it back (closure ~0)."""
    _, sol = sweep
    closure = np.asarray(sol.stride.energy["closure"])[:6]
    assert np.all(np.abs(closure) < 1e-9), closure


def test_stride_without_ledger_has_the_same_motion(stride_fn):
    import jax

    x = np.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])
    p = R.RunningParams.create(d_hip=0.05, d_leg=0.1)
    with_ = stride_fn(x, p)
    without = jax.jit(lambda x, p: R.stride(x, p, StrideOptions(ledger=False)))(x, p)
    np.testing.assert_array_equal(np.asarray(without.state), np.asarray(with_.state))
    assert np.isnan(float(without.energy["hip_damping"]))
    assert float(with_.energy["hip_damping"]) < 0  # the damper took energy out
    assert float(without.energy["landing_impulse"]) == float(with_.energy["landing_impulse"])


class _SlowSteps:
    """Wraps the driver's executables so every Newton step takes ≥ 50 ms."""

    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name):  # the rest (has, ...) as the driver's
        return getattr(self.inner, name)

    def get(self, name, *a, **k):
        import time

        f = self.inner.get(name, *a, **k)
        if name != "step":
            return f

        def slow(*args):
            time.sleep(0.05)
            return f(*args)

        return slow


class _InterruptingBar:
    def __init__(self, *a, **k):
        pass

    def update(self, k):
        raise KeyboardInterrupt  # Ctrl-C as soon as the first cycle is reported

    def set_postfix_str(self, s):
        pass

    def set_description(self, s):
        pass

    def close(self):
        pass


def test_interrupt_keeps_what_was_solved(sweep, monkeypatch):
    params, full = sweep
    monkeypatch.setattr(_queue, "EXECUTABLES", _SlowSteps(_queue.EXECUTABLES))
    monkeypatch.setattr(_queue, "progress_bar", _InterruptingBar)
    with pytest.warns(UserWarning, match="interrupted"):
        sol = R.find_cycle(params, 0.45, chunk_size=2, workers=1, progress=True)
    status = np.asarray(sol.status)
    stopped = status == jaxgait.Status.INTERRUPTED
    assert 0 < stopped.sum() < len(status)
    kept = ~stopped
    np.testing.assert_array_equal(status[kept], np.asarray(full.status)[kept])
    np.testing.assert_allclose(np.asarray(sol.state)[kept], np.asarray(full.state)[kept],
                               atol=1e-13)
    assert np.all(np.isnan(np.asarray(sol.state)[stopped]))
    # never computed: no numbers, no last iterate, no gait label (issue 28)
    assert np.all(np.isnan(np.asarray(sol.last_iterate)[stopped]))
    assert np.all(np.isnan(np.asarray(sol.modes.max_magnitude)[stopped]))
    assert np.all(np.asarray(sol.gait)[stopped] == -1)


def test_warm_start_finds_the_same_cycles_in_fewer_iterations():
    """A fine K_hip sweep, 40 sets, one worker with 2 lanes: the pool holds 32 problems, so
    the last 8 join after some have converged and start from a neighbour's cycle."""
    k_hip = np.linspace(0.17, 0.23, 40)
    params = R.RunningParams.create(K_hip=k_hip)
    cold = _solve(params, workers=1)
    warm = _solve(params, workers=1, warm_start=True)
    assert np.all(np.asarray(cold.status) == 0) and np.all(np.asarray(warm.status) == 0)
    np.testing.assert_allclose(np.asarray(warm.state), np.asarray(cold.state), atol=1e-9)
    np.testing.assert_allclose(np.asarray(warm.gamma), np.asarray(cold.gamma), atol=1e-9)
    late = slice(32, 40)
    assert np.all(np.asarray(warm.iterations)[late] < np.asarray(cold.iterations)[late]), (
        np.asarray(warm.iterations), np.asarray(cold.iterations))


def test_paused_strides_resume_exactly():
    """A trial stride advanced 3 RK steps per phase per call (pausing and resuming with the
    Jacobians of its progress carried by re-injection) ends with the state, times, impulse
    and ∇S (with ∂S/∂γ) of the same stride taken in one call — the fixed-step integration
    is one-step, so they agree to rounding (here: exactly)."""
    import jax
    import jax.numpy as jnp

    from jaxgait.gait import evaluate
    from jaxgait.gait._newton import _fresh_progress

    model = R.RunningModel(StrideOptions(ledger=False))
    rng = np.random.default_rng(3)
    params = stack_params([{"K_leg": float(k), "K_hip": float(h)}
                           for k, h in zip(rng.uniform(10, 40, 4), rng.uniform(0.1, 0.5, 4))])
    x = np.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712]) + rng.normal(0, 0.03, (4, 5))
    z = np.concatenate([x[:, 1:], np.zeros((4, 1))], axis=1)  # (θ_F, Ω_C, Ω_F, l̇_C, γ)
    th = x[:, 0]
    _, _, one_res, _, one_jac = jax.jit(jax.vmap(lambda z, t, p: evaluate(model, z, t, p)))(
        z, th, params)
    prog0, jac0 = _fresh_progress(model, 5)  # ∂/∂z
    prog = jax.tree.map(lambda a: jnp.broadcast_to(a, (4,) + a.shape), prog0)
    pjac = tuple(jnp.broadcast_to(a, (4,) + a.shape) for a in jac0)

    def resume(z, t, p, pr, pj, b):
        pr, _, r, _, j, pj = evaluate(model, z, t, p, progress=pr, progress_jac=pj, max_steps=b)
        return r, j, pr, pj

    part = jax.jit(jax.vmap(resume))
    res = jac = None
    for calls in range(1, 40):
        prev = np.asarray(prog.stage)
        r, j, prog, pjac = part(z, th, params, prog, pjac, np.full(4, 3, np.int32))
        ended = (np.asarray(prog.stage) == 3) & (prev != 3)
        if res is None:
            res, jac = r, j
        sel = lambda a, b: jnp.where(ended.reshape((4,) + (1,) * (a.ndim - 1)), a, b)  # noqa
        res, jac = jax.tree.map(sel, r, res), sel(j, jac)
        if (np.asarray(prog.stage) == 3).all():
            break
    assert calls > 3  # it did pause (≈ 4 flight + 8 stance steps at dt = 0.05)
    np.testing.assert_array_equal(np.asarray(res.status), np.asarray(one_res.status))
    for name in ("state", "tau_b", "tau_c", "impulse", "s"):
        np.testing.assert_allclose(np.asarray(getattr(res, name)),
                                   np.asarray(getattr(one_res, name)), rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.asarray(jac), np.asarray(one_jac), rtol=0, atol=1e-12)


def test_cycles_are_fixed_points_of_the_fine_map(sweep, stride_fn):
    """Newton's coarse stage (RK steps × 2 while the residual is ≥ ``coarse_tol`` = 1e-3)
    only brings a poor guess close.  Each converged cycle is a fixed point of the stride
    map at the default steps: |S(x) − x| re-evaluated here with a plain ``stride`` is below
    the Newton tolerance 1e-10 (the coarse map's cycles lie ~1e-7 away, so a lane that
    stopped on the coarse map fails this), and the default guess's residual is above
    ``coarse_tol`` (the coarse stage was used)."""
    params, sol = sweep
    newton = R.NewtonOptions()
    assert StrideOptions().coarse_dt_scale == 2.0
    for i in range(6):
        p = jaxgait.running.RunningParams.create(**SWEEP[i])
        x = np.asarray(sol.state[i])
        p = p.replace(gamma=float(sol.gamma[i]))
        r = np.abs(np.asarray(stride_fn(x, p).state) - x).max()
        assert r < newton.tol, (i, r)
        guess = np.array([0.45, np.pi - 0.45, R.DEFAULT_GUESS_SPEED, -R.DEFAULT_GUESS_SPEED,
                          R.DEFAULT_GUESS_LDOT])
        r0 = np.abs(np.asarray(stride_fn(guess, p.replace(gamma=0.0)).state) - guess).max()
        assert r0 >= newton.coarse_tol


def test_gait_labels_and_keeping_one_gait(sweep):
    """The converged half-scissor cycles run forward (V > 0: label 0); asking for backward
    running only flags them OTHER_GAIT and keeps their numbers; failures carry no label."""
    params, sol = sweep
    status = np.asarray(sol.status)
    assert np.all(np.asarray(sol.gait)[status == 0] == 0)
    assert np.all(np.asarray(sol.stride.speed)[status == 0] > 0.1)
    assert np.all(np.asarray(sol.gait)[status != 0] == -1)
    back = _solve(params, workers=2, gaits=("backward running",))
    bs = np.asarray(back.status)
    assert np.all(bs[status == 0] == jaxgait.Status.OTHER_GAIT)
    np.testing.assert_array_equal(np.asarray(back.state)[status == 0],
                                  np.asarray(sol.state)[status == 0])
    with pytest.raises(ValueError, match="gaits must name"):
        _solve(params, gaits=("galloping",))
