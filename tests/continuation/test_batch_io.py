"""Batched continuation equals one-at-a-time tracing; Branch save/load; plotting."""
import threading

import jax.numpy as jnp
import matplotlib
import numpy as np
import pytest

import continuation as cont

matplotlib.use("Agg")

N = 8
H = 1.0 / (N + 1)


def bratu(u, lam):
    up = jnp.concatenate([u[1:], jnp.zeros(1)])
    um = jnp.concatenate([jnp.zeros(1), u[:-1]])
    return (up - 2.0 * u + um) / H**2 + lam * jnp.exp(u)


def bratu_extras(u, lam):
    return {"max": jnp.max(u), "pair": (lam, jnp.sum(u))}


def shifted(u, p, q):
    """u^2 + q u - p = 0 (fold at u = -q/2, p = -q^2/4)."""
    return u**2 + q * u - p


def _same(a, b, atol=1e-8):
    assert len(a) == len(b), (len(a), len(b))
    assert a.stop_reason == b.stop_reason
    np.testing.assert_allclose(a.u, b.u, atol=atol, rtol=0)
    np.testing.assert_allclose(a.p, b.p, atol=atol, rtol=0)
    np.testing.assert_allclose(a.tangents, b.tangents, atol=atol, rtol=0)
    np.testing.assert_array_equal(a.newton_iterations, b.newton_iterations)
    assert [s.kind for s in a.special_points] == [s.kind for s in b.special_points]
    for sa, sb in zip(a.special_points, b.special_points):
        assert abs(sa.p - sb.p) < atol and sa.index == sb.index


KW = dict(p_min=-1.0, p_max=4.0,
          options=cont.ContinuationOptions(ds=0.3, max_steps=25, ds_max=1.0))
P0S = np.array([0.5, 1.0, 2.0, 3.0])


@pytest.fixture(scope="module")
def batch():
    return cont.trace_batch(bratu, np.zeros((len(P0S), N)), P0S, extras_fn=bratu_extras,
                            direction=np.array([1, 1, -1, 1]), **KW)


def test_batch_equals_serial(batch):
    dirs = [1, 1, -1, 1]
    for i, b in enumerate(batch):
        ref = cont.trace(bratu, jnp.zeros(N), P0S[i], extras_fn=bratu_extras, direction=dirs[i],
                         **KW)
        _same(b, ref)
        np.testing.assert_allclose(b.extras["max"], ref.extras["max"], atol=1e-8)
    assert {b.stop_reason for b in batch} == {"max_steps", "p_min"}
    assert all(len(b.special("fold")) == 1 for b in batch if b.stop_reason == "max_steps")


def test_batch_over_secondary_parameter():
    qs = np.array([0.0, 0.5, -1.0])
    u0s = np.array([[1.0], [1.0], [1.0]])
    p0s = np.array([1.0, 1.5, 0.0])
    bs = cont.trace_batch(shifted, u0s, p0s, q=qs, p_min=-1.0, p_max=2.0, direction=-1,
                          options=cont.ContinuationOptions(ds=0.1, max_steps=100))
    for q, u0, p0, b in zip(qs, u0s, p0s, bs):
        ref = cont.trace(shifted, u0, p0, args=(q,), p_min=-1.0, p_max=2.0, direction=-1,
                         options=cont.ContinuationOptions(ds=0.1, max_steps=100))
        _same(b, ref)
        (fold,) = b.special("fold")
        assert abs(fold.p + q**2 / 4) < 1e-10 and abs(fold.u[0] + q / 2) < 1e-9


def test_batch_start_failure_is_per_branch():
    bs = cont.trace_batch(shifted, np.array([[1.0], [1.0]]), np.array([1.0, -5.0]),
                          q=np.array([0.0, 0.0]), p_min=-10.0, p_max=2.0,
                          options=cont.ContinuationOptions(ds=0.01, max_steps=5))
    assert bs[0].stop_reason == "max_steps" and len(bs[0]) == 6
    assert bs[1].stop_reason == "initial_correction_failed" and len(bs[1]) == 1


def test_save_load_round_trip(batch, tmp_path):
    b = batch[0]
    path = tmp_path / "branch.npz"
    b.save(path)
    c = cont.Branch.load(path)
    for name in ("u", "p", "tangents", "ds", "newton_iterations"):
        np.testing.assert_array_equal(getattr(c, name), getattr(b, name))
        assert getattr(c, name).dtype == getattr(b, name).dtype
    np.testing.assert_array_equal(c.extras["max"], b.extras["max"])
    assert isinstance(c.extras["pair"], tuple)
    np.testing.assert_array_equal(c.extras["pair"][1], b.extras["pair"][1])
    assert c.test_values.keys() == b.test_values.keys()
    assert c.stop_reason == b.stop_reason and c.message == b.message
    assert len(c.special_points) == len(b.special_points) >= 1
    for sc, sb in zip(c.special_points, b.special_points):
        assert (sc.kind, sc.p, sc.index, sc.test_value, sc.bracket) == (
            sb.kind, sb.p, sb.index, sb.test_value, sb.bracket)
        np.testing.assert_array_equal(sc.u, sb.u)
        np.testing.assert_array_equal(sc.tangent, sb.tangent)
        np.testing.assert_array_equal(sc.extras["max"], sb.extras["max"])


def test_save_load_complex_extras(tmp_path):
    f, extras_fn, tests = cont.fixed_point_problem(lambda u, r: r * u * (1 - u))
    b = cont.trace(f, jnp.array([0.5]), 2.0, p_min=1.5, p_max=3.5, extras_fn=extras_fn,
                   test_functions=tests, options=cont.ContinuationOptions(ds=0.2, max_steps=20))
    b.save(tmp_path / "b.npz")
    c = cont.Branch.load(tmp_path / "b.npz")
    assert c.extras["multipliers"].dtype == np.complex128
    np.testing.assert_array_equal(c.extras["multipliers"], b.extras["multipliers"])
    assert [s.kind for s in c.special_points] == ["flip"]


def test_plot_branch(batch):
    ax = cont.plot_branch(batch[0], y=lambda u, p: float(np.max(u)))
    assert len(ax.texts) == len(batch[0].special_points) >= 1
    ax2 = cont.plot_branch(batch[1], y=3)
    assert ax2.get_ylabel() == "u[3]"


# --- the pool: branches of very different lengths and Newton counts --------------------------
# p0 = 5 lies beyond the fold (lam ~ 3.5 at N = 8): no solution, the start fails; p0 = 0.5
# reaches p_max = 0.7 within a few steps; p0 = 1.0 runs max_steps through the fold; p0 = 2.0
# runs down to p_min.  Four branches, as the `batch` fixture: the same compiled programs.
MIXED = dict(u0s=np.zeros((4, N)), p0s=np.array([5.0, 0.5, 1.0, 2.0]),
             direction=np.array([1, 1, 1, -1]), p_max=np.array([6.0, 0.7, 4.0, 4.0]))
MIXED_KW = dict(p_min=-1.0, extras_fn=bratu_extras,
                options=cont.ContinuationOptions(ds=0.3, max_steps=25, ds_max=1.0))
#: vmapped and unbatched linear algebra differ in the last bits; the branches agree to this
ROUNDING = 1e-9


@pytest.fixture(scope="module")
def mixed_serial():
    """The mixed branches traced one at a time (None: the start is not corrected)."""
    out = []
    for i in range(4):
        try:
            out.append(cont.trace(bratu, MIXED["u0s"][i], MIXED["p0s"][i],
                                  direction=int(MIXED["direction"][i]),
                                  p_max=MIXED["p_max"][i], **MIXED_KW))
        except cont.ContinuationError:
            out.append(None)
    return out


def _mixed_batch(callback=None):
    return cont.trace_batch(bratu, MIXED["u0s"], MIXED["p0s"], direction=MIXED["direction"],
                            p_max=MIXED["p_max"], callback=callback, **MIXED_KW)


def _prefix_equal(a, ref, n):
    """The first ``n`` points of branch `a` are those of `ref`, to rounding."""
    for name in ("u", "p", "tangents"):
        np.testing.assert_allclose(getattr(a, name)[:n], getattr(ref, name)[:n],
                                   atol=ROUNDING, rtol=0, err_msg=name)
    np.testing.assert_array_equal(a.ds[:n], ref.ds[:n])
    np.testing.assert_array_equal(a.newton_iterations[:n], ref.newton_iterations[:n])


def test_pool_branches_equal_one_at_a_time(mixed_serial, monkeypatch):
    """Every batched branch equals its one-at-a-time trace: points, tangents, step lengths,
    Newton counts, test values, special points, stop reasons; the failed start is a branch of
    one uncorrected point.  And the pool re-packs: calls hold lanes at different Newton
    iterations (a branch's next step joined while another's Newton went on), and fewer lanes
    once the short branches have ended."""
    from continuation import _pool

    seen = []
    original = _pool.Pool.round

    def spy(self):
        seen.append(sorted(ln.k for ln in self.lanes))
        return original(self)

    monkeypatch.setattr(_pool.Pool, "round", spy)
    batch = _mixed_batch()
    assert batch[0].stop_reason == "initial_correction_failed" and mixed_serial[0] is None
    assert len(batch[0]) == 1 and np.all(batch[0].u == 0.0) and batch[0].p[0] == 5.0
    reasons = [b.stop_reason for b in batch[1:]]
    assert reasons == [r.stop_reason for r in mixed_serial[1:]] == ["p_max", "max_steps", "p_min"]
    lengths = {len(b) for b in batch[1:]}
    assert len(lengths) == 3 and min(lengths) <= 5 and max(lengths) == 26
    for b, ref in zip(batch[1:], mixed_serial[1:]):
        assert len(b) == len(ref)
        _prefix_equal(b, ref, len(ref))
        np.testing.assert_allclose(b.extras["max"], ref.extras["max"], atol=ROUNDING, rtol=0)
        assert b.test_values.keys() == ref.test_values.keys()
        for k in b.test_values:
            np.testing.assert_allclose(b.test_values[k], ref.test_values[k], atol=ROUNDING,
                                       rtol=0)
        assert [(s.kind, s.index) for s in b.special_points] == \
            [(s.kind, s.index) for s in ref.special_points]
        for sa, sb in zip(b.special_points, ref.special_points):
            assert abs(sa.p - sb.p) < ROUNDING
    assert sum(len(b.special("fold")) for b in batch) == 1
    assert any(len(set(ks)) > 1 for ks in seen)  # lanes at different iterations in one call
    assert max(len(ks) for ks in seen) == 4 and min(len(ks) for ks in seen) == 1


def test_pool_interrupt_keeps_the_accepted_points(mixed_serial):
    """A callback raising KeyboardInterrupt at its 6th call: the unfinished branches stop with
    "interrupted" and keep every point accepted (those the callback saw last), each a prefix of
    its one-at-a-time trace; branches already ended keep their own stop reason."""
    calls = []

    def callback(branches):
        assert len(branches) == 4
        calls.append([len(b) for b in branches])
        if len(calls) == 6:
            raise KeyboardInterrupt

    batch = _mixed_batch(callback)
    assert len(calls) == 6
    assert [len(b) for b in batch] == calls[-1]
    assert batch[0].stop_reason == "initial_correction_failed"
    assert batch[2].stop_reason == "interrupted" and 1 < len(batch[2]) < len(mixed_serial[2])
    for b, ref in zip(batch[1:], mixed_serial[1:]):
        assert b.stop_reason in ("interrupted", ref.stop_reason)
        _prefix_equal(b, ref, len(b))


def test_two_workers_give_the_branches_of_one_at_a_time(mixed_serial):
    """``workers=2``: the branches in two groups (0, 2 and 1, 3), each group's pool driven by
    its own thread; every branch still equals its one-at-a-time trace (the checks of
    test_pool_branches_equal_one_at_a_time), and a callback (the calling thread's) raising
    KeyboardInterrupt stops both groups with their accepted points."""
    callers = []
    batch = cont.trace_batch(bratu, MIXED["u0s"], MIXED["p0s"], direction=MIXED["direction"],
                             p_max=MIXED["p_max"], workers=2,
                             callback=lambda brs: callers.append(threading.current_thread()),
                             **MIXED_KW)
    assert callers and set(callers) == {threading.main_thread()}
    assert batch[0].stop_reason == "initial_correction_failed"
    for b, ref in zip(batch[1:], mixed_serial[1:]):
        assert b.stop_reason == ref.stop_reason and len(b) == len(ref)
        _prefix_equal(b, ref, len(ref))
        assert [(s.kind, s.index) for s in b.special_points] == \
            [(s.kind, s.index) for s in ref.special_points]
    calls = []

    def callback(branches):
        calls.append([len(b) for b in branches])
        if len(calls) == 3:
            raise KeyboardInterrupt

    cut = cont.trace_batch(bratu, MIXED["u0s"], MIXED["p0s"], direction=MIXED["direction"],
                           p_max=MIXED["p_max"], workers=2, callback=callback, **MIXED_KW)
    assert any(b.stop_reason == "interrupted" for b in cut)
    for b, ref in zip(cut[1:], mixed_serial[1:]):
        assert b.stop_reason in ("interrupted", ref.stop_reason)
        _prefix_equal(b, ref, len(b))
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        cont.trace_batch(bratu, MIXED["u0s"], MIXED["p0s"], p_max=6.0, workers=0, **MIXED_KW)
