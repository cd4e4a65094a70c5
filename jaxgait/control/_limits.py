"""Stumbling limits and basins of the nonlinear stride map (McGeer 1989 §10).

"How much abuse can passive running really take?"  A perturbation ``a·d`` along a direction
``d`` (e.g. the totter eigenvector, :func:`~jaxgait.control.mode_direction`) survives when
``N`` strides from ``x* + a·d`` end in no failure status (:func:`~jaxgait.control.transient`'s
rule: fatal, non-finite, or one of ``stop_on``).  The *stumbling limit* along ``d`` is the
largest such amplitude, found by bisection on ``a`` — all directions' bisection steps
together: each step is one batched call of the jitted transient over every direction.  A
*basin slice* maps survival over a 2-D grid of perturbations ``a₁d₁ + a₂d₂`` (thousands of
trajectories, in chunks of one compiled batch size).

Bisection assumes one crossing from survival to failure along each ray.  Where survival is not
monotone in the amplitude (a basin boundary that folds back, figure-16-like transients that
survive a larger kick) it brackets *a* crossing, not necessarily the first: the basin slice
shows which.
"""
from __future__ import annotations

import equinox as eqx
import numpy as np

from .._progress import progress_bar
from .._status import Status
from ._derivatives import Linearisation
from ._transient import _gain_and_controls, _positive_int, _run_batch


class StumblingLimits(eqx.Module):
    """Largest surviving amplitudes along directions (host-side NumPy).

    - ``directions`` ``(D, n)``: as given (not normalised: amplitudes are multiples of them);
    - ``amplitude`` ``(D,)``: the largest amplitude found to survive ``strides`` strides (the
      bisection's lower bracket; ``max_amplitude`` if that survived, 0 if none was tried
      below the first failure);
    - ``upper`` ``(D,)``: the smallest amplitude found to fail (``inf``: none up to
      ``max_amplitude``); the limit lies in ``[amplitude, upper]``;
    - ``status``, ``failed_at`` ``(D,)``: the failure at ``upper`` (its status and stride;
      ``OK`` and −1 where nothing failed);
    - ``strides``, ``max_amplitude``, ``iterations``; ``closed_loop``.
    """

    directions: np.ndarray
    amplitude: np.ndarray
    upper: np.ndarray
    status: np.ndarray
    failed_at: np.ndarray
    strides: int = eqx.field(static=True)
    max_amplitude: float = eqx.field(static=True)
    iterations: int = eqx.field(static=True)
    closed_loop: bool = eqx.field(static=True)

    @property
    def limit(self):
        """Midpoint of the final bracket (``max_amplitude`` where nothing failed)."""
        return np.where(np.isfinite(self.upper), 0.5 * (self.amplitude + self.upper),
                        self.amplitude)


def _directions(lin, directions):
    n = lin.state.shape[0]
    d = np.atleast_2d(np.asarray(directions, np.float64))
    if d.ndim != 2 or d.shape[1] != n or d.shape[0] == 0:
        raise ValueError(f"directions must have shape (n,) or (D, n) with n = {n}, got "
                         f"{np.shape(directions)}")
    if not np.all(np.isfinite(d)) or np.any(np.linalg.norm(d, axis=1) == 0):
        raise ValueError("directions must be finite and non-zero")
    return d


def stumbling_limits(lin: Linearisation, directions, *, strides: int, max_amplitude: float,
                     gain=None, controls=None, iterations: int = 12, stop_on=(),
                     progress: bool | None = None) -> StumblingLimits:
    """The largest amplitude along each direction that survives ``strides`` strides, by
    bisection on ``(0, max_amplitude]``, all directions at once.

    **Arguments:** ``lin`` (:class:`~jaxgait.control.Linearisation`); ``directions``
    ``(D, n)`` (or ``(n,)``); ``strides`` N; ``max_amplitude`` > 0, the bracket's top (tried
    first); ``gain``/``controls``/``stop_on`` as for :func:`~jaxgait.control.transient`
    (``None``: open loop); ``iterations``: bisection steps after the first call (the bracket
    shrinks to ``max_amplitude / 2**iterations``).

    **Returns:** :class:`StumblingLimits`.  Each step is one batched call over the ``D``
    directions (one compilation per ``D``).  Ctrl-C keeps the brackets reached so far.
    """
    if not isinstance(lin, Linearisation):
        raise ValueError("lin must be a Linearisation (jaxgait.control.linearise)")
    strides = _positive_int("strides", strides)
    iterations = _positive_int("iterations", iterations)
    if not (np.isfinite(max_amplitude) and max_amplitude > 0):
        raise ValueError(f"max_amplitude must be a positive finite number, got {max_amplitude}")
    names, K, c_star, _ = _gain_and_controls(lin, gain, controls)
    stop_on = tuple(int(c) for c in stop_on)
    d = _directions(lin, directions)
    D = d.shape[0]
    lo = np.zeros(D)
    hi = np.full(D, float(max_amplitude))
    status = np.full(D, int(Status.OK), np.int32)
    failed_at = np.full(D, -1)
    upper = np.full(D, np.inf)
    show = progress if progress is not None else True
    bar = progress_bar(range(iterations + 1), desc="stumbling limits", unit="step",
                       disable=not show)
    try:
        for it in bar:
            a = hi if it == 0 else 0.5 * (lo + hi)
            out = _run_batch(lin, names, K, c_star, a[:, None] * d, strides, stop_on, D,
                             False, "")
            st, fa, done = out[4], out[5], out[6]
            if done < D:
                raise KeyboardInterrupt
            ok = st == Status.OK
            if it == 0:
                lo = np.where(ok, a, lo)
                hi = np.where(ok, a, hi)
            else:
                lo = np.where(ok & np.isfinite(upper), a, lo)
                hi = np.where(ok | ~np.isfinite(upper), hi, a)
            fail = ~ok
            upper = np.where(fail, a, upper)
            status = np.where(fail, st, status).astype(np.int32)
            failed_at = np.where(fail, fa, failed_at)
            if it == 0 and np.all(ok):
                break
    except KeyboardInterrupt:
        pass
    finally:
        bar.close()
    return StumblingLimits(directions=d, amplitude=lo, upper=upper, status=status,
                           failed_at=failed_at, strides=strides,
                           max_amplitude=float(max_amplitude), iterations=iterations,
                           closed_loop=bool(np.any(K != 0)))


class BasinSlice(eqx.Module):
    """Survival over a 2-D slice of perturbations ``a₁d₁ + a₂d₂`` (host-side NumPy).

    - ``amplitudes1`` ``(G1,)``, ``amplitudes2`` ``(G2,)``; ``directions`` ``(2, n)``;
    - ``status`` ``(G2, G1)``: the first failure's status (``OK``: survived all strides;
      ``INTERRUPTED``: not computed); ``survived`` ``(G2, G1)``: strides completed;
    - ``final_deviation`` ``(G2, G1)``: max-abs entry of ``x_N − x*`` (NaN where failed; small:
      back on the cycle);
    - ``strides``; ``closed_loop``.
    """

    amplitudes1: np.ndarray
    amplitudes2: np.ndarray
    directions: np.ndarray
    status: np.ndarray
    survived: np.ndarray
    final_deviation: np.ndarray
    strides: int = eqx.field(static=True)
    closed_loop: bool = eqx.field(static=True)

    @property
    def survival_fraction(self) -> float:
        return float(np.mean(self.status == Status.OK))


def basin_slice(lin: Linearisation, directions, amplitudes1, amplitudes2, *, strides: int,
                gain=None, controls=None, stop_on=(), chunk_size: int = 1024,
                progress: bool | None = None) -> BasinSlice:
    """Failure statuses and strides survived over the grid ``a₁d₁ + a₂d₂``,
    ``a₁ ∈ amplitudes1``, ``a₂ ∈ amplitudes2`` (``directions`` ``(2, n)``), each point a
    ``strides``-stride transient (open loop, or closed loop with ``gain``).  All grid points go
    through the one jitted transient in chunks of ``chunk_size`` (one compilation; the last
    chunk padded); a progress bar; Ctrl-C keeps the chunks done (the rest ``INTERRUPTED``).

    **Returns:** :class:`BasinSlice` (arrays ``(len(amplitudes2), len(amplitudes1))``).
    """
    if not isinstance(lin, Linearisation):
        raise ValueError("lin must be a Linearisation (jaxgait.control.linearise)")
    strides = _positive_int("strides", strides)
    chunk_size = _positive_int("chunk_size", chunk_size)
    d = _directions(lin, directions)
    if d.shape[0] != 2:
        raise ValueError(f"directions must be two directions (2, n), got {d.shape[0]}")
    a1 = np.asarray(amplitudes1, np.float64).ravel()
    a2 = np.asarray(amplitudes2, np.float64).ravel()
    if a1.size == 0 or a2.size == 0 or not (np.all(np.isfinite(a1)) and np.all(np.isfinite(a2))):
        raise ValueError("amplitudes1 and amplitudes2 must be non-empty and finite")
    names, K, c_star, _ = _gain_and_controls(lin, gain, controls)
    g1, g2 = np.meshgrid(a1, a2)
    dx = g1.ravel()[:, None] * d[0] + g2.ravel()[:, None] * d[1]
    show = progress if progress is not None else True
    states, _, _, _, status, failed, _ = _run_batch(
        lin, names, K, c_star, dx, strides, tuple(int(c) for c in stop_on), chunk_size, show,
        "basin slice")
    survived = np.where(failed < 0, strides, failed)
    survived = np.where(status == Status.INTERRUPTED, 0, survived)
    final = np.max(np.abs(states[:, -1] - lin.state), axis=-1)
    shape = g1.shape
    return BasinSlice(amplitudes1=a1, amplitudes2=a2, directions=d,
                      status=status.reshape(shape), survived=survived.reshape(shape),
                      final_deviation=final.reshape(shape), strides=strides,
                      closed_loop=bool(np.any(K != 0)))
