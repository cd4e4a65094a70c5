"""Fuzz the batched cycle solver (item 9).

1024 random parameter sets and initial guesses — half in physically sensible ranges, half far
outside them (but valid for ``RunningParams.create``) — through the batched ``find_cycle``
(64 lanes per call, the library's default).  Invariants:

* every element gets a known status code; failures are nonzero;
* an element reported as converged (OK) is finite, has θ_CT pinned, an admissible slope, no
  negative landing impulse, and is really periodic: the stride map re-evaluated
  independently (a separately jitted vmapped ``stride``) at the reported (state, γ) returns
  to the state to within 1e-8 (Newton's tolerance is 1e-10 on the same map; the margin covers
  lane-order rounding only).

The same batch also checks that a set's result does not depend on the batch it was solved in
(nine of its sets solved again as a batch of their own, by one worker: nine problems run in
the fuzz's 64-lane bucket, its small calls in the fuzz's 8-lane ones, with the fuzz's
compiler options, so they share every compiled program of the fuzz, the finishing stage's
included; eight sets on one worker ran in an 8-lane solve of their own, whose programs,
compiled with other options, cost ~25 s).

To keep the run short, the fuzz uses a coarse map (RK4 at dt 0.2 / 0.1, flight ≤ 3,
stance ≤ 2 time units) and at most 10 Newton evaluations: the invariants concern the solver's
bookkeeping, which is the same for any map options.  This map is already coarse, so
Newton's coarse stage is off (``coarse_dt_scale=1``: with it, at 1.5× or 2× these steps, 10 or
0 of the 2048 sets converged); its bookkeeping is checked in ``test_queue.py``.
"""
from __future__ import annotations

import collections
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait
from jaxgait import Status
from jaxgait._status import is_fatal, is_flag
from jaxgait import running as R
from jaxgait._compile import jit as _jit
from jaxgait.hybrid import PhaseOptions
from jaxgait.running import _stride as st

#: 1024 sets keep the suite's share of this test at ~75 s on 2 cores (it was 2048: ~150 s) and
#: still give 11 converged cycles from the physical half and ~1000 failures of every kind;
#: JAXGAIT_FUZZ_N=5000 runs the issue's larger fuzz
N = int(os.environ.get("JAXGAIT_FUZZ_N", 1024))
CHUNK = 64
OPTIONS = R.StrideOptions(flight=PhaseOptions(dt=0.2, max_time=3.0, tableau="rk4"),
                          stance=PhaseOptions(dt=0.1, max_time=2.0, tableau="rk4"),
                          coarse_dt_scale=1.0)
NEWTON = R.NewtonOptions(max_iterations=10)
PERIODIC_TOL = 1e-8


def fuzz_inputs(n, seed=20240601):
    rng = np.random.default_rng(seed)
    wild = rng.random(n) < 0.5

    def mix(phys, out):
        return np.where(wild, out, phys)

    def zero_or(p0, x):
        return np.where(rng.random(n) < p0, 0.0, x)

    def logu(a, b):
        return np.exp(rng.uniform(np.log(a), np.log(b), n))

    kw = dict(
        R=mix(rng.uniform(0, 0.4, n), rng.uniform(0, 0.99, n)),
        r_gyr=mix(rng.uniform(0, 0.6, n), logu(1e-3, 10)),
        c=rng.uniform(0, 1, n),
        w=mix(rng.uniform(-0.2, 0.2, n), rng.uniform(-0.99, 0.99, n)),
        m_T=mix(rng.uniform(0, 0.95, n), rng.uniform(0, 0.999, n)),
        K_leg=mix(logu(5, 80), logu(1e-2, 1e4)),
        K_hip=mix(logu(0.02, 2), zero_or(0.1, logu(1e-4, 1e2))),
        d_leg=mix(zero_or(0.5, rng.uniform(0, 0.5, n)), logu(1e-4, 1e2)),
        d_hip=mix(zero_or(0.5, rng.uniform(0, 0.05, n)), logu(1e-4, 1e2)),
        l_theta=mix(zero_or(0.5, rng.uniform(-0.2, 0.2, n)), rng.uniform(-0.99, 0.99, n)),
        T_T=mix(zero_or(0.5, rng.uniform(-0.1, 0.1, n)), rng.uniform(-10, 10, n)),
        gamma=np.zeros(n),
        mu=np.full(n, np.inf),  # the zero-slip map (explicit options below)
        m_f=mix(np.zeros(n), rng.uniform(0, 0.99, n)),
    )
    theta = mix(rng.uniform(0.2, 0.7, n), rng.uniform(0.01, 1.56, n))
    guess = np.stack([theta,
                      mix(rng.uniform(np.pi / 2, np.pi, n), rng.uniform(-10, 10, n)),
                      mix(rng.uniform(0, 2, n), rng.uniform(-20, 20, n)),
                      mix(rng.uniform(-2, 0, n), rng.uniform(-20, 20, n)),
                      mix(rng.uniform(0, 2, n), rng.uniform(-20, 20, n))], axis=1)
    gamma_guess = mix(np.zeros(n), rng.uniform(-1.4, 1.4, n))
    return kw, theta, guess, gamma_guess, wild


@pytest.fixture(scope="module")
def fuzz():
    """The fuzz's one batched solve: ``(inputs, params, CycleSolution, seconds)``."""
    inputs = fuzz_inputs(N)
    kw, theta, guess, gamma_guess, _ = inputs
    params = R.RunningParams.create(**kw)
    t0 = time.perf_counter()
    sol = R.find_cycle(params, theta, guess=guess, gamma_guess=gamma_guess, chunk_size=CHUNK,
                       stride_options=OPTIONS, newton=NEWTON, progress=False)
    return inputs, params, sol, time.perf_counter() - t0


def test_fuzz_find_cycle(fuzz):
    (kw, theta, guess, gamma_guess, wild), params, sol, t_solve = fuzz
    status = np.asarray(sol.status)
    known = {int(info.member) for info in jaxgait.all_statuses()}
    assert status.shape == (N,)
    assert set(np.unique(status).tolist()) <= known
    hist = collections.Counter(jaxgait.status_word(s) for s in status)
    print(f"\nfuzz: {N} sets in {t_solve:.1f} s; statuses: {dict(hist)}; "
          f"OK physical/wild: {np.sum((status == 0) & ~wild)}/{np.sum((status == 0) & wild)}; "
          f"OK with |γ| ≥ π/2 before wrapping: "
          f"{np.sum((status == 0) & (np.abs(np.asarray(sol.gamma)) >= math.pi / 2))}")
    ok = status == 0
    # (this seed: 11 of the 1024 sets converge, all physical; 2048 sets gave 38.  The seed is
    # fixed, so the count is deterministic: 8 leaves room for a rounding-level change of
    # platform while the periodicity check below still runs on real cycles)
    assert ok.sum() >= 8, "the fuzz should also produce some converged cycles"
    # issue 13: a flag only on a converged cycle; every non-finite number carries a failure
    fatal = np.asarray(is_fatal(status))
    flagged = np.asarray(is_flag(status))
    assert np.all(np.asarray(sol.residual)[flagged] < NEWTON.tol)
    numbers = np.concatenate([np.asarray(sol.state), np.asarray(sol.gamma)[:, None],
                              np.asarray(sol.residual)[:, None],
                              *[np.asarray(a).reshape(N, -1) for a in (
                                  sol.stride.tau0, sol.stride.speed, sol.stride.impulse,
                                  sol.stride.energy_change, sol.modes.eigenvalues)]], axis=1)
    nonfinite = ~np.all(np.isfinite(numbers), axis=1)
    assert np.all(fatal[nonfinite]), collections.Counter(
        jaxgait.status_word(c) for c in status[nonfinite & ~fatal])
    assert not np.any(status == Status.INTERRUPTED)

    # issue 28: only converged elements carry results.  Kinds from the registry, per code
    # (not the library's mask): failed = fatal or pending; flagged = converged, not physical
    kinds = np.array([jaxgait.status_kind(int(c)) for c in status])
    failed = np.isin(kinds, ("fatal", "pending"))
    flag = kinds == "flag"
    assert failed.sum() >= 0.9 * N and flag.sum() >= 4, collections.Counter(kinds)
    results = {"state": np.asarray(sol.state), "gamma": np.asarray(sol.gamma)[:, None],
               "eigenvalues": np.asarray(sol.modes.eigenvalues),
               "max_magnitude": np.asarray(sol.modes.max_magnitude)[:, None],
               "eigenvectors": np.asarray(sol.modes.eigenvectors).reshape(N, -1),
               "jacobian": np.asarray(sol.jacobian).reshape(N, -1),
               "dS_dgamma": np.asarray(sol.dS_dgamma),
               **{k: np.asarray(getattr(sol.stride, k)).reshape(N, -1)
                  for k in ("tau0", "speed", "s", "impulse", "energy_change")}}
    for name, a in results.items():
        assert not np.any(np.isfinite(a[failed])), (
            name, collections.Counter(jaxgait.status_word(c)
                                      for c in status[failed & np.any(np.isfinite(a), 1)]))
        assert np.all(np.isfinite(a[~failed])), name  # converged and flagged: numbers
    # the count the issue found (96 failures with max|z| < 1) is now that of cycles only
    mag = np.asarray(sol.modes.max_magnitude)
    assert np.sum(mag < 1) == np.sum(mag[~failed] < 1)
    # the last iterate, apart: finite for every element solved (the best point of an
    # iteration that starts at the finite guess), θ_CT pinned, and the cycle where converged
    last = np.asarray(sol.last_iterate)
    assert np.all(np.isfinite(last)) and np.all(np.isfinite(np.asarray(sol.last_solved)))
    np.testing.assert_array_equal(last[:, 0], theta)
    np.testing.assert_array_equal(last[~failed], np.asarray(sol.state)[~failed])
    np.testing.assert_array_equal(np.asarray(sol.last_solved)[~failed],
                                  np.asarray(sol.gamma)[~failed])

    x = np.asarray(sol.state)[ok]
    g = np.asarray(sol.gamma)[ok]
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(g))
    assert np.all(np.isfinite(np.asarray(sol.jacobian)[ok]))
    assert np.all(np.isfinite(np.asarray(sol.modes.eigenvalues)[ok]))
    np.testing.assert_array_equal(x[:, 0], theta[ok])  # θ_CT pinned
    # γ enters only through sin/cos; the solver does not reduce it modulo 2π (a library bug,
    # see test_errors.py::test_converged_slope_is_admissible), so check the physical slope
    g_wrapped = np.angle(np.exp(1j * g))
    assert np.all(np.abs(g_wrapped) < math.pi / 2), "a converged slope outside (−π/2, π/2)"
    assert np.all(np.asarray(sol.residual)[ok] < NEWTON.tol)
    assert np.all(np.asarray(sol.stride.status)[ok] == 0)
    assert np.all(np.asarray(sol.stride.impulse)[ok] >= st.NEGATIVE_IMPULSE_TOL)

    # independent re-evaluation of S at the reported cycles, the flagged ones too (their
    # numbers are kept: a cycle of the map, whose stride carries the same flag); a separately
    # jitted vmapped stride in calls of 8 lanes (~15 cycles: two calls), compiled without LLVM
    # optimisation as the library compiles its programs of ≤ 8 lanes (a 64-lane program of
    # its own compiled for ~3× as long; the map it evaluates is the same to rounding, far
    # below PERIODIC_TOL)
    lanes = 8
    f = _jit(jax.vmap(lambda x_, p_: R.stride(x_, p_, OPTIONS)), lanes=lanes)
    idx = np.flatnonzero(ok | flag)
    x = np.asarray(sol.state)[idx]
    pad = np.resize(idx, -(-idx.size // lanes) * lanes)
    p_ok = jax.tree.map(lambda a: jnp.asarray(np.asarray(a)[pad]), params)
    p_ok = p_ok.replace(gamma=np.asarray(sol.gamma)[pad])
    x_pad = jnp.asarray(np.asarray(sol.state)[pad])
    out_s, out_status = [], []
    for start in range(0, pad.size, lanes):
        sl = slice(start, start + lanes)
        r = f(x_pad[sl], jax.tree.map(lambda a: a[sl], p_ok))
        out_s.append(np.asarray(r.state))
        out_status.append(np.asarray(r.status))
    s_next = np.concatenate(out_s)[: idx.size]
    re_status = np.concatenate(out_status)[: idx.size]
    np.testing.assert_array_equal(re_status, status[idx])  # 0, or the cycle's flag
    err = np.max(np.abs(s_next - x), axis=1)
    print(f"fuzz: max |S(x) − x| over the {idx.size} converged cycles ({flag.sum()} flagged): "
          f"{err.max():.1e}")
    assert np.all(err < PERIODIC_TOL), np.sort(err)[-5:]


def test_batch_solve_equals_one_by_one(fuzz):
    """Item 1 of issue 13: a set's status and numbers do not depend on the batch it was solved
    in (without warm_start).  Nine sets of the fuzz — five that converged, and the first of
    each of four failure statuses, "no landing" among them (flights that reach the time limit:
    the ones a batch used to run longer) — are solved again as a batch of their own, by one
    worker.  In the fuzz they shared 64-lane calls and the pool with 1,015 other sets (the
    strides paused and resumed at step budgets set by their lane partners); here every call
    holds only these nine (nine, not eight: more than 8 problems on one worker take the
    fuzz's 64-lane bucket and its compiled programs, see the module text).  (Paused against whole-trial strides: tests/gait/test_queue.py.)
    Tolerance: 1e-9, as for the vmapped solve vs the loop (tests/running/test_batch.py): the
    same Newton iteration in a different fusion order.  (The "failure statuses" picked are
    fell and, with this seed, the two flags: converged cycles, compared as the four; the
    failures — no landing, fell — carry NaN in both batches, issue 28.)"""
    (kw, theta, guess, gamma_guess, _), params, whole, _ = fuzz
    codes = np.asarray(whole.status)
    ok = np.flatnonzero(codes == 0)[:5]
    failures = [int(np.flatnonzero(codes == c)[0]) for c in np.unique(codes[codes != 0])]
    no_landing = int(np.flatnonzero(codes == R.RunningStatus.NO_LANDING)[0])
    others = [i for i in failures if i != no_landing][:3]
    picked = np.concatenate([ok, [no_landing], others])
    assert ok.size >= 2 and len(others) >= 2, jaxgait.status_words(codes[picked])
    assert picked.size > 8, picked.size  # the fuzz's lane bucket (docstring)
    alone = R.find_cycle(jax.tree.map(lambda a: np.asarray(a)[picked], params),
                         theta[picked], guess=guess[picked], gamma_guess=gamma_guess[picked],
                         stride_options=OPTIONS, newton=NEWTON, chunk_size=CHUNK, workers=1,
                         progress=False)
    for j, i in enumerate(picked):
        assert int(alone.status[j]) == codes[i], (
            i, jaxgait.status_word(int(alone.status[j])), jaxgait.status_word(codes[i]))
        if jaxgait.status_kind(codes[i]) in ("ok", "flag"):  # a cycle (flagged or not)
            np.testing.assert_allclose(np.asarray(alone.state[j]), np.asarray(whole.state[i]),
                                       atol=1e-9, rtol=0, err_msg=f"set {i}")
            assert abs(float(alone.gamma[j]) - float(whole.gamma[i])) < 1e-9
        else:  # a failure carries no numbers in either batch, its last iterate apart
            assert np.all(np.isnan(np.asarray(alone.state[j])))
            assert np.isnan(float(alone.modes.max_magnitude[j]))
            assert float(alone.last_iterate[j][0]) == theta[i]
