"""The multi-start host driver under ``design.optimise`` and ``design.identify``
(``jaxgait/design/_multistart.py``) on a toy problem with no biped and nothing compiled:
gradient steps on a quadratic with a known minimum, a region where the loss is NaN (a trial
there is refused, as a step that loses the cycle), a lane dead at the start (cloned from a
live one), the stops (no lane moves, the step count, the wall-time budget), the history
saves, and Ctrl-C / SIGTERM ending the loop with the state before the interrupted step."""
import dataclasses
import os
import signal

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, sigterm_as_interrupt
from jaxgait.design import _multistart as ms

CENTRE = np.array([0.3, -0.7])  # the minimum of the quadratic
WEIGHTS = np.array([1.0, 4.0])
WALL = 1.0  # the loss is NaN for x[0] > WALL (the toy's "no cycle")


def loss(x):
    f = np.sum(WEIGHTS * (x - CENTRE) ** 2, axis=-1)
    return np.where(x[..., 0] > WALL, np.nan, f)


def grad(x):
    return 2 * WEIGHTS * (x - CENTRE)


@dataclasses.dataclass
class Lanes:
    x: np.ndarray
    f: np.ndarray
    scale: np.ndarray
    history: list


@dataclasses.dataclass
class Result:
    x: np.ndarray
    history: np.ndarray

    def save(self, path):
        np.savez(path, x=self.x, history=self.history)


class Descent:
    """Gradient steps of length ``lr·scale``; a trial with a NaN loss (or a higher one) is
    refused — the lane keeps its point and halves its scale; an accepted one doubles it back
    (at most 1).  A lane stops moving once its scale is below ``1e-12``."""

    def __init__(self, lr=0.2, interrupt_at=None, saves_every=2):
        self.lr, self.interrupt_at, self.saves_every = lr, interrupt_at, saves_every
        self.saved_after = []

    def init(self, x0):
        f0 = loss(x0)
        clone = ms.clone_dead_lanes(np.isfinite(f0),
                                    np.where(np.isfinite(f0), Status.OK, Status.NONFINITE))
        x = x0[clone]
        return Lanes(x=x, f=loss(x), scale=np.ones(len(x)), history=[x.copy()])

    def terminate(self, s):
        return not (s.scale >= 1e-12).any()

    def step(self, s, k):
        if k == self.interrupt_at:
            raise KeyboardInterrupt
        moving = s.scale >= 1e-12
        trial = s.x - (self.lr * s.scale * moving)[:, None] * grad(s.x)
        t_f = loss(trial)
        acc = moving & np.isfinite(t_f) & (t_f < s.f)
        s = dataclasses.replace(s, x=ms.where_lanes(acc, trial, s.x),
                                f=ms.where_lanes(acc, t_f, s.f),
                                scale=np.where(acc, np.minimum(1.0, 2 * s.scale),
                                               np.where(moving, 0.5 * s.scale, s.scale)))
        s.history.append(s.x.copy())
        return s, acc

    def save_after(self, k):
        if (k + 1) % self.saves_every == 0:
            self.saved_after.append(k)
            return True
        return False

    def postfix(self, s, acc):
        return dict(accepted=int(acc.sum()))

    def result(self, s):
        return Result(x=s.x.copy(), history=np.array(s.history))


STARTS = np.array([[0.0, 0.0], [2.0, 1.0], [0.9, -2.0], [-1.0, 0.5]])  # lane 1: dead


def test_converges_to_the_known_minimum_and_clones_the_dead_lane(tmp_path):
    """Every lane ends at the quadratic's minimum (to rounding); the dead start ran as a
    copy of the first live one (the same iterates, bit for bit); the lane that starts next to
    the NaN wall had a trial refused there and never entered it."""
    solver = Descent(lr=0.2)
    state = solver.init(STARTS)
    path = str(tmp_path / "h.npz")
    out = ms.run(solver, state, ms.MultistartOptions(steps=400, history=path, progress=False))
    assert out.stop in (ms.Stop.TERMINATED, ms.Stop.STEPS)
    np.testing.assert_allclose(out.result.x, np.broadcast_to(CENTRE, (4, 2)), atol=1e-8)
    h = out.result.history
    np.testing.assert_array_equal(h[:, 1], h[:, 0])  # the clone
    assert np.all(h[:, :, 0] <= WALL)  # no accepted point beyond the wall
    # a full step from x0 = -0.9 (rate 0.9) lands at -0.9 + 1.8·1.2 = 1.26 > WALL (NaN):
    # refused, the point kept, the scale halved; the half step (0.18) is then accepted
    big = Descent(lr=0.9)
    s3 = big.init(np.array([[-0.9, -0.7]]))
    s3, acc = big.step(s3, 0)
    assert not acc[0] and s3.x[0, 0] == -0.9 and s3.scale[0] == 0.5
    s3, acc = big.step(s3, 1)
    assert acc[0] and s3.x[0, 0] == pytest.approx(-0.9 + 0.9 * 0.5 * 2 * 1.2, abs=1e-15)
    back = np.load(path)
    np.testing.assert_array_equal(back["x"], out.result.x)
    np.testing.assert_array_equal(back["history"], h)


def test_no_start_alive_is_refused_with_the_first_status():
    with pytest.raises(ValueError, match="none of the 2 starts.*narrow the bounds"):
        Descent().init(np.array([[2.0, 0.0], [3.0, 0.0]]))


def test_steps_and_saves_and_time_budget(tmp_path):
    """``steps`` bounds the loop; the history is saved after the steps the solver names and
    at the end; ``max_seconds=0`` stops before the first step (the state is the first)."""
    solver = Descent(saves_every=2)
    path = str(tmp_path / "h.npz")
    out = ms.run(solver, solver.init(STARTS), ms.MultistartOptions(steps=5, history=path,
                                                                   progress=False))
    assert out.stop is ms.Stop.STEPS and out.steps_done == 5
    assert solver.saved_after == [1, 3] and len(out.result.history) == 6
    out0 = ms.run(solver, solver.init(STARTS),
                  ms.MultistartOptions(steps=5, progress=False, max_seconds=0.0),
                  started=0.0)
    assert out0.stop is ms.Stop.TIME and out0.steps_done == 0
    assert len(out0.result.history) == 1


@pytest.mark.parametrize("how", ["ctrl_c", "sigterm"])
def test_interruption_keeps_the_state_before_the_step(tmp_path, how):
    """Ctrl-C in step 3 (or a SIGTERM there, under ``sigterm_as_interrupt``): the result is
    that of the three steps done, and it is saved at the end; a run without the interruption
    has the same first three steps."""
    path = str(tmp_path / "h.npz")
    if how == "ctrl_c":
        solver = Descent(interrupt_at=3)
        out = ms.run(solver, solver.init(STARTS), ms.MultistartOptions(
            steps=10, history=path, progress=False))
    else:
        solver = Descent()
        real_step = solver.step

        def step(s, k):
            if k == 3:
                os.kill(os.getpid(), signal.SIGTERM)
            return real_step(s, k)

        solver.step = step
        with sigterm_as_interrupt() as got:
            out = ms.run(solver, solver.init(STARTS), ms.MultistartOptions(
                steps=10, history=path, progress=False))
        assert got == [signal.SIGTERM]
    assert out.stop is ms.Stop.INTERRUPTED and out.steps_done == 3
    assert len(out.result.history) == 4
    ref = ms.run(Descent(), Descent().init(STARTS), ms.MultistartOptions(steps=3,
                                                                       progress=False))
    np.testing.assert_array_equal(out.result.history, ref.result.history)
    np.testing.assert_array_equal(np.load(path)["history"], out.result.history)


def test_progress_bar_gets_the_postfix_and_is_closed():
    calls = []

    class Bar:
        def __init__(self, it, **kw):
            calls.append(("init", kw["desc"], kw["disable"]))
            self.it = it

        def __iter__(self):
            return iter(self.it)

        def set_postfix(self, **kw):
            calls.append(("postfix", kw))

        def close(self):
            calls.append(("close",))

    solver = Descent()
    ms.run(solver, solver.init(STARTS), ms.MultistartOptions(steps=2, desc="toy"), bar=Bar)
    assert calls[0] == ("init", "toy", False) and calls[-1] == ("close",)
    assert [c[0] for c in calls[1:-1]] == ["postfix", "postfix"]


def test_where_lanes_per_lane_over_pytrees():
    mask = np.array([True, False, True])
    new = {"a": np.arange(6.0).reshape(3, 2), "b": jnp.array([1, 2, 3])}
    old = {"a": -np.ones((3, 2)), "b": jnp.array([7, 8, 9])}
    out = ms.where_lanes(mask, new, old)
    np.testing.assert_array_equal(out["a"], [[0, 1], [-1, -1], [4, 5]])
    assert isinstance(out["b"], jax.Array) and list(np.asarray(out["b"])) == [1, 8, 3]
    assert isinstance(out["a"], np.ndarray)


@pytest.mark.parametrize("kw, word", [(dict(steps=-1), "steps"), (dict(steps=1.5), "steps"),
                                      (dict(steps=3, max_seconds=-1.0), "max_seconds"),
                                      (dict(steps=3, max_seconds=float("nan")), "max_seconds")])
def test_bad_options_are_refused(kw, word):
    with pytest.raises(ValueError, match=word):
        ms.MultistartOptions(**kw)
