"""Core pseudo-arclength continuation: folds, stop reasons, input checks, no recompilation."""
import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as cont

TRACE_COUNT = {"n": 0}


def parabola(u, p):
    """x^2 - p = 0: two branches x = +-sqrt(p) joined by a fold at p = 0."""
    TRACE_COUNT["n"] += 1  # runs only when JAX traces the function
    return u**2 - p


def nan_beyond_one(u, p):
    """u = p, undefined (NaN) for p > 1."""
    return u - p + jnp.where(p > 1.0, jnp.nan, 0.0)


def no_root(u, p):
    return u**2 + 1.0 + 0.0 * p


def wrong_shape(u, p):
    return jnp.concatenate([u, u])


@pytest.fixture(scope="module")
def through_fold():
    return cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=-1.0, p_max=2.0, direction=-1,
                      options=cont.ContinuationOptions(ds=0.1, max_steps=200))


def test_passes_through_fold(through_fold):
    b = through_fold
    assert b.stop_reason == "p_max"
    assert b.u[0, 0] > 0 and b.u[-1, 0] < 0  # came back on the other branch
    np.testing.assert_allclose(b.p[-1], 2.0, rtol=0, atol=0)  # exactly at the bound
    np.testing.assert_allclose(b.u[-1, 0], -np.sqrt(2.0), atol=1e-10)
    np.testing.assert_allclose(b.u[:, 0] ** 2, b.p, atol=1e-10)  # every point on the curve
    assert np.min(b.p) > -1e-9  # never left p >= 0
    # consistently oriented tangents: the branch never turns back
    dots = np.sum(b.tangents[1:] * b.tangents[:-1], axis=1)
    assert np.all(dots > 0)
    np.testing.assert_allclose(np.linalg.norm(b.tangents, axis=1), 1.0, atol=1e-12)


def test_tracer_init_step_terminate_is_trace(through_fold):
    """The driver's pieces by hand — ``Tracer.init``, ``step`` until done, ``terminate`` —
    give trace's branch bit for bit (the same compiled corrector as the fixture), every
    step accepted or refused as trace's loop sees it."""
    from continuation._events import as_test_functions
    from continuation._palc import Problem, Tracer, validate

    options = cont.ContinuationOptions(ds=0.1, max_steps=200)
    u0, p0, settings, direction = validate(parabola, jnp.array([1.0]), 1.0, (),
                                           options=options, p_min=-1.0, p_max=2.0,
                                           direction=-1, status_fn=None, callback=None)
    tracer = Tracer.init(Problem(parabola, None, as_test_functions(None), 10), u0, p0,
                         settings, direction)
    accepted = 0
    while not tracer.done:
        accepted += tracer.step()
    b = tracer.terminate()
    assert accepted == len(b) - 1 == len(through_fold) - 1
    assert b.stop_reason == through_fold.stop_reason
    for name in ("u", "p", "tangents", "ds", "newton_iterations"):
        np.testing.assert_array_equal(getattr(b, name), getattr(through_fold, name))
    assert [(s.kind, s.p) for s in b.special_points] == \
        [(s.kind, s.p) for s in through_fold.special_points]


def test_fold_located(through_fold):
    folds = through_fold.special("fold")
    assert len(folds) == 1
    sp = folds[0]
    assert sp.bracket <= 1e-10
    # located within its arclength bracket (plus corrector tolerance) of (x, p) = (0, 0)
    assert abs(sp.p) <= 1e-10 and abs(sp.u[0]) <= 1e-9
    assert through_fold.p[sp.index] >= sp.p and through_fold.p[sp.index + 1] >= sp.p


def test_direction_plus_one():
    b = cont.trace(parabola, jnp.array([0.9]), 1.0, p_min=-1.0, p_max=2.0,
                   options=cont.ContinuationOptions(ds=0.1, max_steps=200))
    assert b.stop_reason == "p_max" and b.u[-1, 0] > 0 and b.special_points == []
    assert b.newton_iterations[0] >= 1  # u0 was corrected at fixed p0
    np.testing.assert_allclose(b.u[0, 0], 1.0, atol=1e-12)
    assert b.p[0] == 1.0


def test_no_recompilation_per_step(through_fold):
    before = TRACE_COUNT["n"]
    b = cont.trace(parabola, jnp.array([1.2]), 1.5, p_min=-1.0, p_max=100.0, direction=-1,
                   options=cont.ContinuationOptions(ds=0.05, max_steps=30))
    assert len(b) == 31 and b.stop_reason == "max_steps"
    # same f and shapes: the jitted corrector is reused; the only trace is the (abstract,
    # compile-free) input shape check that trace() does once per call
    assert TRACE_COUNT["n"] - before <= 1


def test_max_steps():
    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=-1.0, p_max=2.0,
                   options=cont.ContinuationOptions(ds=0.01, max_steps=3))
    assert b.stop_reason == "max_steps" and len(b) == 4
    assert b.ds[0] == 0.0 and np.all(b.ds[1:] > 0)


def test_p_min():
    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=0.25, p_max=2.0, direction=-1,
                   options=cont.ContinuationOptions(ds=0.1, max_steps=100))
    assert b.stop_reason == "p_min" and b.p[-1] == 0.25
    np.testing.assert_allclose(b.u[-1, 0], 0.5, atol=1e-12)


def test_left_domain():
    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=-1.0, p_max=2.0, direction=-1,
                   status_fn=lambda u, p, e: u[0] > 0.5,
                   options=cont.ContinuationOptions(ds=0.05, max_steps=100))
    assert b.stop_reason == "left_domain"
    assert np.all(b.u[:, 0] > 0.5) and b.u[-1, 0] < 0.7


def test_corrector_failed_on_nan():
    b = cont.trace(nan_beyond_one, jnp.array([0.0]), 0.0, p_min=-1.0, p_max=5.0,
                   options=cont.ContinuationOptions(ds=0.1, max_steps=100, ds_min=1e-4))
    assert b.stop_reason == "corrector_failed"
    assert np.all(np.isfinite(b.u)) and b.p[-1] <= 1.0 and b.p[-1] > 1.0 - 1e-2


def test_interrupt_and_callback():
    seen = []

    def callback(branch):
        seen.append(len(branch))
        if len(branch) == 4:
            raise KeyboardInterrupt

    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=-1.0, p_max=2.0, callback=callback,
                   options=cont.ContinuationOptions(ds=0.01, max_steps=100, progress=True))
    assert b.stop_reason == "interrupted" and len(b) == 4
    assert seen == [2, 3, 4]


def test_progress_bar_counts_the_parameter_range(capsys):
    """With a finite bound ahead, the bar counts the share of the range p0 → bound reached
    (issue 13 item 11: it used to count steps out of max_steps and end at "30/200 15 %").
    The parabola u² = p traced from p = 1 to p_max = 2 ends at the bound: 100 %; traced
    downward from p = 1 to p_min = 0.5 with room for only 3 steps of ds = 0.01 it reaches
    ~3 % of that range (not 3 % of max_steps, which is the same number by accident only
    when max_steps = 100 — so max_steps is 3 here)."""
    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=-1.0, p_max=2.0,
                   options=cont.ContinuationOptions(ds=0.1, max_steps=100, progress=True))
    assert b.stop_reason == "p_max"
    err = capsys.readouterr().err
    assert "continuation to p = 2" in err and "100/100 %" in err, err[-300:]
    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=0.5, p_max=2.0, direction=-1,
                   options=cont.ContinuationOptions(ds=0.01, max_steps=3, ds_max=0.01,
                                                    progress=True))
    assert b.stop_reason == "max_steps"
    reached = 100 * (1.0 - float(b.p.min())) / 0.5
    err = capsys.readouterr().err
    assert f"{reached:.0f}/100 %" in err and "/3 " not in err, (reached, err[-300:])


def test_user_test_function():
    b = cont.trace(parabola, jnp.array([1.0]), 1.0, p_min=0.0, p_max=2.0, direction=-1,
                   test_functions={"half": lambda u, p, e: u[0] - 0.5},
                   options=cont.ContinuationOptions(ds=0.1, max_steps=100))
    (sp,) = b.special("half")
    np.testing.assert_allclose(sp.p, 0.25, atol=1e-9)
    assert abs(sp.test_value) < 1e-9
    assert b.test_values["half"].shape == (len(b),)


def test_initial_correction_failure():
    with pytest.raises(cont.ContinuationError, match="could not correct u0"):
        cont.trace(no_root, jnp.array([1.0]), 0.0, p_min=-1, p_max=1,
                   options=cont.ContinuationOptions(ds=0.1, max_steps=5))


OPTION_FIELDS = {f.name for f in dataclasses.fields(cont.ContinuationOptions)}


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(ds=0.0), "ds must be > 0"),
        (dict(ds=-0.1), "ds must be > 0"),
        (dict(p_min=2.0, p_max=1.0), "p_min must be < p_max"),
        (dict(p_min=1.5), r"p0 must lie in \[p_min, p_max\]"),
        (dict(u0=jnp.ones((1, 1))), r"u0 must be a non-empty 1-D array"),
        (dict(u0=jnp.array([jnp.nan])), "u0 must be finite"),
        (dict(p0=np.inf), "p0 must be a finite"),
        (dict(direction=0), r"direction must be \+1 or -1"),
        (dict(max_steps=0), "max_steps must be an integer >= 1"),
        (dict(ds_min=1.0), "ds_min must satisfy"),
        (dict(ds_max=0.01), "ds_max must satisfy"),
        (dict(newton_tol=0.0), "newton_tol must be > 0"),
        (dict(f=wrong_shape), "same shape as u0"),
        (dict(test_functions={"fold": lambda u, p, e: u[0]}), "reserved"),
    ],
)
def test_bad_input(kwargs, match):
    call = dict(f=parabola, u0=jnp.array([1.0]), p0=1.0, ds=0.1, max_steps=5, p_min=-1.0,
                p_max=2.0)
    call.update(kwargs)
    f, u0, p0 = call.pop("f"), call.pop("u0"), call.pop("p0")
    fields = {k: call.pop(k) for k in list(call) if k in OPTION_FIELDS}
    with pytest.raises(ValueError, match=match):  # a bad field: when the options are made
        cont.trace(f, u0, p0, options=cont.ContinuationOptions(**fields), **call)
