"""Validated, batched entry points for the running biped (the library's front door)."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..gait import CycleSolution, NewtonOptions
from ..gait import find_cycle as gait_find_cycle
from ..hybrid import integrate_phase
from ._model import DEFAULT_GUESS_LDOT, DEFAULT_GUESS_SPEED, running_model
from ._params import RunningParams, default_params, validate
from ._stride import (DEFAULT_OPTIONS, FLIGHT, N_LEDGER, STANCE, StrideOptions, landing,
                      stance_to_flight, takeoff_to_stance)



def find_cycle(params: RunningParams | None = None, theta_ct=0.45, *, guess=None,
               gamma_guess=0.0, speed_guess: float = DEFAULT_GUESS_SPEED,
               ldot_guess: float = DEFAULT_GUESS_LDOT,
               stride_options: StrideOptions | None = None,
               newton: NewtonOptions = NewtonOptions(), driver: str = "queue",
               chunk_size: int = 64, workers: int | None = None, warm_start: bool = False,
               progress: bool | None = None, throw: bool = False,
               gaits=None) -> CycleSolution:
    """Steady running cycles (eqs 3–5) for one parameter set or a batch of them.

    :func:`jaxgait.gait.find_cycle` on :class:`RunningModel` (see there for ``driver``,
    ``chunk_size``, ``workers``, ``warm_start``, ``progress``, ``throw`` and ``gaits``).
    Each converged cycle's ``gait`` labels it (``RunningModel.gait_names``): 0 forward
    running (V > 0), 1 backward running (V < 0), 2 hopping in place (|V| < 1e-6, the
    degenerate fixed points of the README's known limitations); ``gaits=("forward
    running",)`` flags the others ``OTHER_GAIT``.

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
    - ``chunk_size``: lanes per worker (at most; a smaller batch rounds up to a lane bucket,
      2, 8, 64, 512 or 4096, so batches of other sizes share its compilation;
      on 2 cores 64 lanes solved 3,000 random bipeds 14 % faster than 128, 256 was slower).

    **Returns:** :class:`~jaxgait.gait.CycleSolution` with a leading batch axis if
    ``params`` (or ``theta_ct``/``guess``) was batched.  Read ``status`` per element
    (``OK`` = converged to a physical cycle).  Ctrl-C stops after the Newton trial in
    progress and returns every cycle already solved, the rest marked ``INTERRUPTED``.
    """
    from .._validate import model_params, pinned, real

    params = default_params() if params is None else model_params(running_model(), params)
    model = running_model(params, stride_options)
    pinned(model, theta_ct)  # strings, NaN, outside (0, π/2): refused naming theta_ct
    for name, v in (("speed_guess", speed_guess), ("ldot_guess", ldot_guess)):
        real(name, v, ndim=(0,))
    if guess is None:
        th = np.asarray(theta_ct, np.float64)
        if th.ndim > 1 or th.size == 0:
            raise ValueError(f"theta_ct must be a scalar or a non-empty 1-D array, got shape "
                             f"{th.shape}")
        cols = [np.pi - th, np.full(th.shape, speed_guess), np.full(th.shape, -speed_guess),
                np.full(th.shape, ldot_guess)] + ([np.zeros(th.shape)]
                                                  if model.state_size == 6 else [])
        guess = np.stack([th] + cols, axis=-1)
    return gait_find_cycle(model, params, theta_ct, guess=guess, solved_guess=gamma_guess,
                           driver=driver, newton=newton, chunk_size=chunk_size,
                           workers=workers, warm_start=warm_start, progress=progress,
                           throw=throw, gaits=gaits)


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


@functools.partial(jax.jit, static_argnames=("phase", "phase_options"))
def _substep(x, h, params, phase, phase_options):
    """One RK step of ``phase`` (compiled once per phase and options, not per call: the
    parameters are an argument)."""
    from ..hybrid import rk_step

    return rk_step(phase.vector_field, phase_options.rk, x, params, h, phase.dynamic_size)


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
        phase_options = options.flight if phase is FLIGHT else options.stance
        for k in range(len(ts) - 1):
            h = (ts[k + 1] - ts[k]) / samples_per_step
            x = xs[k]
            for j in range(1, samples_per_step + 1):
                x = np.asarray(_substep(jnp.asarray(x), h, params, phase, phase_options))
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
