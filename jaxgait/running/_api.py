"""Validated, batched entry points for the running biped (the library's front door)."""
from __future__ import annotations

import functools
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .._progress import progress_bar
from .._status import Status
from ..hybrid import integrate_phase
from . import _dynamics as dyn
from ._cycle import CycleSolution, NewtonOptions, solve_cycle
from ._params import PARAM_NAMES, RunningParams, default_params, validate
from ._stride import (DEFAULT_OPTIONS, FLIGHT, N_LEDGER, STANCE, StrideOptions, landing,
                      options_for, stance_to_flight,
                      stance_to_takeoff, takeoff_to_stance)

#: default initial estimate (§4 form: θ_F = π − θ_C, Ω_C = −Ω_F = V, γ = 0).  V = 1.6 and
#: l̇_C = 0.8 converged to the half-scissor cycle most often in a survey of 200 random bipeds
#: (10 < K_leg < 40, 0.1 < K_hip < 0.5, 0.3 < θ_CT < 0.6); the paper's l̇_C ≈ 1 also works
#: for the default biped but falls over more often elsewhere.
DEFAULT_GUESS_SPEED = 1.6
DEFAULT_GUESS_LDOT = 0.8


@functools.partial(jax.jit, static_argnames=("stride_options", "newton"))
def _solve_batch(states, gammas, params, stride_options, newton):
    return jax.vmap(lambda x, g, p: solve_cycle(x, g, p, stride_options=stride_options,
                                                newton=newton))(states, gammas, params)


def _as_batch(params: RunningParams) -> tuple[RunningParams, bool]:
    shape = params.batch_shape
    if len(shape) == 0:
        return jax.tree.map(lambda a: jnp.asarray(a)[None], params), False
    if len(shape) != 1:
        raise ValueError(f"params must be unbatched or have one leading batch axis; got {shape}")
    return params, True


def _bucket(n: int, chunk_size: int) -> int:
    b = 1
    while b < n:
        b *= 2
    return min(b, chunk_size)


def find_cycle(params: RunningParams | None = None, theta_ct=0.45, *, guess=None,
               gamma_guess=0.0, speed_guess: float = DEFAULT_GUESS_SPEED,
               ldot_guess: float = DEFAULT_GUESS_LDOT,
               stride_options: StrideOptions | None = None,
               newton: NewtonOptions = NewtonOptions(), chunk_size: int = 256,
               progress: bool | None = None) -> CycleSolution:
    """Steady running cycles (eqs 3–5) for one parameter set or a batch of them.

    **Arguments:**

    - ``params``: :class:`RunningParams`, unbatched or with a leading batch axis ``(B,)``
      (default: the Table 1 biped).
    - ``theta_ct``: take-off stance angle θ_CT, pinned (scalar or ``(B,)``), in (0, π/2).
    - ``guess``: initial take-off state(s) ``(5,)`` or ``(B, 5)``; its θ_C entry is replaced
      by ``theta_ct``.  Default: the paper's estimate θ_F = π − θ_C, Ω_C = −Ω_F =
      ``speed_guess``, l̇_C = ``ldot_guess``, γ = ``gamma_guess``.
    - ``stride_options``, ``newton``: numerical options (default: the zero-slip model when
      every ``mu`` is infinite, else the finite-friction model with 6 take-off variables
      ``(θ_C, θ_F, Ω_C, Ω_F, l̇_C, v_foot)``).
    - ``chunk_size``: the batch is solved in chunks of at most this many sets; one compiled
      function per chunk size is reused (sizes below it are rounded up to a power of two).
    - ``progress``: show a progress bar (default: when there is more than one chunk).

    **Returns:** :class:`CycleSolution` with a leading batch axis if ``params`` (or
    ``theta_ct``/``guess``) was batched.  Read ``status`` per element (:class:`Status`;
    ``OK`` = converged to a physical cycle).  Ctrl-C stops between chunks and returns what was
    computed, the rest marked ``INTERRUPTED``.
    """
    params = default_params() if params is None else validate(params)
    if stride_options is None:
        stride_options = options_for(params)
    n_state = stride_options.state_size
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    theta = np.asarray(theta_ct, dtype=np.float64)
    if np.any(~np.isfinite(theta)) or np.any(theta <= 0) or np.any(theta >= math.pi / 2):
        raise ValueError(f"theta_ct must lie in (0, π/2); got {np.ravel(theta)[:5].tolist()}")
    pb, batched = _as_batch(params)
    n = pb.batch_shape[0]
    sizes = {n} if batched else set()
    if theta.ndim:
        sizes.add(theta.shape[0])
    if guess is not None and np.ndim(guess) == 2:
        sizes.add(np.shape(guess)[0])
    big = max(sizes) if sizes else 1
    if any(s not in (1, big) for s in sizes):
        raise ValueError(f"batch sizes of params, theta_ct and guess disagree: {sorted(sizes)}")
    if n == 1 and big > 1:
        pb = jax.tree.map(lambda a: jnp.broadcast_to(a, (big,)), pb)
        n = big
    batched = batched or big > 1
    theta = np.broadcast_to(theta, (n,))
    if guess is None:
        cols = [theta, np.pi - theta, np.full(n, speed_guess), np.full(n, -speed_guess),
                np.full(n, ldot_guess)] + ([np.zeros(n)] if n_state == 6 else [])
        g = np.stack(cols, axis=1)
    else:
        guess = np.asarray(guess, np.float64)
        if guess.shape[-1] != n_state:
            raise ValueError(f"guess must have {n_state} entries per set for these options, "
                             f"got shape {guess.shape}")
        g = np.array(np.broadcast_to(guess, (n, n_state)))
        if not np.all(np.isfinite(g)):
            raise ValueError("guess must be finite")
        g[:, 0] = theta
    gam = np.broadcast_to(np.asarray(gamma_guess, np.float64), (n,))

    bucket = _bucket(n, chunk_size)
    chunks = list(range(0, n, bucket))
    show = progress if progress is not None else len(chunks) > 1
    results = []
    done = 0
    try:
        for start in progress_bar(chunks, desc="steady cycles", unit="chunk", disable=not show):
            stop = min(start + bucket, n)
            idx = np.arange(start, start + bucket).clip(max=n - 1)
            sol = _solve_batch(jnp.asarray(g[idx]), jnp.asarray(gam[idx]),
                               jax.tree.map(lambda a: a[idx], pb), stride_options, newton)
            results.append(jax.tree.map(lambda a: np.asarray(a)[: stop - start], sol))
            done = stop
    except KeyboardInterrupt:
        warnings.warn(f"interrupted: {done} of {n} cycles computed; the rest are marked "
                      "'interrupted'", stacklevel=2)
        if not results:
            raise
    out = jax.tree.map(lambda *a: np.concatenate(a, axis=0), *results)
    if done < n:
        pad = n - done

        def _fill(a):
            fill = np.full((pad,) + a.shape[1:], np.nan if a.dtype.kind in "fc" else 0,
                           dtype=a.dtype)
            return np.concatenate([a, fill], axis=0)

        out = jax.tree.map(_fill, out)
        out = _set_status(out, done, Status.INTERRUPTED)
    out = jax.tree.map(jnp.asarray, out)
    if not batched:
        out = jax.tree.map(lambda a: a[0], out)
    return out


def _set_status(sol, start, code):
    import equinox as eqx
    status = np.array(sol.status)
    status[start:] = int(code)
    return eqx.tree_at(lambda s: s.status, sol, status)


class CycleTrajectory:
    """Time histories of one stride for plotting (figure 2): flight then stance.

    Attributes (NumPy): ``t``; ``theta_c``, ``theta_f`` (in the labels of the stride's
    *first* take-off, so the curves are continuous), ``l_c`` (length of the leg in contact,
    NaN in flight), ``hip`` (x, y), ``phase`` ("flight"/"stance"), ``tau_b`` and ``tau0``.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)


@functools.partial(jax.jit, static_argnames=("options",))
def _record(x, params, options):
    xs0 = takeoff_to_stance(x, params)
    xf0 = stance_to_flight(xs0, params)
    acc = jnp.zeros(N_LEDGER, dtype=xf0.dtype)
    fl = integrate_phase(FLIGHT, jnp.concatenate([xf0, acc]), params, options.flight,
                         record=True)
    xs_land, *_ = landing(fl.solution.x, params)
    st = integrate_phase(STANCE, jnp.concatenate([xs_land, fl.solution.x[8:]]), params,
                         options.stance, record=True)
    return fl, st


def stride_trajectory(state, params: RunningParams | None = None, *, samples_per_step: int = 4,
                      options: StrideOptions = DEFAULT_OPTIONS) -> CycleTrajectory:
    """Record one stride from take-off ``state`` for plotting (one parameter set).

    The fixed integration steps are refined by re-integrating each step at
    ``samples_per_step`` sub-steps on the host for smooth curves.
    """
    params = default_params() if params is None else validate(params)
    fl, st = _record(jnp.asarray(state, jnp.float64), params, options)

    def dense(traj, phase):
        ts = np.asarray(traj.ts)
        xs = np.asarray(traj.xs)
        keep = np.isfinite(ts) & np.all(np.isfinite(xs), axis=1)
        ts, xs = ts[keep], xs[keep]
        out_t, out_x = [ts[0]], [xs[0]]
        from ..hybrid._tableau import rk_step
        step = jax.jit(lambda x, h: rk_step(phase.vector_field, options.flight.rk if phase is FLIGHT
                                            else options.stance.rk, x, params, h))
        for k in range(len(ts) - 1):
            h = (ts[k + 1] - ts[k]) / samples_per_step
            x = xs[k]
            for j in range(1, samples_per_step + 1):
                x = np.asarray(step(jnp.asarray(x), h))
                out_t.append(ts[k] + j * h)
                out_x.append(x)
        return np.asarray(out_t), np.asarray(out_x)

    tf, xf = dense(fl, FLIGHT)
    ts_, xs_ = dense(st, STANCE)
    tau_b = float(fl.solution.t)
    # stance is in the new labels: new C = old F; map back to old labels for continuity
    th_c_st = xs_[:, 2] - np.pi  # old C = new F  (θ_C_old = θ_F_new − π)
    th_f_st = xs_[:, 1] + np.pi  # old F = new C  (θ_F_old = θ_C_new + π)
    hip_st = np.stack([params.R + (xs_[:, 3] - params.R) * np.cos(xs_[:, 1]),
                       xs_[:, 0] + (xs_[:, 3] - params.R) * np.sin(xs_[:, 1])], axis=1)
    return CycleTrajectory(
        t=np.concatenate([tf, tau_b + ts_]),
        theta_c=np.concatenate([xf[:, 2], th_c_st]),
        theta_f=np.concatenate([xf[:, 3], th_f_st]),
        stance_theta=np.concatenate([np.full(len(tf), np.nan), xs_[:, 1]]),
        l_c=np.concatenate([np.full(len(tf), np.nan), xs_[:, 3]]),
        hip=np.concatenate([xf[:, 0:2], hip_st]),
        phase=np.array(["flight"] * len(tf) + ["stance"] * len(ts_)),
        tau_b=tau_b, tau0=tau_b + float(st.solution.t),
        swing_theta=np.concatenate([np.full(len(tf), np.nan), xs_[:, 2]]),
        params=params, takeoff=np.asarray(state),
    )
