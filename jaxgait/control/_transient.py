"""Transients of the nonlinear stride map, open or closed loop (McGeer 1989 §10, figs 15–16).

From a perturbed take-off state ``x_0 = x* + Δx_0`` the stride map is iterated ``N`` times;
in closed loop the control for stride ``k`` is set from the state measured at that stride's
take-off only (§9: "one need measure the state variables only at take-off"),

    c_k = c* − K (x_k − x*),        x_{k+1} = S(x_k; c_k)

with ``K`` the gain of :func:`~jaxgait.control.lqr` (eq 26); ``K = 0`` is the open loop.  The
linearised prediction beside it is ``Δx_k = Mᵏ Δx_0`` with ``M = A`` (open) or ``A − BK``
(closed loop; eq 23).

One jitted ``lax.scan`` over the strides per (model, N, controls), ``vmap``-ped over the
initial perturbations: open and closed loop share it (the gain is an input).  Each trajectory
carries a status: the first stride whose status is fatal (or one of ``stop_on``), or whose
next state is not finite, ends it — its code and stride are recorded, the state after it is
NaN and the later strides are not run (``ControlStatus.NOT_RUN``; the lane computes a dummy
stride at the cycle so that it costs no more than a live one).  Flags (for the runner: swing
clearance, a negative landing impulse) are recorded per stride and do not end a trajectory
unless listed in ``stop_on`` (figure 16a's transient has negative impulses: the zero-slip
model goes on; the finite-friction model, figure 16b, has none).

The strides run with ``hooks(model).for_iterations()`` (same next state, without work that does not
feed back into the motion, e.g. the runner's energy ledger).
"""
from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._compile import jit
from .._progress import progress_bar
from .._status import Status, is_fatal
from ..gait import hooks
from ._derivatives import Linearisation, set_controls
from ._lqr import LQRResult
from ._status import ControlStatus


# ------------------------------------------------------------------ perturbations
def mode_perturbation(eigenvector, amplitude=1.0, phase=0.0):
    """``amplitude · Re(e^{iφ} v)``: a real perturbation along an eigenvector ``v`` ``(n,)``
    (a complex pair's real combinations: φ = 0 the real part, φ = −π/2 the imaginary part).
    With ``Δx_0`` so chosen the linear transient is ``amplitude · Re(e^{iφ} zᵏ v)``.
    ``amplitude``/``phase`` may be arrays (broadcast; result ``(..., n)``)."""
    v = np.asarray(eigenvector, complex)
    if v.ndim != 1:
        raise ValueError(f"eigenvector must have shape (n,), got {v.shape}")
    a = np.asarray(amplitude, np.float64)[..., None]
    ph = np.asarray(phase, np.float64)[..., None]
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(ph))):
        raise ValueError("amplitude and phase must be finite")
    return a * np.real(np.exp(1j * ph) * v)


def mode_direction(source, mode=0, phase: float = 0.0):
    """A real unit-amplitude direction along one stride-to-stride mode, and its eigenvalue.

    - ``source``: a :class:`~jaxgait.control.Linearisation` (the open-loop modes of ∇S;
      ``mode`` is a mode name of the model, e.g. ``"totter"`` — of its eigenvalues the one of
      largest |z|, positive phase — or an index into ``source.modes``) or an
      :class:`~jaxgait.control.LQRResult` (the closed-loop modes of ``A − BK``; ``mode`` an
      index into its table, 0 = largest |z|, as figure 16 perturbs);
    - ``phase``: φ of :func:`mode_perturbation`.

    **Returns** ``(direction (n,), eigenvalue)``.
    """
    if isinstance(source, Linearisation):
        z = np.asarray(source.modes.eigenvalues)
        v = np.asarray(source.modes.eigenvectors)
        if isinstance(mode, str):
            names = source.model.mode_names
            if mode not in names:
                raise ValueError(f"mode must be one of {names} (or an index), got {mode!r}")
            idx = np.flatnonzero(np.asarray(source.modes.labels) == names.index(mode))
            if idx.size == 0:
                raise ValueError(f"the cycle has no {mode!r} mode")
            i = int(idx[np.lexsort((-np.angle(z[idx]), -np.abs(z[idx])))[0]])
        else:
            i = int(mode)
    elif isinstance(source, LQRResult):
        z, v = source.eigenvalues, source.eigenvectors
        if isinstance(mode, str):
            raise ValueError("closed-loop modes are numbered (0 = largest |z|); give an index")
        i = int(mode)
    else:
        raise ValueError("source must be a Linearisation or an LQRResult")
    if not (-len(z) <= i < len(z)):
        raise ValueError(f"mode index must lie in [0, {len(z)}), got {i}")
    return mode_perturbation(v[:, i], 1.0, phase), complex(z[i])


# ------------------------------------------------------------------ the scan
def _trajectory(model, strides, controls, stop_on, dx0, x_star, c_star, gain, params):
    n = x_star.shape[0]
    nan = jnp.full((n,), jnp.nan)

    def step(carry, k):
        x, alive, status, failed_at = carry
        c = c_star - gain @ (x - x_star)
        x_in = jnp.where(alive, x, x_star)
        c_in = jnp.where(alive, c, c_star)
        p = set_controls(model, params, controls, c_in)
        xn, out, st = model.stride(x_in, p)
        st = jnp.asarray(st, jnp.int32)
        nonfinite = ~jnp.all(jnp.isfinite(xn))
        bad = is_fatal(st) | nonfinite
        for code in stop_on:
            bad = bad | (st == code)
        code = jnp.where(nonfinite & ~is_fatal(st), Status.NONFINITE, st)
        newly = alive & bad
        status = jnp.where(newly, code, status).astype(jnp.int32)
        failed_at = jnp.where(newly, k, failed_at)
        alive_next = alive & ~bad
        x_next = jnp.where(alive_next, xn, nan)
        rec = jnp.where(alive, st, ControlStatus.NOT_RUN).astype(jnp.int32)
        outs = {k_: jnp.where(alive, jnp.asarray(v, jnp.float64), jnp.nan)
                for k_, v in hooks(model).family_outputs(out, p).items()
                if jnp.ndim(v) == 0 and jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating)}
        dc = jnp.where(alive, c_in - c_star, jnp.nan)
        return (x_next, alive_next, status, failed_at), (x_next, dc, rec, outs)

    carry0 = (x_star + dx0, jnp.all(jnp.isfinite(dx0)), jnp.asarray(Status.OK, jnp.int32),
              jnp.asarray(-1))
    (_, _, status, failed_at), (xs, dcs, sts, outs) = lax.scan(
        step, carry0, jnp.arange(strides))
    states = jnp.concatenate([(x_star + dx0)[None], xs], axis=0)
    return states, dcs, sts, outs, status, failed_at


_FUNCTIONS: dict = {}


def transient_function(model, strides: int, controls: tuple, stop_on: tuple = ()):
    """The jitted, vmapped transient ``f(Δx_0 (B, n), x* (n,), c* (m,), K (m, n), params)
    → (states (B, N+1, n), Δc (B, N, m), stride statuses (B, N), outputs {name: (B, N)},
    status (B,), failed_at (B,))`` — built once per (model, N, controls, stop_on) and cached
    (a new batch size B retraces)."""
    key = (model, int(strides), tuple(controls), tuple(int(c) for c in stop_on))
    if key not in _FUNCTIONS:
        it = hooks(model).for_iterations()
        fn = lambda dx0, xs, cs, k, p: _trajectory(  # noqa: E731
            it, key[1], key[2], key[3], dx0, xs, cs, k, p)
        _FUNCTIONS[key] = jit(jax.vmap(fn, in_axes=(0, None, None, None, None)))
    return _FUNCTIONS[key]


# ------------------------------------------------------------------ results
class Transient(eqx.Module):
    """Transients from perturbed take-off states (host-side NumPy; leading batch axis ``B``
    when several perturbations were given, none for one).

    - ``states`` ``(B, N+1, n)``: take-off states ``x_0 … x_N`` (NaN after a failure);
      ``deviations``: ``states − x*``; ``linear`` ``(B, N+1, n)``: the linearised
      prediction ``Mᵏ Δx_0`` (eq 23; ``M = A − BK``, or ``A`` in open loop);
    - ``controls`` ``(B, N, m)``: the control deviations Δc_k applied (``−K Δx_k``; NaN after
      a failure); ``linear_controls``: ``−K Mᵏ Δx_0``;
    - ``stride_status`` ``(B, N)``: each stride's status (flags included; ``NOT_RUN``
      after a failure); ``outputs``: the model's scalar family outputs per stride (for the
      runner: speed, τ0, impulse …) ``{name: (B, N)}``;
    - ``status`` ``(B,)``: ``OK``, or the first failure's status (fatal, non-finite, or one
      of ``stop_on``); ``failed_at`` ``(B,)``: the stride it happened on (−1: none);
      ``survived``: the strides completed before it (N if none);
    - ``perturbation`` ``(B, n)``, ``gain`` ``(m, n)``, ``matrix`` M, ``state``/``control``
      x*, c*; ``state_names``, ``control_names``; ``closed_loop``: whether K ≠ 0.
    """

    states: np.ndarray
    linear: np.ndarray
    controls: np.ndarray
    linear_controls: np.ndarray
    stride_status: np.ndarray
    outputs: dict
    status: np.ndarray
    failed_at: np.ndarray
    perturbation: np.ndarray
    gain: np.ndarray
    matrix: np.ndarray
    state: np.ndarray
    control: np.ndarray
    state_names: tuple = eqx.field(static=True)
    control_names: tuple = eqx.field(static=True)
    closed_loop: bool = eqx.field(static=True)

    @property
    def strides(self) -> int:
        return self.stride_status.shape[-1]

    @property
    def deviations(self):
        return self.states - self.state

    @property
    def survived(self):
        return np.where(self.failed_at < 0, self.strides, self.failed_at)

    @property
    def linear_error(self):
        """max over strides and state entries of |Δx_k − Mᵏ Δx_0| (NaN where failed)."""
        return np.max(np.abs(self.deviations - self.linear), axis=(-2, -1))


def _gain_and_controls(lin: Linearisation, gain, controls):
    if isinstance(gain, LQRResult):
        if controls is not None and tuple(controls) != gain.control_names:
            raise ValueError(f"controls {controls!r} disagree with the gain's "
                             f"{gain.control_names}")
        names = gain.control_names
        K = np.asarray(gain.gain, np.float64)
    else:
        names = lin.control_names if controls is None else (
            (controls,) if isinstance(controls, str) else tuple(controls))
        K = None if gain is None else np.asarray(gain, np.float64)
    bad = [c for c in names if c not in lin.control_names]
    if bad:
        raise ValueError(f"controls {bad} are not among the linearisation's "
                         f"{lin.control_names}")
    n, m = lin.state.shape[0], len(names)
    if K is None:
        K = np.zeros((m, n))
    if K.shape != (m, n):
        raise ValueError(f"gain must have shape ({m}, {n}) (controls {names} × states), got "
                         f"{K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError("gain must be finite")
    idx = [lin.control_names.index(c) for c in names]
    return names, K, np.asarray(lin.controls)[idx], np.asarray(lin.B)[:, idx]


def _positive_int(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < 1:
        raise ValueError(f"{name} must be a positive integer, got {v!r}")
    return int(v)


def _run_batch(lin, names, K, c_star, dx, strides, stop_on, chunk_size, show, desc):
    """Run ``dx`` (B, n) in chunks of ``chunk_size`` (the last padded to it: one compile);
    Ctrl-C keeps the chunks done and marks the rest ``INTERRUPTED``."""
    fn = transient_function(lin.model, strides, names, stop_on)
    b, n = dx.shape
    lanes = min(chunk_size, b)
    x_star = jnp.asarray(lin.state)
    args = (x_star, jnp.asarray(c_star), jnp.asarray(K), lin.params)
    parts = []
    bar = progress_bar(None, desc=desc, unit="trajectory", disable=not show, total=b)
    try:
        for start in range(0, b, lanes):
            idx = np.arange(start, min(b, start + lanes))
            pad = np.concatenate([idx, np.full(lanes - len(idx), idx[-1])])
            out = jax.tree.map(np.asarray, fn(jnp.asarray(dx[pad]), *args))
            parts.append(jax.tree.map(lambda a: a[: len(idx)], out))
            bar.update(len(idx))
    except KeyboardInterrupt:
        pass
    finally:
        bar.close()
    done = sum(p[0].shape[0] for p in parts)
    m = len(names)
    if parts:
        states, dcs, sts, outs, status, failed = jax.tree.map(
            lambda *a: np.concatenate(a, axis=0), *parts)
    else:
        states = np.zeros((0, strides + 1, n))
        dcs = np.zeros((0, strides, m))
        sts = np.zeros((0, strides), np.int32)
        outs, status, failed = {}, np.zeros(0, np.int32), np.zeros(0, int)
    if done < b:
        rest = b - done
        states = np.concatenate([states, np.full((rest, strides + 1, n), np.nan)])
        dcs = np.concatenate([dcs, np.full((rest, strides, m), np.nan)])
        sts = np.concatenate([sts, np.full((rest, strides), int(Status.INTERRUPTED),
                                           np.int32)])
        outs = {k: np.concatenate([v, np.full((rest, strides), np.nan)]) for k, v in
                outs.items()}
        status = np.concatenate([status, np.full(rest, int(Status.INTERRUPTED), np.int32)])
        failed = np.concatenate([failed, np.zeros(rest, int)])
    return states, dcs, sts, outs, status, failed, done


def transient(lin: Linearisation, perturbation, *, strides: int, gain=None, controls=None,
              stop_on=(), chunk_size: int = 256, progress: bool | None = None) -> Transient:
    """``strides`` strides of the nonlinear stride map from ``x* + Δx_0``, open or closed loop,
    with the linearised prediction beside it (figures 15–16).

    **Arguments:**

    - ``lin``: the cycle's :class:`~jaxgait.control.Linearisation` (model, parameters, x*,
      c*, A, B);
    - ``perturbation``: Δx_0, ``(n,)`` or a batch ``(B, n)`` (e.g. from
      :func:`mode_perturbation` / :func:`mode_direction`);
    - ``strides``: N;
    - ``gain``: an :class:`~jaxgait.control.LQRResult` (its gain and controls) or a matrix
      ``(m, n)`` for ``controls``; ``None``: open loop (K = 0);
    - ``controls``: the controls the gain's rows drive (default: the LQR result's, else all of
      ``lin``'s);
    - ``stop_on``: status codes (flags) that also end a trajectory, e.g.
      ``(RunningStatus.SWING_CLEARANCE,)`` to count a scuffing swing foot as a stumble;
    - ``chunk_size``: trajectories per call (a batch is run in chunks of this size, the last
      one padded: one compilation); ``progress``: a progress bar (default: more than one
      chunk).

    **Returns:** :class:`Transient`.  Ctrl-C keeps the chunks done; the rest are marked
    ``INTERRUPTED``.
    """
    if not isinstance(lin, Linearisation):
        raise ValueError("lin must be a Linearisation (jaxgait.control.linearise)")
    strides = _positive_int("strides", strides)
    chunk_size = _positive_int("chunk_size", chunk_size)
    names, K, c_star, B = _gain_and_controls(lin, gain, controls)
    stop_on = tuple(int(c) for c in ((stop_on,) if np.ndim(stop_on) == 0 and not
                                     isinstance(stop_on, tuple) else stop_on))
    n = lin.state.shape[0]
    dx = np.asarray(perturbation, np.float64)
    single = dx.ndim == 1
    dx = np.atleast_2d(dx)
    if dx.ndim != 2 or dx.shape[1] != n or dx.shape[0] == 0:
        raise ValueError(f"perturbation must have shape ({n},) or (B, {n}) "
                         f"({', '.join(lin.state_names)}), got {np.shape(perturbation)}")
    if not np.all(np.isfinite(dx)):
        raise ValueError("perturbation must be finite")
    show = progress if progress is not None else dx.shape[0] > chunk_size
    states, dcs, sts, outs, status, failed, _ = _run_batch(
        lin, names, K, c_star, dx, strides, stop_on, chunk_size, show, "transients")
    M = np.asarray(lin.A) - B @ K
    powers = np.stack([np.linalg.matrix_power(M, k) for k in range(strides + 1)])
    linear = np.einsum("kij,bj->bki", powers, dx)
    lin_c = -np.einsum("ij,bkj->bki", K, linear[:, :-1])
    res = Transient(states=states, linear=linear, controls=dcs, linear_controls=lin_c,
                    stride_status=sts, outputs=outs, status=status, failed_at=failed,
                    perturbation=dx, gain=K, matrix=M, state=np.asarray(lin.state),
                    control=np.asarray(c_star), state_names=tuple(lin.state_names),
                    control_names=names, closed_loop=bool(np.any(K != 0)))
    if single:
        res = _first(res)
    return res


def _first(res: Transient) -> Transient:
    """The one trajectory of a batch of one, without the batch axis."""
    fields = ("states", "linear", "controls", "linear_controls", "stride_status", "status",
              "failed_at", "perturbation")
    return dataclasses.replace(res, outputs={k: v[0] for k, v in res.outputs.items()},
                               **{f: getattr(res, f)[0] for f in fields})
