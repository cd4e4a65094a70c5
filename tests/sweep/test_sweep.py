"""Sweeps into a zarr store (:mod:`jaxgait.sweep`), on cheap toy models (``toy_models``).

The store is checked against an independent route (``find_cycle`` on the same points, built
by hand); an interrupted sweep — Ctrl-C from a callback, or a subprocess killed with SIGKILL
after leaving a chunk half written — resumed, against an uninterrupted one; a warm-started
grid against cold point-by-point solves.
"""
from __future__ import annotations

import json
import os
import signal
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import xarray as xr
import zarr

import jaxgait
from jaxgait import Status, sweep
from jaxgait.gait import find_cycle

from toy_models import Affine, B, Bent, P, PinnedAffine

from typing import ClassVar, NamedTuple  # noqa: E402

import jax.numpy as jnp  # noqa: E402

from jaxgait.gait import GaitModel  # noqa: E402


class Q(NamedTuple):
    p: float
    q: float


class Quad(GaitModel):
    """x⁺ = (p − x0² + q·x0, x1/2).  Fixed points x0² + (1 − q)·x0 − p = 0 with multiplier
    q − 2·x0: a fold (z = +1) on p = −(1 − q)²/4, where the two fixed points meet, and on
    the upper branch a flip (z = −1) on p = (1 + q)(3 − q)/4; the second multiplier is 1/2."""

    state_names: ClassVar[tuple] = ("x0", "x1")
    param_names: ClassVar[tuple] = ("p", "q")

    def stride(self, x, p):
        xn = jnp.stack([p.p - x[0] ** 2 + p.q * x[0], 0.5 * x[1]])
        return xn, {"x0": xn[0]}, jnp.int32(0)

    def default_guess(self, p, pinned_value=None):  # the upper branch (where it exists)
        d = jnp.maximum((1 - p.q) ** 2 + 4 * p.p, 0.0)
        return jnp.stack([(-(1 - p.q) + jnp.sqrt(d)) / 2, 0.0]), jnp.zeros(())

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TESTS = os.path.dirname(HERE)  # toy_models.py
BASE = P(a=0.3, q=0.5, b0=1.0, b1=-2.0)


def _direct(model, params, pinned=None):
    return find_cycle(model, params, pinned, progress=False)


def test_grid_store_equals_direct_find_cycle(tmp_path):
    """A cold grid sweep (with a column of failures, q ≥ 1) equals find_cycle on the points
    built by hand, value for value; the Dataset is labelled by the swept parameters."""
    a, q = np.array([-0.5, 0.0, 0.3, 0.7]), np.array([0.2, 0.6, 1.5])
    d = sweep.grid(a=a, q=q)
    ds = sweep.run_sweep(Affine(), BASE, d, tmp_path / "s.zarr", chunk_size=5, warm_start=False)
    assert ds.state.dims == ("a", "q", "state_name") and ds.status.dims == ("a", "q")
    np.testing.assert_array_equal(ds.a, a)
    np.testing.assert_array_equal(ds.q, q)
    assert list(ds.state_name.values) == ["x0", "x1"]
    assert ds.attrs["complete"] and ds.attrs["jaxgait_version"] == jaxgait.__version__
    assert sweep.SweepDefinition.from_json(ds.attrs["definition"]) == d
    A, Q = np.meshgrid(a, q, indexing="ij")
    ref = _direct(Affine(), BASE._replace(a=A.ravel(), q=Q.ravel()))
    np.testing.assert_array_equal(ds.state.values.reshape(-1, 2), np.asarray(ref.state))
    np.testing.assert_array_equal(ds.eigenvalues.values.reshape(-1, 2),
                                  np.asarray(ref.modes.eigenvalues))
    for name, v in [("status", ref.status), ("iterations", ref.iterations), ("gait", ref.gait),
                    ("max_magnitude", ref.modes.max_magnitude), ("norm", ref.stride["norm"]),
                    ("mode_labels", ref.modes.labels)]:
        np.testing.assert_array_equal(ds[name].values.reshape(np.shape(v)), np.asarray(v), name)
    assert np.all(ds.status.sel(q=1.5) == Status.NO_EVENT)
    assert "no event" in ds.attrs["status_words"]
    # issue 28: the failed column (q ≥ 1 has no cycle) carries no numbers, the rest do
    for name in ("state", "eigenvalues", "max_magnitude", "norm"):
        v = ds[name]
        assert np.all(np.isnan(v.sel(q=1.5).values)), name
        assert np.all(np.isfinite(v.sel(q=[0.2, 0.6]).values)), name
    assert np.all(ds.start == 0)
    # reopening gives the same Dataset
    xr.testing.assert_identical(sweep.open_sweep(tmp_path / "s.zarr"), ds)


def test_a_plan_says_what_run_sweep_does_and_any_executor_fills_the_same_store(tmp_path):
    """``plan_sweep`` (the same grid as the test above) computes nothing and writes nothing;
    its numbers are the definition's (points, chunks, the set-up bytes of the formula) and
    its identity the one the store records; options as one ``SweepOptions`` or as keywords
    give the same plan; the executor follows the order (Dask named, no cluster started).  An
    executor of its own behind the ``SweepExecutor`` interface — the chunks in reverse order,
    written by the store's protocol — fills the store of ``run_sweep`` bit for bit; planned
    again, the store is resumed, and another sweep there is refused at planning.
    ``check_sweep`` is the deprecated name of ``plan_sweep``."""
    from jaxgait.sweep import _store

    a, q = np.array([-0.5, 0.0, 0.3, 0.7]), np.array([0.2, 0.6, 1.5])
    d, path = sweep.grid(a=a, q=q), tmp_path / "s.zarr"
    plan = sweep.plan_sweep(Affine(), BASE, d, path, chunk_size=5, warm_start=False)
    assert not path.exists()
    assert (plan.n_points, plan.n_chunks, plan.chunk, plan.order, plan.store) == (
        12, 3, 5, None, "new")
    assert plan.setup_bytes == 8 * 12 * (3 * 2 + 4 + 2)  # 2 names, 4 parameter leaves
    np.testing.assert_array_equal(plan.pts, d.points())
    assert isinstance(plan.executor, sweep.SerialExecutor)
    assert isinstance(plan.executor, sweep.SweepExecutor)
    again = sweep.plan_sweep(Affine(), BASE, d, path,
                             sweep.SweepOptions(chunk_size=5, warm_start=False))
    assert again.identity == plan.identity and again.options == plan.options
    assert "12 points in 3 chunks of 5 (cold)" in plan.words()
    assert plan.summary()["executor"] == "serial"
    assert isinstance(sweep.plan_sweep(Affine(), BASE, d, path).executor,
                      sweep.LevelsExecutor)  # (a 2-D grid: multilevel by default)
    dask = sweep.plan_sweep(Affine(), BASE, d, path, workers=2).executor
    assert dask == sweep.DaskExecutor(workers=2) and "2 workers" in dask.describe()
    with pytest.raises(TypeError):
        sweep.plan_sweep(Affine(), BASE, d, path, chunksize=5)

    class Reversed:
        name = "reversed"

        def describe(self):
            return "this process, last chunk first"

        def run(self, job, g, done, finished):
            for c in reversed(range(len(done))):
                if not done[c]:
                    _store.write_chunk(g, c, job.chunk, *job.solve(g, c))
                    finished(c)
            return True

    import dataclasses

    seen = []
    rev = sweep.execute_sweep(dataclasses.replace(plan, executor=Reversed()),
                              callback=seen.append)
    assert [s["chunk"] for s in seen] == [2, 1, 0] and rev.attrs["complete"]
    assert json.loads(rev.attrs["identity"]) == json.loads(json.dumps(plan.identity))
    one = sweep.run_sweep(Affine(), BASE, d, tmp_path / "one.zarr", chunk_size=5,
                          warm_start=False)
    xr.testing.assert_identical(rev, one)
    for name in _store.CORE:  # the arrays on disk
        np.testing.assert_array_equal(zarr.open_group(str(path), mode="r")[name][:],
                                      zarr.open_group(str(tmp_path / "one.zarr"),
                                                      mode="r")[name][:])
    assert sweep.plan_sweep(Affine(), BASE, d, path, chunk_size=5,
                            warm_start=False).store == "resume"
    with pytest.raises(ValueError, match="holds a different sweep .*params"):
        sweep.plan_sweep(Affine(), BASE._replace(b1=3.0), d, path, chunk_size=5,
                         warm_start=False)
    assert sweep.plan_sweep(Affine(), BASE._replace(b1=3.0), d, path, chunk_size=5,
                            warm_start=False, overwrite=True).store == "overwrite"
    with pytest.warns(DeprecationWarning, match="check_sweep is deprecated.*plan_sweep"):
        assert sweep.check_sweep is sweep.plan_sweep
    with pytest.raises(ValueError, match="plan must be a SweepPlan"):
        sweep.execute_sweep({"path": str(path)})


def test_pinned_coordinate_is_a_dimension_and_the_solved_parameter_a_variable(tmp_path):
    x0, a = np.array([0.2, 0.5, 0.8]), np.array([-0.5, 0.0, 0.5, 0.9])
    ds = sweep.run_sweep(PinnedAffine(), BASE, sweep.grid(x0=x0, a=a), tmp_path / "p.zarr",
                         warm_start="rows")
    assert ds.b0.dims == ("x0", "a")
    np.testing.assert_allclose(ds.b0, (1 - a[None, :]) * x0[:, None], atol=1e-12)
    np.testing.assert_allclose(ds.state.sel(state_name="x0"), np.repeat(x0[:, None], 4, 1),
                               atol=0)
    np.testing.assert_allclose(ds.state.sel(state_name="x1"), -4.0, atol=1e-12)
    np.testing.assert_allclose(ds["sum"], ds.state.sum("state_name"), atol=1e-12)
    assert "pair" not in ds  # only one float per point is recorded
    # warm-started along x0 (the first axis): rows 1, 2 from neighbour / secant
    np.testing.assert_array_equal(ds.start.values[:, 0], [0, 1, 2])


@pytest.mark.parametrize("kind", ["latin_hypercube", "random_sample"])
def test_samples_have_a_point_dimension_with_parameter_coordinates(tmp_path, kind):
    d = getattr(sweep, kind)(8, a=(-0.5, 0.5), b0=(0.0, 2.0), seed=7)
    ds = sweep.run_sweep(Affine(), BASE, d, tmp_path / "r.zarr")
    assert ds.state.dims == ("point", "state_name") and ds.sizes["point"] == 8
    pts = d.points()
    np.testing.assert_array_equal(ds.a, pts[:, 0])
    np.testing.assert_array_equal(ds.b0, pts[:, 1])
    assert np.all((pts[:, 0] >= -0.5) & (pts[:, 0] < 0.5) & (pts[:, 1] < 2.0))
    np.testing.assert_allclose(ds.state.sel(state_name="x0"), ds.b0 / (1 - ds.a), atol=1e-12)
    if kind == "latin_hypercube":  # one point in each of the 8 bins of each range
        for j, (lo, hi) in enumerate(d.bounds):
            assert sorted(np.floor((pts[:, j] - lo) / (hi - lo) * 8).astype(int)) == list(range(8))
    assert sweep.random_sample(8, a=(0, 1), seed=7) != sweep.random_sample(8, a=(0, 1), seed=8)


def _bent_grid():
    return sweep.grid(a=np.linspace(-0.4, 0.4, 7), b=np.linspace(0.5, 2.0, 6))


def test_warm_grid_agrees_with_cold_solves_in_fewer_iterations(tmp_path):
    d = _bent_grid()
    ds = sweep.run_sweep(Bent(), B(0.0, 1.0), d, tmp_path / "w.zarr", warm_start="rows")
    A, Bv = np.meshgrid(*d.axes, indexing="ij")
    cold = _direct(Bent(), B(a=A.ravel(), b=Bv.ravel()))
    assert np.all(ds.status == 0) and np.all(np.asarray(cold.status) == 0)
    np.testing.assert_allclose(ds.state.values.reshape(-1, 2), np.asarray(cold.state),
                               atol=1e-8, rtol=0)
    warm_it, cold_it = int(ds.iterations.sum()), int(np.sum(cold.iterations))
    assert warm_it < 0.8 * cold_it, (warm_it, cold_it)
    np.testing.assert_array_equal(ds.start.values[0], 0)  # the first row: default guess
    assert np.all(ds.start.values[2:] == 2)  # then secants from two converged rows


def test_failed_neighbours_fall_back_to_the_default_guess(tmp_path):
    """Rows along q: the q ≥ 1 row fails (fatal), so the row after it starts cold."""
    d = sweep.grid(q=[0.2, 0.5, 1.5, 0.7, 0.8], a=[0.1, 0.4])
    ds = sweep.run_sweep(Affine(), BASE, d, tmp_path / "f.zarr", warm_start="rows")
    np.testing.assert_array_equal(ds.start.values[:, 0], [0, 1, 3, 0, 1])
    np.testing.assert_array_equal(ds.status.values[:, 0], [0, 0, Status.NO_EVENT, 0, 0])
    ok = ds.status.values[:, 0] == 0
    x1 = ds.state.sel(state_name="x1").values[:, 0]
    np.testing.assert_allclose(x1[ok], -2 / (1 - np.array(d.axes[0])[ok]), atol=1e-10)


def test_ctrl_c_keeps_finished_chunks_and_resume_equals_uninterrupted(tmp_path):
    d, prm = _bent_grid(), B(0.0, 1.0)
    full = sweep.run_sweep(Bent(), prm, d, tmp_path / "full.zarr", warm_start="rows")

    def stop(info):
        if info["chunk"] == 0:
            raise KeyboardInterrupt

    with pytest.warns(UserWarning, match="sweep interrupted: 6 of 42 points"):
        part = sweep.run_sweep(Bent(), prm, d, tmp_path / "part.zarr", callback=stop,
                               warm_start="rows")
    assert not part.attrs["complete"] and part.attrs["points_done"] == 6
    assert np.all(part.status.values[1:] == Status.INTERRUPTED)
    assert np.all(np.isnan(part.state.values[1:]))
    xr.testing.assert_identical(part.isel(a=0), full.isel(a=0).assign_attrs(part.attrs))
    seen = []
    resumed = sweep.run_sweep(Bent(), prm, d, tmp_path / "part.zarr", callback=seen.append,
                              warm_start="rows")
    assert [s["chunk"] for s in seen] == list(range(1, 7))  # chunk 0 was not recomputed
    xr.testing.assert_identical(resumed, full)


def test_cli_sigterm_keeps_finished_chunks_and_the_same_command_resumes(tmp_path, monkeypatch,
                                                                          capsys, sigterm_self):
    """``jaxgait sweep`` (in-process, on this file's toy model, registered as a model of the
    registry for the command line) gets a SIGTERM after its first chunk: exit 143, one line
    saying what is kept, the finished chunk in the store; the same command again finishes it,
    equal to an uninterrupted sweep."""
    from jaxgait.cli import main
    from jaxgait.models import ModelSpec, Parameter, register_model

    register_model(ModelSpec(
        name="bent_toy", title="toy map", citation="tests/toy_models.py",
        parameters=(Parameter("a", "a", 0.0, -0.4, 0.4, True, True, ""),
                    Parameter("b", "b", 1.0, meaning="")),
        make=lambda v: (Bent(), B(v.get("a", 0.0), v.get("b", 1.0)))), replace=True)
    execute = sweep.execute_sweep  # (the command line plans, then executes its plan)

    def interrupted(*a, **k):
        def cb(info):
            if info["chunk"] == 0:
                sigterm_self()
        return execute(*a, **dict(k, callback=cb))

    monkeypatch.setattr(sweep, "execute_sweep", interrupted)
    path = str(tmp_path / "s.zarr")
    argv = ["sweep", "--model", "bent_toy", "--grid", "a=-0.4:0.4:7", "--grid", "b=0.5:2.0:6",
            "--chunk-size", "6", "--cold", "--out", path]
    assert main(argv) == 143
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "interrupted" in ln]
    assert lines == [f"jaxgait sweep: interrupted (SIGTERM) — 6 of 42 points are in {path}; "
                     "run the same command again to resume"]
    part = sweep.open_sweep(path)
    assert part.attrs["points_done"] == 6 and not part.attrs["complete"]
    monkeypatch.setattr(sweep, "execute_sweep", execute)
    assert main(argv) == 0
    full = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), tmp_path / "full.zarr",
                           chunk_size=6, warm_start=False)
    xr.testing.assert_identical(sweep.open_sweep(path), full)


def test_sigterm_as_interrupt_keeps_a_python_driver_s_chunks(tmp_path, sigterm_self):
    """``jaxgait.sigterm_as_interrupt()``: a SIGTERM stops a Python driver's sweep as Ctrl-C
    does (finished chunks kept, the call returns), and says it came."""
    d, prm = _bent_grid(), B(0.0, 1.0)

    def stop(info):
        if info["chunk"] == 0:
            sigterm_self()

    with jaxgait.sigterm_as_interrupt() as got:
        with pytest.warns(UserWarning, match="sweep interrupted: 6 of 42 points"):
            part = sweep.run_sweep(Bent(), prm, d, tmp_path / "p.zarr", callback=stop,
                                   warm_start="rows")
    assert got == [signal.SIGTERM] and part.attrs["points_done"] == 6


def test_multilevel_interpolation_is_exact_where_the_cycle_is_multilinear(tmp_path):
    """Affine map over (b0, b1): the cycle (b0/(1 − a), b1/(1 − q)) is linear in both, so the
    multilinear guess from the coarse level is the cycle itself (to rounding): every warm
    point converges at its first trial (the residual of the guess is below tol = 1e-10),
    and the store, put back in grid order, equals the analytic cycle."""
    b0, b1 = np.linspace(-1.0, 1.0, 9), np.linspace(0.5, 2.0, 6)
    ds = sweep.run_sweep(Affine(), BASE, sweep.grid(b0=b0, b1=b1), tmp_path / "m.zarr",
                         chunk_size=7, predictor="linear")
    assert ds.attrs["complete"] and np.all(ds.status == 0)
    np.testing.assert_allclose(ds.state.sel(state_name="x0"),
                               np.repeat(b0[:, None], 6, 1) / (1 - BASE.a), atol=1e-12)
    np.testing.assert_allclose(ds.state.sel(state_name="x1"),
                               np.repeat(b1[None, :], 9, 0) / (1 - BASE.q), atol=1e-12)
    # level 0: every 8th b0 index (0, 8) × every 4th b1 index and the last (0, 4, 5)
    coarse = np.zeros((9, 6), bool)
    coarse[np.ix_([0, 8], [0, 4, 5])] = True
    np.testing.assert_array_equal(ds.start.values == 0, coarse)
    assert np.all(ds.start.values[~coarse] == 4)
    assert np.all(ds.iterations.values[~coarse] == 1)
    assert np.all(ds.iterations.values[coarse] == 2)  # a default guess: a Newton step


def test_cubic_stencil_error_shrinks_as_h4_and_multilinear_as_h2():
    """The guesses' interpolation orders on analytic families (no solver involved): on the
    interior points that each level refines (the cubic's outer nodes exist on both axes),
    for f(u, v) = sin(3u + v)·exp(v/2) the cubic stencil's error shrinks ~16× and the
    multilinear one's ~4× per halving of the coarser spacing (asserted: > 10×, and between
    3× and 5×, which excludes the neighbouring orders h³ and h¹, h³); each reproduces a
    polynomial of its own degree (bicubic, bilinear; non-uniform axis) to rounding."""
    from jaxgait.sweep import _levels

    def errors(fn, which, n=65):
        axes = [np.linspace(0.0, 1.0, n) ** 1.2, np.linspace(-0.5, 0.5, n)]
        lev, sp = _levels.grid_levels((n, n), 8)
        U, V = np.meshgrid(*axes, indexing="ij")
        f = fn(U, V).ravel()
        ij = np.array(np.unravel_index(np.arange(n * n), (n, n)))
        inner = np.all((ij >= 8) & (ij <= n - 9), axis=0)
        out = []
        for k in range(1, lev.max() + 1):
            flat = np.flatnonzero((lev == k) & inner)
            c, w = which((n, n), axes, flat, k, sp)
            out.append(np.abs((w * f[c]).sum(1) - f[flat]).max())
        return np.array(out)

    smooth = lambda u, v: np.sin(3 * u + v) * np.exp(v / 2)  # noqa: E731
    cub, lin = errors(smooth, _levels.cell_stencil), errors(smooth, _levels.cell_corners)
    assert np.all(cub[:-1] / cub[1:] > 10.0), cub
    assert np.all((lin[:-1] / lin[1:] > 3.0) & (lin[:-1] / lin[1:] < 5.0)), lin
    bicubic = lambda u, v: u ** 3 - 2 * u * v ** 2 + u ** 2 * v ** 3 + v  # noqa: E731
    bilinear = lambda u, v: 1 + 2 * u - v + 3 * u * v  # noqa: E731
    assert np.all(errors(bicubic, _levels.cell_stencil) < 1e-12)
    assert np.all(errors(bilinear, _levels.cell_corners) < 1e-12)


def test_multilevel_failed_corners_never_enter_a_guess(tmp_path):
    """q ≥ 1 has no cycle (fatal).  The levels by hand: q (5 values) coarse indices {0, 4},
    a (3 values) {0, 2}; then q {0, 2, 4} × a all; then q {1, 3}.  A point between a
    converged and a failed corner starts from the converged ones alone (start 5) and gets
    the analytic cycle; one whose corners all failed starts from the nearest converged
    coarser point; a warm start that fails is solved again from the default guess (3); the
    coarse level starts from the default guess (0).  The cubic guess (6) only where every
    node of its stencil converged: q = 0.2 between a = 0.1 and 0.5 (nodes {0.1, 0.5}); the
    q = 0.4 row's q-stencil {0.2, 0.6, 1.6} holds a failed node, so it is multilinear (4).
    With ``stop_hopeless`` (default) the failed warm starts next to a corner whose
    default-guess solve failed (q = 1.6) are not solved again (7) and stop after at most
    ``warm_trials`` trials; without it they are (3).  (q = 1.5, a = 0.3: its corners are q = 0.6,
    converged, and q = 1.6, a = 0.3, itself not solved again — not a cold failure: solved
    again.)"""
    from jaxgait.sweep._run import GRID_WARM_TRIALS

    q, a = [0.2, 0.4, 0.6, 1.5, 1.6], [0.1, 0.3, 0.5]
    again = sweep.run_sweep(Affine(), BASE, sweep.grid(q=q, a=a), tmp_path / "r.zarr",
                            stop_hopeless=False)
    np.testing.assert_array_equal(again.start.values, [[0, 6, 0], [4, 4, 4], [5, 5, 5],
                                                       [3, 3, 3], [0, 3, 0]])
    ds = sweep.run_sweep(Affine(), BASE, sweep.grid(q=q, a=a), tmp_path / "f.zarr")
    np.testing.assert_array_equal(ds.start.values, [[0, 6, 0], [4, 4, 4], [5, 5, 5],
                                                    [7, 3, 7], [0, 7, 0]])
    assert np.all(ds.iterations.values[ds.start.values == 7] <= GRID_WARM_TRIALS)
    # "propagate": the corner not solved again counts as failed, so q = 1.5, a = 0.3 is not
    prop = sweep.run_sweep(Affine(), BASE, sweep.grid(q=q, a=a), tmp_path / "p.zarr",
                           stop_hopeless="propagate")
    np.testing.assert_array_equal(prop.start.values[3:], [[7, 7, 7], [0, 7, 0]])
    np.testing.assert_array_equal(ds.status.values == 0, again.status.values == 0)
    ok = np.array(q)[:, None] < 1.0
    np.testing.assert_array_equal(ds.status.values == 0, np.repeat(ok, 3, 1))
    np.testing.assert_allclose(ds.state.sel(state_name="x1").values[:3],
                               np.repeat((BASE.b1 / (1 - np.array(q[:3])))[:, None], 3, 1),
                               atol=1e-10)
    np.testing.assert_allclose(ds.state.sel(state_name="x0").values[:3],
                               np.repeat((BASE.b0 / (1 - np.array(a)))[None, :], 3, 0),
                               atol=1e-10)


def test_multilevel_ctrl_c_resumes_to_the_uninterrupted_store_and_opens_lazily(tmp_path):
    """Chunks of 5 straddle the levels.  Interrupted after the first chunk written, the
    store keeps its finished chunks; resumed, it equals the uninterrupted store exactly and
    the finished chunks are not recomputed.  ``open_sweep(lazy=True)`` holds dask arrays
    (nothing read) whose values equal the eager open, also where chunks are missing."""
    import dask.array as da

    d, prm = _bent_grid(), B(0.0, 1.0)
    full = sweep.run_sweep(Bent(), prm, d, tmp_path / "full.zarr", chunk_size=5)
    A, Bv = np.meshgrid(*d.axes, indexing="ij")
    cold = _direct(Bent(), B(a=A.ravel(), b=Bv.ravel()))
    # Bent is a contraction (one fixed point): warm = cold to Newton's tolerance (1e-10 on
    # the residual, |∇S| ≤ 0.9 → state error ≤ 1e-9), in fewer trials
    np.testing.assert_allclose(full.state.values.reshape(-1, 2), np.asarray(cold.state),
                               atol=1e-8, rtol=0)
    assert int(full.iterations.sum()) < 0.8 * int(np.sum(cold.iterations))

    def stop(info):
        if info["chunk"] == 0:
            raise KeyboardInterrupt

    with pytest.warns(UserWarning, match="sweep interrupted"):
        part = sweep.run_sweep(Bent(), prm, d, tmp_path / "part.zarr", chunk_size=5,
                               callback=stop)
    n_done = part.attrs["points_done"]
    assert 5 <= n_done < 42 and not part.attrs["complete"]
    kept = part.status != Status.INTERRUPTED
    assert int(kept.sum()) == n_done
    xr.testing.assert_identical(part.state.where(kept), full.state.where(kept))
    lazy = sweep.open_sweep(tmp_path / "part.zarr", lazy=True)
    assert all(isinstance(v.data, da.Array) for v in lazy.data_vars.values())
    xr.testing.assert_identical(lazy.compute().drop_attrs(), part.drop_attrs())
    seen = []
    todo = np.flatnonzero(zarr.open_group(tmp_path / "part.zarr", mode="r")["done"][:] == 0)
    resumed = sweep.run_sweep(Bent(), prm, d, tmp_path / "part.zarr", chunk_size=5,
                              callback=seen.append)
    assert sorted(s["chunk"] for s in seen) == list(todo)  # the finished ones not redone
    xr.testing.assert_identical(resumed, full)


KILLED = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    import zarr
    from jaxgait import sweep
    from toy_models import B, Bent

    path = sys.argv[1]

    def kill(info):
        if info["chunk"] == 2:  # chunk 3 half written (its state, not its flag), then SIGKILL
            zarr.open_group(path, mode="r+")["state"][18:24] = 1e300
            os.kill(os.getpid(), signal.SIGKILL)

    d = sweep.grid(a=np.linspace(-0.4, 0.4, 7), b=np.linspace(0.5, 2.0, 6))
    sweep.run_sweep(Bent(), B(0.0, 1.0), d, path, callback=kill, warm_start="rows")
""")


def test_a_killed_sweep_resumes_to_the_uninterrupted_store(tmp_path):
    path = str(tmp_path / "killed.zarr")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, TESTS]), JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, "-c", KILLED, path], env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == -9, r.stderr[-2000:]
    g = zarr.open_group(path, mode="r")
    np.testing.assert_array_equal(g["done"][:] > 0, [True] * 3 + [False] * 4)
    assert np.all(g["state"][18:24] == 1e300)  # the half-written chunk is in the store …
    part = sweep.open_sweep(path)
    assert part.attrs["points_done"] == 18 and np.all(np.isnan(part.state.values[3]))  # … unread
    resumed = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), path, warm_start="rows")
    full = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), tmp_path / "full.zarr",
                           warm_start="rows")
    xr.testing.assert_identical(resumed, full)


def test_progress_bar_shows_points_and_rate(tmp_path, capsys):
    sweep.run_sweep(Affine(), BASE, sweep.grid(a=[0.1, 0.2, 0.3], b0=[1.0, 2.0]),
                    tmp_path / "b.zarr", progress=True)
    err = capsys.readouterr().err
    assert "0/6 [" in err and "point/s" in err  # points done of all, rate, time left


def test_bad_requests_raise_value_errors_naming_the_problem(tmp_path):
    g = sweep.grid(a=[0.1, 0.2])
    with pytest.raises(ValueError, match="unknown parameter 'K_hip'.*known: a, q, b0, b1"):
        sweep.run_sweep(Affine(), BASE, sweep.grid(K_hip=[0.1, 0.2]), tmp_path / "x.zarr")
    with pytest.raises(ValueError, match="'b0' is solved for"):
        sweep.run_sweep(PinnedAffine(), BASE, sweep.grid(b0=[0.1]), tmp_path / "x.zarr")
    with pytest.raises(ValueError, match="grid axis 'a' must be a non-empty"):
        sweep.grid(a=[], q=[0.1])
    with pytest.raises(ValueError, match="grid axis 'q' has repeated"):
        sweep.grid(q=[0.1, 0.1])
    with pytest.raises(ValueError, match="at least one parameter"):
        sweep.grid()
    with pytest.raises(ValueError, match="range of 'a' must be finite with low < high"):
        sweep.latin_hypercube(4, a=(1.0, 0.0))
    with pytest.raises(ValueError, match="positive integer"):
        sweep.random_sample(0, a=(0.0, 1.0))
    with pytest.raises(ValueError, match="x0 must lie in"):
        sweep.run_sweep(PinnedAffine(), BASE, sweep.grid(x0=[0.5, 1.5]), tmp_path / "x.zarr")
    with pytest.raises(ValueError, match="parent directory"):
        sweep.run_sweep(Affine(), BASE, g, tmp_path / "missing" / "x.zarr")
    (tmp_path / "file").write_text("not a store")
    with pytest.raises(ValueError, match="is a file"):
        sweep.run_sweep(Affine(), BASE, g, tmp_path / "file")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "data.txt").write_text("x")
    with pytest.raises(ValueError, match="not a jaxgait sweep store"):
        sweep.run_sweep(Affine(), BASE, g, tmp_path / "other")
    with pytest.raises(ValueError, match="warm_start needs a grid"):
        sweep.run_sweep(Affine(), BASE, sweep.random_sample(3, a=(0, 0.5)), tmp_path / "y.zarr",
                        warm_start=True)
    assert not (tmp_path / "x.zarr").exists() and not (tmp_path / "y.zarr").exists()
    sweep.run_sweep(Affine(), BASE, g, tmp_path / "s.zarr")
    with pytest.raises(ValueError, match="holds a different sweep .*definition"):
        sweep.run_sweep(Affine(), BASE, sweep.grid(a=[0.1, 0.3]), tmp_path / "s.zarr")
    with pytest.raises(ValueError, match="holds a different sweep .*params"):
        sweep.run_sweep(Affine(), BASE._replace(b1=3.0), g, tmp_path / "s.zarr")
    ds = sweep.run_sweep(Affine(), BASE, sweep.grid(a=[0.1, 0.3]), tmp_path / "s.zarr",
                         overwrite=True)
    np.testing.assert_array_equal(ds.a, [0.1, 0.3])
    with pytest.raises(ValueError, match="not a jaxgait sweep store"):
        sweep.open_sweep(tmp_path / "other")


SHARDED = textwrap.dedent("""
    import sys
    import jax
    import numpy as np
    from jaxgait import sweep
    from jaxgait.sweep import _sharded
    from toy_models import B, Bent

    assert jax.local_device_count() == 4, jax.devices()
    d = sweep.grid(a=np.linspace(-0.4, 0.4, 7), b=np.linspace(0.5, 2.0, 6))
    sweep.run_sweep(Bent(), B(0.0, 1.0), d, sys.argv[1], driver="sharded", warm_start="rows")
    (fn, spec), = _sharded._EXEC.values()
    print("mesh devices", spec.mesh.size)
""")


def test_sharded_over_four_host_devices_equals_one_device(tmp_path):
    """The chunk's batch split over 4 forced host devices (a subprocess: the device count is
    fixed when JAX starts) gives the same store as this process's single device."""
    path = str(tmp_path / "four.zarr")
    # this process's XLA flags (the suite's enable_fast_compile) plus the device count: the
    # two stores are compared bit for bit, so both must be compiled alike
    flags = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, TESTS]), JAX_PLATFORMS="cpu",
               XLA_FLAGS=flags.strip())
    r = subprocess.run([sys.executable, "-c", SHARDED, path], env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "mesh devices 4" in r.stdout
    one = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), tmp_path / "one.zarr",
                          driver="sharded", warm_start="rows")
    xr.testing.assert_identical(sweep.open_sweep(path), one)
    queue = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), tmp_path / "queue.zarr",
                            warm_start="rows")
    np.testing.assert_allclose(one.state, queue.state, atol=1e-12, rtol=0)
    np.testing.assert_array_equal(one.iterations, queue.iterations)


@pytest.mark.parametrize("argv, message", [
    (["--grid", "K_hip=0.1:0.3:2", "--grid", "foo=1:2:2"], "unknown parameter 'foo'"),
    (["--lhs", "4"], "--lhs needs --range"),
    (["--grid", "K_hip=0.1:0.3:0"], "N must be >= 1"),
    (["--grid", "K_hip=0.1:0.3:2", "--lhs", "3"], "exactly one of"),
    (["--grid", "theta_ct=0.3:0.5:2", "--theta-ct", "0.4"], "--theta-ct has no effect"),
    (["--grid", "K_hip=0.1:0.3:2", "--set", "K_hip=0.2"], "--set K_hip has no effect"),
    (["--model", "walking", "--grid", "gamma=0.1:0.2:2"], "'gamma' is solved for"),
    (["--random", "3", "--range", "K_hip=0.3:0.1"], "low < high"),
    (["--grid", "K_hip=0.1:0.3:2", "--workers", "0"], "--workers must be >= 1"),
    (["--grid", "K_hip=0.1:0.3:2", "--plot", "a.png"], "--plot draws two swept parameters"),
    (["--grid", "K_hip=0.1:0.3:2", "--workers", "2", "--scheduler", "tcp://x:1"], "not both"),
])
def test_cli_refuses_bad_sweeps_in_one_line(tmp_path, capsys, argv, message):
    from jaxgait.cli import main

    assert main(["sweep", *argv, "--out", str(tmp_path / "c.zarr")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("jaxgait sweep: error:")
    assert main(["sweep", "--grid", "K_hip=0.1:0.3:2", "--out",
                 str(tmp_path / "no" / "c.zarr")]) == 2
    assert "parent directory" in capsys.readouterr().err


def test_dask_workers_fill_the_store_of_a_single_process_and_ctrl_c_keeps_their_chunks(
        tmp_path, monkeypatch):
    """A 2-worker LocalCluster (processes; reached through ``scheduler=``, as a real cluster
    is) solves a multilevel warm-started grid in chunks of 3 (each waits for the chunks of
    the coarser levels; a level's chunks run in parallel), so both workers write into the
    store at once (and race to create the stride-output arrays); the store equals the
    single-process one exactly (same code and lanes; there a level is one batch).  A second run is interrupted
    from the callback (as Ctrl-C) once half the chunks are stored: the others are cancelled,
    the finished ones kept, and a single-process resume completes the same store."""
    import distributed  # a declared dependency: a missing install must fail, not skip
    d, prm = _bent_grid(), B(0.0, 1.0)
    one = sweep.run_sweep(Bent(), prm, d, tmp_path / "one.zarr", chunk_size=3)
    # the spawned workers import jaxgait and toy_models from here
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([ROOT, TESTS]))
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        addr = cluster.scheduler_address
        seen = []
        two = sweep.run_sweep(Bent(), prm, d, tmp_path / "two.zarr", chunk_size=3,
                              scheduler=addr, callback=seen.append)
        xr.testing.assert_identical(two, one)
        assert sorted(s["chunk"] for s in seen) == list(range(14))
        assert [s["points_done"] for s in seen] == list(range(3, 43, 3))

        def stop(info):
            if info["points_done"] >= 21:
                raise KeyboardInterrupt

        with pytest.warns(UserWarning, match="sweep interrupted"):
            part = sweep.run_sweep(Bent(), prm, d, tmp_path / "part.zarr", chunk_size=3,
                                   scheduler=addr, callback=stop)
    assert 21 <= part.attrs["points_done"] < 42 and not part.attrs["complete"]
    # (on an existing cluster a chunk running when cancelled may still be stored afterwards)
    kept = part.status != Status.INTERRUPTED
    xr.testing.assert_identical(part.state.where(kept), one.state.where(kept))
    resumed = sweep.run_sweep(Bent(), prm, d, tmp_path / "part.zarr", chunk_size=3)
    xr.testing.assert_identical(resumed, one)


def test_atlas_figure_draws_the_stability_boundary_and_names_the_failures(tmp_path):
    """Affine map: the multipliers are a and q (diagonal ∇S), so max |z| = max(|a|, q) and
    the |z| = 1 boundary is the line a = 1 (q < 1); q ≥ 1 has no cycle (``no event``).  The
    contour, interpolated linearly between cells where max |z| = a is linear, must lie on
    a = 1 to rounding; the legend counts the failed points in words."""
    import matplotlib

    matplotlib.use("Agg")
    a, q = np.linspace(0.25, 1.65, 8), np.array([0.1, 0.4, 0.7, 1.2])  # a = 1 is singular
    ds = sweep.run_sweep(Affine(), BASE, sweep.grid(q=q, a=a), tmp_path / "a.zarr")
    ok = ds.status.values == 0
    A, Q = np.meshgrid(a, q)
    np.testing.assert_allclose(ds.max_magnitude.values[ok], np.maximum(A, Q)[ok], atol=1e-12)
    fig = sweep.plot_atlas(ds, x="a", y="q")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "a" and ax.get_ylabel() == "q"
    (contour,) = [c for c in ax.collections if type(c).__name__ == "QuadContourSet"]
    verts = np.concatenate([p.vertices for p in contour.get_paths()])
    assert len(verts) >= 3
    np.testing.assert_allclose(verts[:, 0], 1.0, atol=1e-12)
    assert verts[:, 1].min() <= 0.1 and verts[:, 1].max() >= 0.7
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["|z| = 1", "no event (8)"], labels
    with pytest.raises(ValueError, match="'b0' is not a swept parameter"):
        sweep.plot_atlas(ds, x="a", y="b0")
    fig.savefig(tmp_path / "atlas.png")
    assert (tmp_path / "atlas.png").stat().st_size > 1000


def test_flip_and_fold_curves_traced_through_the_atlas_are_the_analytic_ones(tmp_path):
    """``bifurcation_curves`` on the Quad map's atlas over p × q, seeded from one line
    (q = −0.4; its family in p crosses the flip forwards and turns at the fold backwards):
    both curves cross the whole q range and lie on the analytic curves (continuation's
    Newton tolerance 1e-10; 1e-8 allowed); independently, at points of the traced curves
    the stride map has the traced cycle as a fixed point and its Jacobian (jax.jacfwd of the
    stride, eigenvalues by NumPy) a multiplier at −1 resp. +1.  plot_atlas labels them."""
    import jax
    import matplotlib

    matplotlib.use("Agg")

    ds = sweep.run_sweep(Quad(), Q(0.0, 0.0), sweep.grid(q=np.linspace(-0.4, 0.6, 6),
                                                         p=np.linspace(-0.5, 1.2, 8)),
                         tmp_path / "q.zarr")
    curves = sweep.bifurcation_curves(Quad(), Q(0.0, 0.0), ds, x="p", y="q", rows=1)
    kinds = sorted(c.kind for c in curves)
    assert kinds == ["flip", "fold"], kinds
    for c in curves:
        assert c.y.min() == pytest.approx(-0.4) and c.y.max() == pytest.approx(0.6)
        q = c.y
        exact = (1 + q) * (3 - q) / 4 if c.kind == "flip" else -(1 - q) ** 2 / 4
        np.testing.assert_allclose(c.x, exact, atol=1e-8)
        target = -1.0 if c.kind == "flip" else 1.0
        for k in (1, len(c.x) // 2, len(c.x) - 2):
            prm = Q(p=jnp.float64(c.x[k]), q=jnp.float64(c.y[k]))
            x = jnp.asarray(c.u[k])
            xn, _, _ = Quad().stride(x, prm)
            assert np.max(np.abs(np.asarray(xn) - c.u[k])) < 1e-9  # a cycle …
            jac = np.asarray(jax.jacfwd(lambda v: Quad().stride(v, prm)[0])(x))
            z = np.linalg.eigvals(jac)  # … with a multiplier at −1 / +1
            assert np.min(np.abs(z - target)) < 1e-8, z
    fig = sweep.plot_atlas(ds, x="p", y="q", curves=curves)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "flip (z = −1)" in labels and "fold (z = +1)" in labels
    with pytest.raises(ValueError, match="kinds must be some of"):
        sweep.bifurcation_curves(Quad(), Q(0.0, 0.0), ds, x="p", y="q", kinds=("hopf",))


def test_chunks_written_together_equal_chunks_written_one_by_one(tmp_path):
    """``write_chunks`` (contiguous runs in one setitem per array, done flags last) against
    ``write_chunk`` called per chunk (the one-by-one route): the same arrays bit for bit,
    for runs with a gap, a short last chunk and a stride output new to the store; the chunks
    not given stay unwritten (fill values, not done).  No solver: random results."""
    from jaxgait.sweep import _store

    n, chunk, n_state = 23, 5, 3  # chunks 0–4, the last one of 3 points
    rng = np.random.default_rng(1)

    def results(c):
        m = min(chunk, n - c * chunk)
        res = {"state": rng.normal(size=(m, n_state)), "solved": rng.normal(size=m),
               "residual": rng.random(m), "max_magnitude": rng.random(m),
               "eigenvalues": rng.normal(size=(m, n_state)) + 1j * rng.normal(size=(m, n_state)),
               "mode_labels": rng.integers(0, 3, (m, n_state), dtype=np.int32)}
        for k in ("status", "iterations", "gait", "start"):
            res[k] = rng.integers(0, 5, m, dtype=np.int32)
        return res, {"speed": rng.normal(size=m), "period": rng.normal(size=m)}

    written = {c: results(c) for c in (0, 1, 3, 4)}  # chunk 2 left out: two runs
    stores = []
    for name in ("one_by_one", "together"):
        g = _store.open_for_writing(str(tmp_path / name), {"x": 1}, {}, np.zeros((n, 1)),
                                    ["a"], chunk, n_state, False)
        if name == "one_by_one":
            for c, (res, outs) in written.items():
                _store.write_chunk(g, c, chunk, res, outs)
        else:
            cs = sorted(written)
            _store.write_chunks(g, cs, chunk, [written[c][0] for c in cs],
                                [written[c][1] for c in cs])
        stores.append(zarr.open_group(str(tmp_path / name), mode="r"))
    a, b = stores
    assert list(a.attrs["outputs"]) == list(b.attrs["outputs"]) == ["speed", "period"]
    np.testing.assert_array_equal(b["done"][:] > 0, [True, True, False, True, True])
    for k in _store.CORE + ("outputs/speed", "outputs/period", "done"):
        np.testing.assert_array_equal(a[k][:], b[k][:])
    assert np.all(b["status"][10:15] == int(Status.INTERRUPTED))  # the fill: not written


# -- damaged stores: found, reported, repaired ----------------------------------------------
@pytest.fixture(scope="module")
def finished_store(tmp_path_factory):
    """A finished multilevel store of the Bent grid in chunks of 5 (9 chunks, the last of
    2 points: the store of the multilevel Ctrl-C test's uninterrupted run), never changed:
    each damage test copies it.  **Returns** ``(path, its Dataset)``."""
    path = tmp_path_factory.mktemp("finished") / "full.zarr"
    full = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), path, chunk_size=5)
    assert full.attrs["complete"] and json.loads(full.attrs["damaged_chunks"]) == {}
    return str(path), full


def _chunk_file(path, array, c):
    arr = zarr.open_group(path, mode="r")[array]
    key = arr.metadata.encode_chunk_key((c,) + (0,) * (arr.ndim - 1))
    f = os.path.join(path, *array.split("/"), *key.split("/"))
    assert os.path.isfile(f), f
    return f


def _damage(path, array, c, how):
    """Chunk ``c`` of ``array``: its file deleted, bytes in its middle changed (XOR with
    random non-zero bytes), or truncated to half its length."""
    f = _chunk_file(path, array, c)
    if how == "delete":
        os.remove(f)
    elif how == "random":
        b = bytearray(open(f, "rb").read())
        lo = len(b) // 4
        mask = np.random.default_rng(c).integers(1, 256, max(1, len(b) // 2))
        for i, m in enumerate(mask):
            b[lo + i] ^= int(m)
        open(f, "wb").write(bytes(b))
    else:
        with open(f, "r+b") as fh:
            fh.truncate(len(fh.read()) // 2)


def _cli(argv, capsys):
    from jaxgait.cli import main

    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


#: per way of damaging: array → the chunk damaged — a data array, status, the done flag of
#: the last (short) chunk, a definition array (grid_index: the stored order); random bytes go
#: into both data arrays the issue found changed silently.  (Chunk 1 holds points of the
#: coarse levels 0 and 1, chunks 4–8 of the finest level 2.)
DAMAGES = {"delete": {"state": 1, "status": 4, "done": 8, "params/a": 0},
           "random": {"max_magnitude": 5, "state": 6, "status": 7, "done": 8, "grid_index": 2},
           "truncate": {"max_magnitude": 5, "status": 7, "done": 8}}


@pytest.mark.parametrize("how", list(DAMAGES))
def test_a_damaged_store_is_reported_by_chunk_and_repaired_by_running_again(
        finished_store, tmp_path, capsys, monkeypatch, how):
    """A finished store copied and damaged (a file deleted, random bytes, truncated) in a data
    array, ``status`` and ``done`` (and the definition's arrays): ``verify_sweep``,
    ``open_sweep`` (eager, lazy) and ``jaxgait sweep --verify`` name exactly the damaged
    chunks and arrays; their points read as ``damaged`` with NaN numbers, every other point
    equals the undamaged store (a damaged definition array rebuilt); read lazily without
    checksums the deleted files and the flag are still found, and a chunk failing its
    checksum raises rather than giving numbers.  Running the same sweep again (``run_sweep``;
    for the truncated store the command line) computes exactly the damaged chunks, says how
    many, and gives the undamaged store bit for bit."""
    from jaxgait.sweep import DamagedStoreWarning, StoreStatus

    finished, full = finished_store
    path = str(tmp_path / "s.zarr")
    shutil.copytree(finished, path)
    assert sweep.verify_sweep(path).intact
    for array, c in DAMAGES[how].items():
        _damage(path, array, c, how)
    problem = {"delete": "file missing"}.get(how, "checksum mismatch")
    expect, arrays = {}, {}
    for array, c in DAMAGES[how].items():
        if array in ("params/a", "grid_index"):
            arrays[array] = (f"chunk {c}: {problem}",)
        elif array == "done":
            expect[c] = ("done: flag missing (the store is marked complete)" if how == "delete"
                         else f"done: flag {problem}",)
        else:
            expect[c] = (f"{array}: {problem}",)
    report = sweep.verify_sweep(path)
    assert report.damaged == expect and report.arrays == arrays and not report.intact
    # the damaged chunks' points, in grid order
    gi = zarr.open_group(finished, mode="r")["grid_index"][:]
    stored = np.zeros(42, bool)
    for c in expect:
        stored[c * 5:(c + 1) * 5] = True
    bad = np.zeros(42, bool)
    bad[gi[stored]] = True
    bad = bad.reshape(7, 6)
    with pytest.warns(DamagedStoreWarning, match=f"{len(expect)} damaged chunks") as w:
        ds = sweep.open_sweep(path)
    assert w[0].message.chunks == tuple(sorted(expect))
    assert json.loads(ds.attrs["damaged_chunks"]) == {str(c): list(p)
                                                      for c, p in expect.items()}
    assert json.loads(ds.attrs["damaged_arrays"]) == {k: list(p) for k, p in arrays.items()}
    assert not ds.attrs["complete"] and ds.attrs["points_done"] == 42 - int(bad.sum())
    np.testing.assert_array_equal(ds.status.values == StoreStatus.DAMAGED, bad)
    assert np.all(np.isnan(ds.state.values[bad]))
    assert np.all(np.isnan(ds.max_magnitude.values[bad]))
    keep = xr.DataArray(~bad, dims=full.status.dims)  # every other point as undamaged
    xr.testing.assert_identical(ds.drop_attrs().where(keep), full.drop_attrs().where(keep))
    with pytest.warns(DamagedStoreWarning):
        lazy = sweep.open_sweep(path, lazy=True)
    some = ["state", "max_magnitude", "status"]
    xr.testing.assert_identical(lazy[some].compute().drop_attrs(), ds[some].drop_attrs())
    with pytest.warns(DamagedStoreWarning):
        unchecked = sweep.open_sweep(path, lazy=True, verify=False)
    assert unchecked.attrs["verified"].startswith("files and flags only")
    found = json.loads(unchecked.attrs["damaged_chunks"])
    if how == "delete":  # a missing file is found without reading the checksums
        assert found == json.loads(ds.attrs["damaged_chunks"])
    else:  # the flag is read; a data chunk failing its checksum raises when computed
        assert found == {"8": [expect[8][0]]}
        with pytest.raises(ValueError, match="checksum"):
            unchecked.status.compute()
    rc, out, err = _cli(["sweep", "--verify", path], capsys)
    assert rc == 1, (out, err)
    for c, (word,) in expect.items():
        where = f"stored points {5 * c}–{min(42, 5 * c + 5) - 1}"
        assert f"chunk {c} ({where}): {word}" in out, out
    for name in arrays:
        assert f"damaged: {name} (the definition's" in out, out
    assert f"good: {9 - len(expect)} of 9 chunks done" in out
    seen = []
    again = f"computing {len(expect)} chunks again"
    if how == "truncate":  # the command line: its plan replaced by the toy store's (the
        # runner's would compile for minutes; the same warning; the toy's plan is checked as
        # any, the runner's refusals are tested in test_refusals), its execution watched
        plan, execute = sweep.plan_sweep, sweep.execute_sweep
        monkeypatch.setattr(sweep, "plan_sweep", lambda *a, **k: plan(
            Bent(), B(0.0, 1.0), _bent_grid(), path, chunk_size=5))
        monkeypatch.setattr(sweep, "execute_sweep", lambda p, **k: execute(
            p, **dict(k, callback=seen.append, progress=False)))
        rc, out, err = _cli(["sweep", "--grid", "K_hip=0.1:0.3:2", "--out", path, "--json"],
                            capsys)
        assert rc == 0, err
        assert json.loads(out)["damaged_chunks_recomputed"] == sorted(expect)
        line = [s for s in err.splitlines() if "damaged chunk" in s]
        assert len(line) == 1 and line[0].startswith(f"jaxgait sweep: {report.damage_words()}")
        assert line[0].endswith(again), line
        repaired = sweep.open_sweep(path)
    else:
        with pytest.warns(DamagedStoreWarning, match=again) as w:
            repaired = sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), path, chunk_size=5,
                                       callback=seen.append)
        assert w[0].message.chunks == tuple(sorted(expect))
    assert sorted(s["chunk"] for s in seen) == sorted(expect)  # only the damaged ones
    xr.testing.assert_identical(repaired, full)
    assert sweep.verify_sweep(path).intact
    rc, out, _ = _cli(["sweep", "--verify", path], capsys)
    assert rc == 0 and "intact: 9 of 9 chunks done" in out, out


def _edit_json(f, edit):
    doc = json.loads(open(f).read())
    edit(doc)
    open(f, "w").write(json.dumps(doc, indent=2))


#: ways of damaging a store's metadata: (the zarr.json, what is done to it)
METADATA_DAMAGES = {
    "root-attribute": ("zarr.json", lambda f: _edit_json(
        f, lambda d: d["attributes"].update(gait_names=["hop"]))),
    "dtype": ("state/zarr.json", lambda f: _edit_json(
        f, lambda d: d.update(data_type="float32"))),
    "shape": ("status/zarr.json", lambda f: _edit_json(f, lambda d: d.update(shape=[40]))),
    "output-fill": ("outputs/x0/zarr.json", lambda f: _edit_json(
        f, lambda d: d.update(fill_value=0.0))),
    "deleted": ("params/a/zarr.json", os.remove),
    "garbled": ("max_magnitude/zarr.json", lambda f: open(f, "w").write('{"shape": [4')),
    "root-garbled": ("zarr.json", lambda f: open(f, "w").write("{")),
}


@pytest.mark.parametrize("how", list(METADATA_DAMAGES))
def test_damaged_metadata_is_refused_naming_the_file(finished_store, tmp_path, capsys, how):
    """A finished store's ``zarr.json`` (the root's attributes; an array's dtype, shape or
    fill value; a file deleted or cut short) damaged: ``verify_sweep``, ``open_sweep``
    (eager, lazy) and resuming refuse it with a ``DamagedMetadataError`` naming the file
    (resuming: at planning, nothing computed); ``jaxgait sweep --verify`` names it, exit 1.  The
    file restored, the store is intact and reads as before.  A store written before the
    digests (the attribute removed) still opens."""
    from jaxgait.sweep import DamagedMetadataError

    finished, full = finished_store
    path = str(tmp_path / "s.zarr")
    shutil.copytree(finished, path)
    rel, damage = METADATA_DAMAGES[how]
    f = os.path.join(path, *rel.split("/"))
    assert os.path.isfile(f), sorted(zarr.open_group(path).attrs["metadata_digests"])
    kept = open(f, "rb").read()
    damage(f)
    for call in (lambda: sweep.verify_sweep(path), lambda: sweep.open_sweep(path),
                 lambda: sweep.open_sweep(path, lazy=True),
                 lambda: sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), path,
                                         chunk_size=5)):
        with pytest.raises(DamagedMetadataError, match="damaged metadata") as e:
            call()
        assert f in str(e.value) and f in e.value.problems, e.value
    assert isinstance(e.value, ValueError)
    rc, out, err = _cli(["sweep", "--verify", path], capsys)
    assert rc == 1 and f in out and "damaged metadata" in out, (out, err)
    with open(f, "wb") as fh:
        fh.write(kept)
    assert sweep.verify_sweep(path).intact
    xr.testing.assert_identical(sweep.open_sweep(path), full)
    if how == "root-attribute":  # an older store (no digests): read, its metadata unchecked
        del zarr.open_group(path, mode="r+").attrs["metadata_digests"]
        assert sweep.verify_sweep(path).intact


def _as_format_1(src, dst):
    """The store ``src`` written as jaxgait wrote stores before checksums (format 1): zarr's
    default codecs (zstd, no crc32c), ``done`` bool, chunks of fill values not written."""
    a, b = zarr.open_group(src, mode="r"), zarr.open_group(dst, mode="w")
    for name, arr in a.members(max_depth=None):
        if hasattr(arr, "dtype"):
            kw = ({"dtype": bool, "fill_value": False, "compressors": None} if name == "done"
                  else {"dtype": arr.dtype, "fill_value": arr.fill_value})
            b.create_array(name, shape=arr.shape, chunks=arr.chunks, **kw)[:] = arr[:]
    b.attrs.update({**a.attrs, "jaxgait_sweep": 1})


def test_stores_of_other_formats_and_verify_usage_errors(finished_store, tmp_path, capsys):
    """A format-1 store (before checksums) is read, saying it is unverified, with the values
    of the undamaged store; ``--verify`` says it cannot be verified (exit 1); it is not
    resumed (a ``ValueError`` naming the format).  A newer format is refused; ``--verify``
    of a directory that is no store, or with a sweep's options, is a usage error (2)."""
    finished, full = finished_store
    old = str(tmp_path / "old.zarr")
    _as_format_1(finished, old)
    assert not os.path.exists(os.path.join(old, "start", "c", "0"))  # (all 0: not written)
    ds = sweep.open_sweep(old)
    assert ds.attrs["verified"].startswith("no: a format-1 store")
    xr.testing.assert_identical(ds.drop_attrs(), full.drop_attrs())
    assert not sweep.verify_sweep(old).intact
    rc, out, _ = _cli(["sweep", "--verify", old], capsys)
    assert rc == 1 and "cannot be verified: written by an earlier jaxgait" in out, out
    with pytest.raises(ValueError, match="store format 1, without checksums.*not resumed"):
        sweep.run_sweep(Bent(), B(0.0, 1.0), _bent_grid(), old, chunk_size=5)
    newer = str(tmp_path / "newer.zarr")
    shutil.copytree(finished, newer)
    zarr.open_group(newer, mode="r+").attrs["jaxgait_sweep"] = 3
    with pytest.raises(ValueError, match="format 3, written by a newer jaxgait"):
        sweep.open_sweep(newer)
    for argv, words in [([newer], "newer jaxgait"), ([str(tmp_path)], "not a jaxgait sweep "
                        "store"), ([finished, "--grid", "a=0:1:2"], "--grid cannot go with it"),
                        ([], None)]:
        rc, out, err = _cli(["sweep", "--verify", *argv] if argv else
                            ["sweep", "--grid", "K_hip=0.1:0.3:2"], capsys)
        words = words or "--out STORE is required"
        assert rc == 2 and out == "" and words in err and len(err.splitlines()) == 1, err


def test_start_codes_name_the_integers_stores_hold():
    """``StartCode`` names the integers of a store's ``start`` array: stores written before the
    enumeration existed (and the words of ``START_NAMES``, indexed by code) read the same."""
    assert [int(c) for c in sweep.StartCode] == list(range(len(sweep.START_NAMES)))
    assert [c.description for c in sweep.StartCode] == list(sweep.START_NAMES)
    assert (sweep.StartCode.DEFAULT_GUESS, sweep.StartCode.NEIGHBOUR, sweep.StartCode.SECANT,
            sweep.StartCode.COLD_RETRY, sweep.StartCode.CUBIC, sweep.StartCode.GAVE_UP) == (
        0, 1, 2, 3, 6, 7)
    assert sweep.START_NAMES[sweep.StartCode.COLD_RETRY].startswith("warm start failed")
