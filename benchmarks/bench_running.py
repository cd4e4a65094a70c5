"""Benchmark: strides, stride Jacobians and steady cycles of the running biped vs a SciPy baseline.

What is timed (library default :class:`StrideOptions`, compile excluded and reported apart):

- strides/s and stride+Jacobian/s (∇S, 5×5 forward mode) at batch 1, 100 and 10,000 — the
  bipeds differ (K_leg ~ U(10, 40), K_hip ~ U(0.1, 0.5), seed 0), all from the default cycle
  state; batch 1 calls the unbatched jitted function, the others ``jit(vmap(·))``;
- steady cycles with eigenvalues (``find_cycle``: work queue over worker threads, default
  guess) at batch 10,000 (and 1) — with the library defaults, with ``warm_start`` (sweeps:
  start from the nearest converged neighbour), and (``--unrolled``) with the RK stages
  unrolled (``scan_stages=False``; run with the persistent compile cache off, see
  ``PhaseOptions``);
- the baseline a Python user would write (``_baseline_scipy.py``): ``solve_ivp`` with events
  on independently derived NumPy equations of motion (or the library's closed forms under
  ``jax.jit``, whichever is faster), a forward-difference Jacobian (6 strides), Newton on
  ``(θ_F, Ω_C, Ω_F, l̇_C, γ)`` with θ_C pinned, ``np.linalg.eigvals`` — on a few bipeds only,
  the per-cycle rate extrapolated; its cycles are checked against the library's.

FLOP accounting: XLA ``cost_analysis`` of one right-hand-side evaluation (primal, one-tangent
JVP, six-tangent JVP; flight and stance; measured alone because cost_analysis counts a loop
body once), times the number of evaluations: per phase ``stages × (num_steps + 1)`` for the
integration (the step that crosses the guard is computed, then rejected) plus
``stages × (event_iterations + 1)`` one-tangent JVPs for the event location (bracketed
Newton) and the IFT correction; guards and resets are not counted (small).  "useful" counts
each lane's own steps, "executed" the batch's slowest lane for every lane (a ``vmap``ped
while loop runs until its slowest lane is done).

With ``--compare PATH`` the steady-cycle batch (library defaults) is also timed with another
checkout of the library (e.g. a copy of the previous main), in the same run: this checkout
(A) and that one (B) each in a worker process (``_compare_worker.py``, which calls only
``jaxgait.running.find_cycle`` on the same random bipeds), after one warm-up call each,
alternately A B A B …; both medians and their ratio go into the table and the JSON
(``compare``).

Usage: ``python benchmarks/bench_running.py [--quick] [--compare PATH] [--out FILE]``.  Writes
``benchmarks/results/running.json`` (``running_quick.json`` with ``--quick``).  Timings on a
shared 2-core machine: best of repeats.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import subprocess
import sys
import tempfile
import time

# Compile times are part of the report: measure them cold, without jaxgait's persistent
# compilation cache, unless --use-compile-cache is given.
if "--use-compile-cache" not in sys.argv:
    os.environ["JAXGAIT_NO_COMPILE_CACHE"] = "1"

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jaxgait  # noqa: E402
from jaxgait import gait  # noqa: E402
from jaxgait.hybrid import integrate_phase  # noqa: E402
from jaxgait.running import (NewtonOptions, RunningModel, RunningParams, StrideOptions,  # noqa: E402
                             find_cycle, stride, stride_and_jacobian)
from jaxgait.running import dynamics as dyn  # noqa: E402
from jaxgait.running.dynamics import (FLIGHT, STANCE, landing, stance_to_flight,  # noqa: E402
                                      takeoff_to_stance)

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import _baseline_scipy as base  # noqa: E402
from _compare_worker import PREFIX as _WORKER_PREFIX  # noqa: E402
from _compare_worker import random_bipeds  # noqa: E402
from _harness import parser, write_result  # noqa: E402

#: the library's default stride options
DEFAULT_OPTIONS = StrideOptions()

X_CYCLE = np.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])  # default cycle, θ_CT = 0.45
THETA_CT = 0.45
#: assumed fp64 peak of this machine: 2 cores × 2.6 GHz × 32 flop/cycle (AVX-512: 2 FMA
#: units × 8 doubles × 2).  The brief's conservative figure (2 × ~16 GFLOP/s) is also quoted.
PEAK_FLOPS = 2 * 2.6e9 * 32
PEAK_FLOPS_CONSERVATIVE = 32e9


def make_params(n, seed=0):
    k_leg, k_hip = random_bipeds(n, seed)  # the same bipeds as the --compare workers
    return RunningParams.create(K_leg=k_leg, K_hip=k_hip)


def best_time(f, *args, repeat=3, inner=1):
    """(seconds of the first call − best, best seconds per call)."""
    t0 = time.perf_counter()
    jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(inner):
            out = f(*args)
        jax.block_until_ready(out)
        best = min(best, (time.perf_counter() - t0) / inner)
    return max(first - best, 0.0), best


# ------------------------------------------------------------------ FLOP accounting
def _cost(f, *a):
    c = jax.jit(f).lower(*a).compile().cost_analysis()
    c = c[0] if isinstance(c, (list, tuple)) else c
    return float(c.get("flops", 0.0)), float(c.get("transcendentals", 0.0))


def rhs_costs():
    p = RunningParams.create()
    x = jnp.asarray(np.linspace(0.3, 1.1, 8))
    out = {}
    for name, vf in (("flight", dyn.flight_vector_field), ("stance", dyn.stance_vector_field)):
        g = lambda y: vf(y, p)  # noqa: E731
        out[name] = {
            "primal": _cost(g, x),
            "jvp1": _cost(lambda y, t: jax.jvp(g, (y,), (t,)), x, x),
            "jvp6": _cost(lambda y, T: jax.vmap(lambda t: jax.jvp(g, (y,), (t,)))(T), x,
                          jnp.ones((6, 8))),
        }
    # cross-check: a batched evaluation costs batch × one
    pb = make_params(100)
    out["flight_batch100_primal"] = _cost(jax.vmap(dyn.flight_vector_field), jnp.ones((100, 8)),
                                          pb)
    return out


def _steps_fn(options):
    def steps(x, p):
        xf0 = stance_to_flight(takeoff_to_stance(x, p), p)
        fl = integrate_phase(FLIGHT, xf0, p, options.flight)
        xs, *_ = landing(fl.x, p)
        st = integrate_phase(STANCE, xs, p, options.stance)
        return fl.num_steps, st.num_steps
    return jax.jit(jax.vmap(steps))


def stride_flops(n_fl, n_st, costs, options, jacobian):
    """FLOPs of one stride per lane, given its accepted step counts (arrays)."""
    tot = 0.0
    for n, ph, opt in ((n_fl, "flight", options.flight), (n_st, "stance", options.stance)):
        s = opt.rk.num_stages
        integ = costs[ph]["jvp6" if jacobian else "primal"][0]
        tot = tot + s * (np.asarray(n) + 1) * integ
        # location (values only) + IFT correction (one JVP; with the Jacobian it carries the 6
        # tangents as well: counted as jvp6)
        tot = tot + s * opt.event_iterations * costs[ph]["jvp1"][0]
        tot = tot + s * costs[ph]["jvp6" if jacobian else "jvp1"][0]
    return tot


# ------------------------------------------------------------------ Newton profile
def _fatal_codes():
    """Host-side ``is_fatal``: the codes whose stride numbers cannot be used are the
    registered codes of kind "fatal" and any code nobody registered."""
    usable = np.array([int(s.member) for s in jaxgait.all_statuses() if s.kind != "fatal"])
    return lambda code: ~np.isin(np.asarray(code), usable)


def newton_profile(params, chunk, options, newton=NewtonOptions()):
    """Host replica of the while-loop Newton (``find_cycle(driver="while")``, i.e.
    :func:`jaxgait.gait.newton_step` under ``lax.while_loop``) on one chunk: per iteration,
    the lanes still iterating, the slowest lane's step counts and the time of the
    (fixed-size) vmapped stride + Jacobian, :func:`jaxgait.gait.evaluate` on the running
    model.  Same trials, acceptance, halving, coarse first stage and trial-time caps as
    ``newton_step``: unknowns ``z = (θ_F, Ω_C, Ω_F, l̇_C, γ)`` with θ_C pinned."""
    B = chunk
    th = THETA_CT
    model = RunningModel(options)
    it = model.for_iterations()  # no energy ledger while iterating, as newton_step
    free = list(model.free)
    n = model.state_size
    two_stage = model.coarse_dt_scale != 1.0
    fatal = _fatal_codes()

    def one(z, p, scale, cap_b, cap_c):
        _, xn, out, st, jac = gait.evaluate(it, z, jnp.asarray(th), p,
                                            dt_scale=scale if two_stage else None,
                                            max_time=(cap_b, cap_c))
        return xn, out.tau_b, out.tau_c, st, jac

    ev = jax.jit(jax.vmap(one))
    solve = jax.jit(jax.vmap(jnp.linalg.solve))
    # ∂(S(x) − x)/∂z: the identity enters the columns of the free state entries only
    ident = np.zeros((n, n))
    ident[free, np.arange(len(free))] = 1.0
    x0, g0 = model.default_guess(None, th)
    z = np.tile(np.asarray(gait.pack(model, x0, g0)), (B, 1))
    score = np.full(B, np.inf)
    step = np.zeros((B, n))
    lam = np.ones(B)
    halv = np.zeros(B, int)
    k = np.zeros(B, int)
    done = np.zeros(B, bool)
    coarse = np.zeros(B, bool)
    tau = np.zeros((B, 2))  # phase durations (flight, stance) of the best point's stride

    def to_x(zt):
        x = np.empty((B, n))
        x[:, model.pinned] = th
        x[:, free] = zt[:, :len(free)]
        return x

    def call(zt, scale, caps):
        return ev(jnp.asarray(zt), params, jnp.asarray(scale), jnp.asarray(caps[:, 0]),
                  jnp.asarray(caps[:, 1]))

    inf_caps = np.full((B, 2), np.inf)
    t0 = time.perf_counter()
    jax.block_until_ready(call(z, np.ones(B), inf_caps))
    compile_s = time.perf_counter() - t0
    rows = []
    for _ in range(newton.max_iterations):
        if done.all():
            break
        first = k == 0
        zt = z + lam[:, None] * step
        t = newton.trial_time_factor * tau + newton.trial_time_margin
        caps = np.where(done[:, None], 0.0,
                        np.where(first[:, None] | ~np.isfinite(t), np.inf, t))
        lane_coarse = coarse & two_stage
        scale = np.where(lane_coarse, model.coarse_dt_scale, 1.0)
        t0 = time.perf_counter()
        xn, tb, tc, st, jac = jax.block_until_ready(call(zt, scale, caps))
        dt = time.perf_counter() - t0
        r = np.asarray(xn) - to_x(zt)
        bad = fatal(st) | ~np.all(np.isfinite(r), 1)
        sc = np.where(bad, np.inf, np.max(np.abs(r), 1))
        stp = np.asarray(solve(jnp.asarray(np.asarray(jac) - ident), jnp.asarray(-r)))
        act = ~done
        acc = ((sc < score) | first) & act
        k = np.where(done, k, k + 1)
        halv = np.where(acc, 0, np.where(done, halv, halv + 1))
        switch = lane_coarse & acc & (sc < newton.coarse_tol)
        poor_guess = two_stage & first & acc & (sc >= newton.coarse_tol)
        score = np.where(switch, newton.coarse_tol, np.where(acc, sc, score))
        step = np.where(acc[:, None], stp, step)
        z = np.where(acc[:, None], zt, z)
        tau = np.where(acc[:, None], np.c_[np.asarray(tb), np.asarray(tc)], tau)
        lam = np.where(acc, 1.0, np.where(done, lam, 0.5 * lam))
        converged = score < newton.tol
        failed_start = first & ~np.isfinite(sc)
        singular = ~np.all(np.isfinite(step), 1) & ~converged & ~failed_start
        out_of_iter = (k >= newton.max_iterations) | (halv > newton.max_halvings)
        # accepted RK steps of the trial strides (the step that crosses the guard excluded)
        dts = np.c_[options.flight.dt * scale, options.stance.dt * scale]
        nst = np.floor(np.c_[np.asarray(tb), np.asarray(tc)] / dts + 1e-9)
        nst = np.where(np.isfinite(nst), nst,
                       np.array([options.flight.max_steps, options.stance.max_steps]))
        rows.append(dict(iteration=len(rows), active=int(act.sum()), seconds=dt,
                         coarse_trials=int((lane_coarse & act).sum()),
                         max_flight_steps=float(nst[act, 0].max()),
                         max_stance_steps=float(nst[act, 1].max()),
                         median_flight_steps=float(np.median(nst[act, 0])),
                         median_stance_steps=float(np.median(nst[act, 1])),
                         failed_trials=int((bad & act).sum())))
        done = done | converged | singular | out_of_iter | failed_start
        coarse = (lane_coarse & ~switch) | poor_guess
    return dict(chunk=B, compile_s=compile_s, iterations=rows,
                converged=int((score < newton.tol).sum()), lane_iterations=k.tolist(),
                lane_converged=(score < newton.tol).tolist())


# ------------------------------------------------------------------ --compare
def _git_describe(root):
    """``commit[+dirty]`` of a checkout, or ``None`` if it is not a git work tree."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


class _Worker:
    """One ``_compare_worker.py`` process timing ``find_cycle`` of the checkout at ``root``."""

    def __init__(self, label, root, args):
        self.label, self.root = label, str(pathlib.Path(root).resolve())
        env = dict(os.environ, PYTHONPATH=self.root)  # that checkout's jaxgait, continuation
        self._err = tempfile.TemporaryFile(mode="w+")
        cmd = [sys.executable, str(HERE / "_compare_worker.py"), "--root", self.root, *args]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._err, text=True, cwd=self.root, env=env)

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith(_WORKER_PREFIX):
                msg = json.loads(line[len(_WORKER_PREFIX):])
                if "error" in msg:
                    raise RuntimeError(f"{self.label} worker: {msg['error']}")
                return msg
        self.proc.wait()
        self._err.seek(0)
        tail = self._err.read()[-4000:]
        raise RuntimeError(f"{self.label} worker ({self.root}) exited with status "
                           f"{self.proc.returncode}:\n{tail}")

    def ready(self):
        return self._read()

    def run(self, result=False):
        self.proc.stdin.write("run+result\n" if result else "run\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
                self.proc.wait(timeout=60)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        self._err.close()


def compare_cycles(other_root, n, chunk, rounds, use_compile_cache, population, seed=0):
    """The steady-cycle benchmark (``find_cycle``, library defaults, the first ``n`` of
    ``population`` random bipeds, as :func:`make_params` draws them) with this checkout (A)
    and the one at ``other_root`` (B), each in its own worker process, timed alternately
    A B A B … ``rounds`` times after one warm-up call each."""
    workers = os.cpu_count() or 1
    n_warm = min(n, 4 * workers * chunk)
    args = ["--cycles", str(n), "--chunk-size", str(chunk), "--theta-ct", str(THETA_CT),
            "--warm-cycles", str(n_warm), "--population", str(population),
            "--seed", str(seed)]
    if use_compile_cache:
        args.append("--use-compile-cache")
    out = dict(cycles=n, chunk_size=chunk, rounds=rounds, order=" ".join(["A B"] * rounds),
               theta_ct=THETA_CT, seed=seed, note="each checkout in its own process (same Python, same "
               "environment, that checkout first on sys.path); find_cycle(params, theta_ct, "
               "chunk_size, progress=False) with the library's default options; one warm-up "
               "call each (compiles), then the timed calls alternate")
    sides = {}
    ws = []
    try:
        for key, root in (("this", HERE.parent), ("other", other_root)):
            w = _Worker(key, root, args)
            ws.append(w)
            info = w.ready()  # one at a time: the warm-ups (compiles) do not overlap
            info.pop("ready", None)
            sides[key] = dict(root=w.root, git=_git_describe(w.root), seconds=[], **info)
            print(f"  {key:5s} {w.root} ({sides[key]['git']}): first call "
                  f"{info['first_call_s']:.1f} s (batch {info['first_call_batch']})", flush=True)
        runs = {}
        for i in range(rounds):
            for w in ws:
                r = w.run(result=(i == 0))
                sides[w.label]["seconds"].append(r["seconds"])
                if i == 0:
                    runs[w.label] = r
                print(f"  round {i + 1}/{rounds} {w.label:5s}: {r['seconds']:8.2f} s  "
                      f"({n / r['seconds']:,.1f} cycles/s, converged {r['converged']}/{n})",
                      flush=True)
    finally:
        for w in ws:
            w.close()
    for key, side in sides.items():
        r = runs[key]
        side.update(median_s=float(np.median(side["seconds"])),
                    min_s=float(np.min(side["seconds"])), converged=r["converged"],
                    status_counts=r["status_counts"],
                    iterations_converged_mean=r["iterations_converged_mean"])
        side["cycles_per_second"] = n / side["median_s"]
    # the same cycles? (lanes converged in both)
    a, b = runs["this"], runs["other"]
    both = (np.asarray(a["status"]) == 0) & (np.asarray(b["status"]) == 0)
    sa, sb = np.atleast_2d(a["state"]), np.atleast_2d(b["state"])
    out["converged_in_both"] = int(both.sum())
    out["max_state_diff"] = float(np.max(np.abs(sa - sb)[both])) if both.any() else None
    out["max_gamma_diff"] = (float(np.max(np.abs(np.subtract(a["gamma"], b["gamma"])[both])))
                             if both.any() else None)
    out.update(this=sides["this"], other=sides["other"])
    #: < 1: this checkout is faster
    out["time_ratio"] = sides["this"]["median_s"] / sides["other"]["median_s"]
    out["no_slower"] = out["time_ratio"] <= 1.0
    return out


# ------------------------------------------------------------------ baseline
def baseline(params, n_cycles, lib_sol, repeat):
    """SciPy rates and agreement with the library's cycles on the first ``n_cycles`` bipeds."""
    kl = np.asarray(params.K_leg)
    kh = np.asarray(params.K_hip)
    b0 = base.Biped(K_leg=float(kl[0]), K_hip=float(kh[0]))
    out = {"stride_s": {}}
    for rhs in ("numpy", "jax"):
        for method in ("DOP853", "RK45"):
            base.stride(X_CYCLE, b0, rhs=rhs, method=method)
            best = math.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                for _ in range(5):
                    base.stride(X_CYCLE, b0, rhs=rhs, method=method)
                best = min(best, (time.perf_counter() - t0) / 5)
            out["stride_s"][f"{rhs}/{method}"] = best
    fastest = min(out["stride_s"], key=out["stride_s"].get)
    rhs, method = fastest.split("/")
    # DOP853 at rtol=atol=1e-11: the Newton tolerance (1e-10) needs strides accurate to 1e-11
    rhs = min(("numpy", "jax"), key=lambda r: out["stride_s"][f"{r}/DOP853"])
    kw = dict(rhs=rhs, method="DOP853", rtol=1e-11, atol=1e-11)
    out["settings"] = dict(kw, fastest_any=fastest,
                           note="DOP853 used for the cycle (accuracy); the fastest right-hand "
                                "side for it is chosen by the stride timing above")
    t0 = time.perf_counter()
    base.fd_jacobian(lambda v: base.stride(v, b0, **kw), X_CYCLE)
    out["stride_fd_jacobian_s"] = time.perf_counter() - t0
    out["stride_dop853_s"] = out["stride_s"][f"{rhs}/DOP853"]
    cyc = []
    guess = np.array([THETA_CT, np.pi - THETA_CT, 1.6, -1.6, 0.8])
    ev0 = base.COUNTER.rhs_evals
    st0 = base.COUNTER.strides
    t0 = time.perf_counter()
    for i in range(n_cycles):
        b = base.Biped(K_leg=float(kl[i]), K_hip=float(kh[i]))
        cyc.append(base.find_cycle(THETA_CT, b, guess, tol=1e-10, **kw))
    t_cyc = time.perf_counter() - t0
    out["cycles"] = n_cycles
    out["cycle_seconds_total"] = t_cyc
    out["seconds_per_cycle"] = t_cyc / n_cycles
    out["strides_per_cycle"] = (base.COUNTER.strides - st0) / n_cycles
    out["rhs_evals_per_cycle"] = (base.COUNTER.rhs_evals - ev0) / n_cycles
    agree = []
    for i, c in enumerate(cyc):
        lib_ok = int(np.asarray(lib_sol.status)[i]) == 0
        row = dict(index=i, K_leg=float(kl[i]), K_hip=float(kh[i]), baseline_converged=c["converged"],
                   baseline_iterations=c["iterations"], library_status=int(np.asarray(lib_sol.status)[i]),
                   library_iterations=int(np.asarray(lib_sol.iterations)[i]))
        if c["converged"] and lib_ok and np.all(np.isfinite(c["jacobian"])):
            row["max_state_diff"] = float(np.max(np.abs(c["state"] - np.asarray(lib_sol.state)[i])))
            row["gamma_diff"] = float(abs(c["gamma"] - float(np.asarray(lib_sol.gamma)[i])))
            ez = np.sort_complex(np.asarray(lib_sol.modes.eigenvalues)[i])
            eb = np.sort_complex(c["eigenvalues"])
            row["max_eigenvalue_diff"] = float(np.max(np.abs(ez - eb)))
            row["max_jacobian_diff"] = float(np.max(np.abs(c["jacobian"] -
                                                           np.asarray(lib_sol.jacobian)[i])))
        agree.append(row)
    out["agreement"] = agree
    return out


def _save(path, res):
    """Write (partial) results, so a long run that fails late keeps what it measured."""
    write_result(path, res, quiet=True)


def _fmt_rate(r):
    return f"{r:12,.0f}" if r >= 10 else f"{r:12.3f}"


def main() -> None:
    ap = parser(__doc__, out_help="default: results/running.json, with --quick "
                                  "results/running_quick.json")
    ap.add_argument("--quick", action="store_true",
                    help="strides at batch 1 and 100 only, 16 cycles, one baseline cycle (< 2 min)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--use-compile-cache", action="store_true",
                    help="keep jaxgait's persistent XLA cache (compile times then mostly loads)")
    ap.add_argument("--cycles", type=int, default=10_000, help="batch of steady cycles")
    ap.add_argument("--chunk-size", type=int, default=64, help="find_cycle lanes per worker")
    ap.add_argument("--baseline-cycles", type=int, default=4)
    ap.add_argument("--unrolled", action="store_true",
                    help="also time cycles with the RK stages unrolled (scan_stages=False)")
    ap.add_argument("--profile", action="store_true",
                    help="also profile one chunk of the vmapped while-loop Newton (solve_cycle)")
    ap.add_argument("--compare", metavar="PATH", default=None,
                    help="also time the same steady-cycle batch with the checkout at PATH "
                         "(e.g. a copy of the previous main), this checkout and that one each "
                         "in a worker process, alternately; reports both medians and the ratio")
    ap.add_argument("--compare-rounds", type=int, default=None,
                    help="timed calls per checkout with --compare (default 5 with --quick, "
                         "else 3)")
    ap.add_argument("--compare-cycles", type=int, default=None,
                    help="batch for --compare (default: the steady-cycle batch)")
    a = ap.parse_args()
    if a.use_compile_cache:
        jaxgait.enable_compile_cache()
    if a.compare and not (pathlib.Path(a.compare) / "jaxgait" / "__init__.py").is_file():
        ap.error(f"--compare {a.compare}: no jaxgait package there")
    batches = (1, 100) if a.quick else (1, 100, 10_000)
    n_cyc = 16 if a.quick else a.cycles
    n_base = 1 if a.quick else a.baseline_cycles
    out_path = pathlib.Path(a.out) if a.out else (
        pathlib.Path(__file__).parent / "results" / ("running_quick.json" if a.quick
                                                     else "running.json"))
    opts = DEFAULT_OPTIONS
    pmax = make_params(max(max(batches), n_cyc))
    res = {"options": repr(opts), "quick": a.quick}
    t_start = time.perf_counter()

    # ---------------------------------------------------------------- FLOP model
    costs = rhs_costs()
    res["rhs_cost_analysis"] = {k: v for k, v in costs.items()}
    steps = _steps_fn(opts)

    # ---------------------------------------------------------------- strides, Jacobians
    print(f"stride / stride+Jacobian, library default {opts}", flush=True)
    rows = []
    for kind, fn in (("stride", stride), ("stride+jacobian", stride_and_jacobian)):
        jit1 = jax.jit(lambda x, p, f=fn: f(x, p, opts))
        jitb = jax.jit(jax.vmap(lambda x, p, f=fn: f(x, p, opts)))
        for B in batches:
            pb = pmax[:B] if B > 1 else pmax[0]
            xb = jnp.broadcast_to(jnp.asarray(X_CYCLE), (B, 5)) if B > 1 else jnp.asarray(X_CYCLE)
            f = jitb if B > 1 else jit1
            comp, best = best_time(f, xb, pb, repeat=a.repeat if B < 10_000 else 1,
                                   inner=20 if B == 1 else 1)
            nfl, nst = steps(jnp.broadcast_to(jnp.asarray(X_CYCLE), (B, 5)), pmax[:B])
            nfl, nst = np.asarray(nfl), np.asarray(nst)
            jacb = kind != "stride"
            useful = float(np.sum(stride_flops(nfl, nst, costs, opts, jacb)))
            execd = B * float(stride_flops(nfl.max(), nst.max(), costs, opts, jacb))
            row = dict(kind=kind, batch=B, seconds=best, per_second=B / best, compile_s=comp,
                       mean_steps=[float(nfl.mean()), float(nst.mean())],
                       max_steps=[int(nfl.max()), int(nst.max())],
                       useful_flops=useful, executed_flops=execd,
                       useful_flop_rate=useful / best, executed_flop_rate=execd / best)
            rows.append(row)
            print(f"  {kind:16s} B={B:6d}: {B / best:10,.0f}/s  ({best * 1e3:9.2f} ms/call, "
                  f"compile {comp:5.1f} s)  steps mean {nfl.mean():.1f}+{nst.mean():.1f} max "
                  f"{nfl.max()}+{nst.max()}  {useful / best / 1e9:.2f} GFLOP/s useful, "
                  f"{execd / best / 1e9:.2f} executed", flush=True)
    res["strides"] = rows
    _save(out_path, res)

    # ---------------------------------------------------------------- steady cycles
    workers = os.cpu_count() or 1
    print(f"steady cycles with eigenvalues: find_cycle(chunk_size={a.chunk_size}), "
          f"{workers} worker threads", flush=True)
    unrolled = dataclasses.replace(
        opts, flight=dataclasses.replace(opts.flight, scan_stages=False),
        stance=dataclasses.replace(opts.stance, scan_stages=False))
    variants = [("default", opts, False), ("warm start", opts, True)]
    if a.unrolled:
        variants += [("unrolled stages", unrolled, False),
                     ("unrolled + warm start", unrolled, True)]
    cyc_rows = []
    sol_big = None
    for label, vopts, warm in variants:
        for B in ((1, n_cyc) if (label == "default" and not a.quick) else (n_cyc,)):
            pb = pmax[:B] if B > 1 else pmax[0]
            kw = dict(chunk_size=a.chunk_size, stride_options=vopts, warm_start=warm)
            # first call: compiles the Newton step (both lane counts) and the finish step
            n_warm = min(B, 4 * workers * a.chunk_size) if B > 1 else 1
            warm_p = pmax[:n_warm] if B > 1 else pmax[0]
            t0 = time.perf_counter()
            jax.block_until_ready(find_cycle(warm_p, THETA_CT, progress=False, **kw).state)
            t_first = time.perf_counter() - t0
            reps = a.repeat if B == 1 else 1
            best = math.inf
            for _ in range(reps):
                t0 = time.perf_counter()
                sol = find_cycle(pb, THETA_CT, progress=B > 1 and not a.quick, **kw)
                jax.block_until_ready(sol.state)
                best = min(best, time.perf_counter() - t0)
            status = np.atleast_1d(np.asarray(sol.status))
            its = np.atleast_1d(np.asarray(sol.iterations))
            ok = status == 0
            st_counts = {int(k): int(v) for k, v in zip(*np.unique(status, return_counts=True))}
            useful = 0.0
            if ok.any():
                xs_ok = np.atleast_2d(np.asarray(sol.state))[ok]
                pok = pmax[:B][jnp.asarray(np.nonzero(ok)[0])] if B > 1 else pmax[:1]
                pok = pok.replace(gamma=jnp.asarray(np.atleast_1d(np.asarray(sol.gamma))[ok]))
                nfl, nst = steps(jnp.asarray(xs_ok), pok)
                per_lane = stride_flops(np.asarray(nfl), np.asarray(nst), costs, vopts, True)
                useful = float(np.sum(per_lane * its[ok]))
            row = dict(variant=label, batch=B, chunk_size=a.chunk_size, workers=workers,
                       warm_start=warm, scan_stages=vopts.stance.scan_stages, seconds=best,
                       cycles_per_second=B / best,
                       first_call_seconds=t_first, first_call_batch=n_warm,
                       compile_s=max(t_first - n_warm * best / B, 0.0),
                       status_counts=st_counts, converged=int(ok.sum()),
                       iterations_converged=dict(
                           mean=float(its[ok].mean()) if ok.any() else None,
                           max=int(its[ok].max()) if ok.any() else None,
                           hist={int(k): int(v) for k, v in
                                 zip(*np.unique(its[ok], return_counts=True))}),
                       iterations_all_mean=float(its.mean()),
                       useful_flops_converged=useful, useful_flop_rate=useful / best)
            cyc_rows.append(row)
            print(f"  {label:22s} B={B:6d}: {B / best:10,.1f} cycles/s  ({best:8.2f} s; "
                  f"compile ~{row['compile_s']:.0f} s)  converged {ok.sum()}/{B}  status "
                  f"{st_counts}  iterations (converged) mean "
                  f"{row['iterations_converged']['mean']}", flush=True)
            if B == n_cyc and label == "default":
                sol_big = sol
            res["cycles"] = cyc_rows
            _save(out_path, res)

    # ---------------------------------------------------------------- --compare
    cmp = None
    if a.compare is not None:
        n_cmp = a.compare_cycles or n_cyc
        rounds = a.compare_rounds or (5 if a.quick else 3)
        print(f"steady cycles, this checkout (A) vs {a.compare} (B): {n_cmp} bipeds, "
              f"{rounds} rounds A B ...", flush=True)
        cmp = compare_cycles(a.compare, n_cmp, a.chunk_size, rounds, a.use_compile_cache,
                             population=max(max(batches), n_cyc, n_cmp))
        res["compare"] = cmp
        _save(out_path, res)
        print(f"  median A {cmp['this']['median_s']:.2f} s, B {cmp['other']['median_s']:.2f} s: "
              f"A/B time ratio {cmp['time_ratio']:.3f} "
              f"({'no slower' if cmp['no_slower'] else 'SLOWER'}); same cycles: max |Δx| "
              f"{cmp['max_state_diff']}, |Δγ| {cmp['max_gamma_diff']} over "
              f"{cmp['converged_in_both']} lanes converged in both", flush=True)

    # ---------------------------------------------------------------- baseline
    print(f"SciPy baseline on {n_base} bipeds ...", flush=True)
    bl = baseline(pmax, n_base, sol_big, repeat=a.repeat)
    res["baseline"] = bl
    _save(out_path, res)
    print(f"  stride: " + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in bl["stride_s"].items()))
    print(f"  cycle: {bl['seconds_per_cycle']:.2f} s/cycle ({bl['strides_per_cycle']:.0f} strides, "
          f"{bl['rhs_evals_per_cycle']:.0f} RHS evals per cycle)")
    for r in bl["agreement"]:
        print(f"  agreement #{r['index']}: {r}")

    # ---------------------------------------------------------------- Newton profile
    if a.profile:
        print(f"Newton profile (host replica of solve_cycle, one chunk of {a.chunk_size}) ...",
              flush=True)
        prof = newton_profile(pmax[:a.chunk_size], a.chunk_size, opts)
        res["newton_profile"] = prof
        tot = sum(r["seconds"] for r in prof["iterations"])
        lane_its = sum(r["active"] for r in prof["iterations"])
        exec_its = len(prof["iterations"]) * a.chunk_size
        print(f"  {len(prof['iterations'])} iterations, {tot:.1f} s; lanes still iterating: "
              f"{lane_its}/{exec_its} lane-iterations ({lane_its / exec_its:.0%}); converged "
              f"{prof['converged']}/{a.chunk_size}")
        # the replica against the library (the same first bipeds, default cycle batch)
        m = min(a.chunk_size, n_cyc)
        lib_its = np.atleast_1d(np.asarray(sol_big.iterations))[:m]
        same = int(np.sum(np.asarray(prof["lane_iterations"][:m]) == lib_its))
        prof["lanes_same_iterations_as_find_cycle"] = [same, m]
        print(f"  replica vs find_cycle on the first {m} bipeds: the same number of trials on "
              f"{same}/{m} lanes", flush=True)
        for r in prof["iterations"]:
            print(f"   it {r['iteration']:2d}: active {r['active']:4d}  {r['seconds'] * 1e3:7.0f} ms"
                  f"  steps max {r['max_flight_steps']:4.0f}+{r['max_stance_steps']:4.0f}"
                  f"  median {r['median_flight_steps']:4.0f}+{r['median_stance_steps']:4.0f}"
                  f"  failed trial strides {r['failed_trials']}")
        # cost of one fixed-size stride+Jacobian at a few lane counts (compaction potential)
        comp = {}
        for nb in (32, a.chunk_size):
            f = jax.jit(jax.vmap(lambda x, p: stride_and_jacobian(x, p, opts)))
            c, b = best_time(f, jnp.broadcast_to(jnp.asarray(X_CYCLE), (nb, 5)), pmax[:nb],
                             repeat=a.repeat)
            comp[nb] = b
        res["stride_jacobian_seconds_by_lanes"] = comp
        print(f"  one stride+Jacobian call at the cycle state: " +
              ", ".join(f"{k} lanes {v * 1e3:.0f} ms" for k, v in comp.items()))

    # ---------------------------------------------------------------- summary
    big = next(r for r in cyc_rows if r["variant"] == "default" and r["batch"] == n_cyc)
    best_row = max((r for r in cyc_rows if r["batch"] == n_cyc),
                   key=lambda r: r["cycles_per_second"])
    rate_lib = big["cycles_per_second"]
    rate_base = 1.0 / bl["seconds_per_cycle"]
    srow = {r["batch"]: r for r in rows if r["kind"] == "stride"}
    jrow = {r["batch"]: r for r in rows if r["kind"] == "stride+jacobian"}
    summary = dict(
        cycles_batch=n_cyc, cycles_per_second=rate_lib,
        baseline_cycles_per_second=rate_base, cycle_speedup=rate_lib / rate_base,
        target_speedup=1000, speedup_met=rate_lib / rate_base >= 1000,
        seconds_for_10000_cycles=10_000 / rate_lib, target_seconds=30,
        time_target_met=10_000 / rate_lib < 30,
        best_variant=best_row["variant"], best_cycles_per_second=best_row["cycles_per_second"],
        best_cycle_speedup=best_row["cycles_per_second"] / rate_base,
        best_seconds_for_10000_cycles=10_000 / best_row["cycles_per_second"],
        stride_speedup={B: srow[B]["per_second"] * bl["stride_dop853_s"] for B in srow},
        jacobian_speedup={B: jrow[B]["per_second"] * bl["stride_fd_jacobian_s"] for B in jrow},
        peak_flops_assumed=PEAK_FLOPS, peak_flops_conservative=PEAK_FLOPS_CONSERVATIVE,
    )
    if cmp is not None:
        summary.update(compare_path=cmp["other"]["root"], compare_time_ratio=cmp["time_ratio"],
                       compare_no_slower=cmp["no_slower"],
                       compare_median_s={"this": cmp["this"]["median_s"],
                                         "other": cmp["other"]["median_s"]})
    res["summary"] = summary
    res["wall_seconds"] = time.perf_counter() - t_start
    res.update(persistent_compile_cache=a.use_compile_cache,
               timing_note=f"best of {a.repeat} (single run for the large cycle batch) on a "
                           "shared machine: other engineers' tests ran concurrently")

    print("\n" + "=" * 100)
    print(f"{'what':22s} {'batch':>6s} {'rate /s':>12s} {'vs SciPy':>9s} {'compile s':>9s} "
          f"{'GFLOP/s useful':>14s} {'(exec)':>7s} {'% peak':>7s}")
    for r in rows:
        bs = bl["stride_dop853_s"] if r["kind"] == "stride" else bl["stride_fd_jacobian_s"]
        print(f"{r['kind']:22s} {r['batch']:6d} {_fmt_rate(r['per_second'])} "
              f"{r['per_second'] * bs:8.0f}× {r['compile_s']:9.1f} "
              f"{r['useful_flop_rate'] / 1e9:14.2f} {r['executed_flop_rate'] / 1e9:7.2f} "
              f"{100 * r['executed_flop_rate'] / PEAK_FLOPS:6.2f}%")
    for r in cyc_rows:
        print(f"{'cycles: ' + r['variant']:22s} {r['batch']:6d} {_fmt_rate(r['cycles_per_second'])} "
              f"{r['cycles_per_second'] / rate_base:8.1f}× {r['compile_s']:9.1f} "
              f"{r['useful_flop_rate'] / 1e9:14.2f} {'':>7s} "
              f"{100 * r['useful_flop_rate'] / PEAK_FLOPS:6.2f}%")
    if cmp is not None:
        for key, tag in (("this", "A this checkout"), ("other", "B --compare")):
            c = cmp[key]
            print(f"{'cycles: ' + tag:22s} {cmp['cycles']:6d} {_fmt_rate(c['cycles_per_second'])} "
                  f"{c['cycles_per_second'] / rate_base:8.1f}×  median {c['median_s']:.2f} s of "
                  f"{len(c['seconds'])} ({c['git']})")
        print(f"{'cycles: A/B time':22s} {cmp['cycles']:6d} {cmp['time_ratio']:12.3f}  "
              f"({'A no slower than B' if cmp['no_slower'] else 'A SLOWER than B'}; B = "
              f"{cmp['other']['root']})")
    print(f"{'SciPy stride':22s} {1:6d} {_fmt_rate(1 / bl['stride_dop853_s'])} "
          f"({bl['settings']['rhs']} RHS, DOP853 1e-11)")
    print(f"{'SciPy stride+FD jac':22s} {1:6d} {_fmt_rate(1 / bl['stride_fd_jacobian_s'])}")
    print(f"{'SciPy cycle+eig':22s} {1:6d} {_fmt_rate(rate_base)} "
          f"(extrapolated from {n_base} cycle(s))")
    print(f"\ntarget: cycles ≥ 1000× baseline at batch {n_cyc}: {summary['cycle_speedup']:.1f}× "
          f"({'met' if summary['speedup_met'] else 'NOT met'}); 10,000 cycles in "
          f"{summary['seconds_for_10000_cycles']:.0f} s (target < 30 s: "
          f"{'met' if summary['time_target_met'] else 'NOT met'}); fastest variant "
          f"({summary['best_variant']}): {summary['best_cycle_speedup']:.1f}×, "
          f"{summary['best_seconds_for_10000_cycles']:.0f} s")
    print(f"peak assumed {PEAK_FLOPS / 1e9:.0f} GFLOP/s (2 cores × 2.6 GHz × 32 flop/cycle, "
          f"AVX-512 FMA); conservative {PEAK_FLOPS_CONSERVATIVE / 1e9:.0f} GFLOP/s")
    _save(out_path, res)
    print(f"wrote {out_path}  (total {res['wall_seconds']:.0f} s)")


if __name__ == "__main__":
    main()
