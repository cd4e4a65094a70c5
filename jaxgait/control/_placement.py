"""Foot placement for the running biped (McGeer 1989, end of §9).

"The strategy would be to adjust l_θ or T_T during stance to control the point of landing after
the subsequent flight phase.  For analysis one could linearise a *landing-to-landing* stride
function with respect to the state and control variables, and solve for the control necessary
to produce some desired perturbation from the steady stride length.  This estimate could be
refined by Newton's method."

Written on the gait layer: the map is the model's :meth:`~jaxgait.gait.LandingMap.landing_stride`
(a model with a landing map; McGeer's runner, :class:`~jaxgait.running.RunningModel`, whose
options are the stride's), given as ``model=`` or found from the params' type
(:func:`jaxgait.gait.default_model`: a :class:`~jaxgait.running.RunningParams` means
``RunningModel()``).  ``options=`` (the runner's :class:`~jaxgait.running.StrideOptions`)
still works for one release, deprecated for ``model=RunningModel(options)``.

- :func:`linearise_landing`: the landing-to-landing map ``y⁺, D = L(y; u)``
  (:func:`jaxgait.running.landing_stride`: stance → take-off → flight → landing impulse; the
  controls ``u`` act in the stance, the flight and the next landing keep the nominal values
  — ``stance_only=False``: ``u`` holds to the next touchdown) and its exact linearisation

      Δy⁺ ≈ A Δy + B Δu,     ΔD ≈ C Δy + E Δu,

  ``A = ∂y⁺/∂y``, ``B = ∂y⁺/∂u``, ``C = ∂D/∂y``, ``E = ∂D/∂u`` — one forward-mode pass
  (``jax.jacfwd``; the take-off and foot-strike event-time sensitivities are exact), the
  landing analogue of eqs 3 and 22–23.
- :func:`place_foot`: the control landing the next foot at a target distance ``D*``:
  Newton on ``D(y; u) = D*`` over ``u`` from the nominal control — its first step is the
  linearised estimate.  One control (``l_theta``, the powerful one, §9): the scalar Newton
  step; several: the minimum-norm step ``Δu = −r W²Eᵀ/(E W² Eᵀ)`` (``W``: the controls'
  scales, default 1 — "we weighted the control … variables equally", §9), since one
  equation leaves the others free.  A trial whose stride fails or does not lower ``|r|``
  is halved.
- :func:`stepping_stones`: a run across stones (the running analogue of the walker's
  figure 12): at each touchdown the controller aims at the next stone from where the foot
  actually landed.  Exact placement by one control leaves the zero dynamics ``A − b C/E``
  (unstable for McGeer's bipeds), which the other control stabilises by an LQR gain
  (:func:`placement_feedback`).  ``method="newton"`` (refined), ``"linear"`` (the estimate from the
  nominal cycle's linearisation alone, no refinement) or ``"open"`` (nominal controls).
- :func:`random_stones`: a seeded random course.

The Newton iterations run on the host over one compiled function (the linearisation), so the
whole placement toolkit costs one compilation per control set; a stepping-stone run is a
sequence of strides, one course at a time.
"""
from __future__ import annotations

import dataclasses
import functools
import numbers
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _deprecate
from .._progress import progress_bar
from .._status import Status, check_throw, is_fatal, status_word
from ..gait import GaitModel, LandingMap, default_model, find_cycle, hooks, supports

__all__ = ["LandingLinearisation", "Placement", "SteppingStones", "linearise_landing",
           "place_foot", "placement_feedback", "random_stones", "stepping_stones"]


class LandingLinearisation(eqx.Module):
    """The landing-to-landing map at ``(y, u)`` and its derivatives (module docstring).

    ``state`` y⁺ (5,), ``step`` D, ``status``; ``A`` (5, 5) ∂y⁺/∂y, ``B`` (5, k) ∂y⁺/∂u,
    ``C`` (5,) ∂D/∂y, ``E`` (k,) ∂D/∂u; ``controls`` the names of ``u`` (static);
    ``stride``: the map's full outputs (:class:`~jaxgait.running.LandingStride`).
    """

    state: jax.Array
    step: jax.Array
    status: jax.Array
    A: jax.Array
    B: jax.Array
    C: jax.Array
    E: jax.Array
    stride: object
    controls: tuple = eqx.field(static=True)


def _landing_model(model, params, options, where: str) -> GaitModel:
    """The model whose landing map the placement uses: ``model``, else the default model of
    ``params``' type (with ``options``, deprecated)."""
    if model is not None:
        if options is not None:
            raise ValueError(f"{where}: give model= or options=, not both (options= is "
                             "deprecated: model=RunningModel(options))")
        if not isinstance(model, GaitModel):
            raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    else:
        if options is not None:
            _deprecate.warn(f"jaxgait.control.{where}(options=...)",
                            f"jaxgait.control.{where}(..., model=RunningModel(options))",
                            stacklevel=4)
        model = default_model(params, options)
    if not supports(model, LandingMap):
        raise ValueError(f"model must have a landing-to-landing map (jaxgait.gait.LandingMap); "
                         f"{type(model).__name__} has none")
    return model


def _check_controls(model, controls):
    names = model.control_names
    controls = names if controls is None else controls
    controls = (controls,) if isinstance(controls, str) else tuple(controls)
    bad = [c for c in controls if c not in names]
    if bad or not controls or len(set(controls)) != len(controls):
        raise ValueError(f"controls must be distinct names among {names} "
                         f"(McGeer 1989 eq 22), got {controls!r}")
    return controls


def _with_controls(params, controls, u):
    return eqx.tree_at(lambda p: tuple(getattr(p, c) for c in controls), params,
                       tuple(u[i] for i in range(len(controls))))


@functools.partial(jax.jit, static_argnames=("model", "stance_only"))
def _linearise_all(model, y, u, params, stance_only=True):
    """The map and its Jacobian in ``y`` and in *every* control (one compilation per model,
    whichever controls a caller varies: the others' columns are dropped by :func:`_linearise`)."""
    n = y.shape[0]
    names = model.control_names

    def f(v):
        r = hooks(model).landing_stride(v[:n], _with_controls(params, names, v[n:]),
                                        flight_params=params if stance_only else None)
        return jnp.concatenate([r.state, r.step[None]]), r

    jac, r = jax.jacfwd(f, has_aux=True)(jnp.concatenate([y, u]))
    return r, jac


def _linearise(model, y, u, params, controls, stance_only=True):
    """:class:`LandingLinearisation` at ``y`` with the ``controls`` at ``u``."""
    # the controls at u in the stance; ``params`` (the nominal values) in the flight when
    # ``stance_only``
    names = model.control_names
    u_all = _control_values(_with_controls(params, controls, jnp.asarray(u, jnp.float64)),
                            names)
    y = jnp.asarray(y, jnp.float64)
    r, jac = _linearise_all(model, y, u_all, params, bool(stance_only))
    n = y.shape[0]
    cols = np.array([n + names.index(c) for c in controls])
    return LandingLinearisation(state=r.state, step=r.step, status=r.status, A=jac[:n, :n],
                                B=jac[:n, cols], C=jac[n, :n], E=jac[n, cols], stride=r,
                                controls=tuple(controls))


@functools.partial(jax.jit, static_argnames=("model",))
def _takeoff_to_landing(model, x, params):
    return hooks(model).takeoff_to_landing(x, params)


def _control_values(params, controls):
    return jnp.stack([jnp.asarray(getattr(params, c), jnp.float64) for c in controls])


def linearise_landing(y, params, controls=None, *, stance_only: bool = True,
                      model: GaitModel | None = None, options=None) -> LandingLinearisation:
    """The landing-to-landing stride from landing state ``y`` (after the impulse) with the
    parameters ``params`` (the controls at their values there) and its exact derivatives in
    ``y`` and in ``controls`` (names among the model's ``control_names``, default all: the
    runner's ``l_theta``, ``T_T``).  One parameter set.
    ``stance_only``: the controls act in the stance (§9), the flight and the next landing
    keep ``params``' values (the derivatives then say what a change *in stance* does); off:
    a change holds to the next touchdown (the landing leg's relaxed length included).
    ``model``: a :class:`~jaxgait.gait.GaitModel` with a landing map (default: that of
    ``params``' type, :func:`jaxgait.gait.default_model`); ``options``: deprecated, as
    ``model=RunningModel(options)``."""
    model = _landing_model(model, params, options, "linearise_landing")
    controls = _check_controls(model, controls)
    y = jnp.asarray(y, jnp.float64)
    return _linearise(model, y, _control_values(params, controls), params, controls,
                      bool(stance_only))


@dataclasses.dataclass
class Placement:
    """The control that lands the next foot at ``target`` (:func:`place_foot`; NumPy).

    ``controls`` (names), ``u`` (k,) their values, ``delta`` = ``u`` − the nominal values,
    ``linear_delta`` the first (linearised) estimate; ``step`` the distance achieved,
    ``target``, ``error`` = ``step − target``; ``state`` the next landing state;
    ``iterations`` (strides evaluated); ``status``: OK (converged, physical), the stride's
    flag (converged, not physical: e.g. a negative next landing impulse), the stride's failure,
    or ``MAX_ITERATIONS``.
    """

    controls: tuple
    u: np.ndarray
    delta: np.ndarray
    linear_delta: np.ndarray
    step: float
    target: float
    error: float
    state: np.ndarray
    iterations: int
    status: int

    @property
    def status_word(self) -> str:
        return status_word(self.status)


def _min_norm_step(E, r, w):
    """The smallest (in the ``w``-scaled norm) Δu with E·Δu = −r."""
    w2E = w * w * E
    den = float(E @ w2E)
    return -r * w2E / den if den != 0.0 else np.full(E.shape, np.nan)


def _check_target(target):
    if not (isinstance(target, numbers.Real) and np.isfinite(target) and target > 0):
        raise ValueError(f"target must be a finite distance > 0, got {target!r}")
    return float(target)


def place_foot(y, params, target, *, controls=("l_theta",), weights=None,
               tol: float = 1e-10, max_iterations: int = 12, max_halvings: int = 6,
               stance_only: bool = True, model: GaitModel | None = None, options=None,
               throw: bool = False) -> Placement:
    """Newton refinement of the controls so that the landing-to-landing stride from ``y``
    lands the next foot ``target`` ahead along the ground (module docstring).

    **Arguments:** ``y`` the landing state (after the impulse); ``params`` with the nominal
    controls; ``target`` the distance D* (> 0); ``controls`` the names varied
    (default ``("l_theta",)``); ``weights`` their scales for the minimum-norm step (default
    1 each); ``tol`` on |D − D*|; ``max_iterations`` strides; ``max_halvings`` consecutive
    step halvings; ``stance_only``, ``model`` and ``options`` (deprecated) as
    :func:`linearise_landing`; ``throw``: raise :class:`~jaxgait.SolveError` naming the
    status if the placement did not succeed (``status`` not OK).  **Returns**
    :class:`Placement`.
    """
    model = _landing_model(model, params, options, "place_foot")
    pl = _place_foot(model, y, params, target, controls=controls, weights=weights, tol=tol,
                     max_iterations=max_iterations, max_halvings=max_halvings,
                     stance_only=stance_only)
    check_throw(pl.status, throw, "foot placement")
    return pl


def _place_foot(model, y, params, target, *, controls, weights, tol, max_iterations,
                max_halvings, stance_only) -> Placement:
    controls = _check_controls(model, controls)
    target = _check_target(target)
    w = np.ones(len(controls)) if weights is None else np.asarray(weights, np.float64)
    if w.shape != (len(controls),) or not np.all(np.isfinite(w) & (w > 0)):
        raise ValueError(f"weights must be {len(controls)} finite numbers > 0, got {weights!r}")
    if not (isinstance(max_iterations, numbers.Integral) and max_iterations >= 1):
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    y = jnp.asarray(y, jnp.float64)
    so = bool(stance_only)
    u0 = np.asarray(_control_values(params, controls))
    u, lam, halvings = u0.copy(), 1.0, 0
    best = _linearise(model, y, jnp.asarray(u), params, controls, so)
    best_r = float(best.step) - target
    k = 1
    first = None
    status = int(best.status)
    if bool(is_fatal(status)):
        return _placement(controls, u, u0, np.full(len(controls), np.nan), best, target, k,
                          status)
    step = _min_norm_step(np.asarray(best.E), best_r, w)
    first = step.copy()
    while abs(best_r) > tol and k < max_iterations:
        trial_u = u + lam * step
        trial = _linearise(model, y, jnp.asarray(trial_u), params, controls, so)
        k += 1
        r = float(trial.step) - target
        if (not bool(is_fatal(trial.status))) and np.isfinite(r) and abs(r) < abs(best_r):
            u, best, best_r, lam, halvings = trial_u, trial, r, 1.0, 0
            step = _min_norm_step(np.asarray(best.E), best_r, w)
        else:
            lam, halvings = lam * 0.5, halvings + 1
            if halvings > max_halvings:
                break
    status = int(best.status) if abs(best_r) <= tol else int(Status.MAX_ITERATIONS)
    return _placement(controls, u, u0, first, best, target, k, status)


def _placement(controls, u, u0, first, lin, target, k, status):
    step = float(lin.step)
    return Placement(controls=controls, u=np.asarray(u, np.float64), delta=np.asarray(u - u0),
                     linear_delta=np.asarray(first, np.float64), step=step, target=target,
                     error=step - target, state=np.asarray(lin.state), iterations=int(k),
                     status=int(status))


@dataclasses.dataclass
class SteppingStones:
    """A run across stepping stones (:func:`stepping_stones`; NumPy, ``N`` strides).

    ``stones`` (N + 1,) the stone positions (``stones[0] = 0``: the first touchdown);
    ``footfalls`` (N + 1,) where the feet landed; ``placement_error`` (N,) =
    ``footfalls[1:] − stones[1:]``; ``targets`` (N,) the distances aimed at (next stone −
    actual footfall) and ``steps`` (N,) those achieved; ``controls`` (names) and ``u`` (N, k)
    the controls of each stride; ``iterations`` (N,) strides evaluated per placement;
    ``status`` (N,) per stride (:class:`Placement`'s; ``interrupted`` after Ctrl-C, and
    every stride after a failed one is not run: ``interrupted`` too); ``states`` (N + 1, 5)
    the landing states; ``method``; ``nominal_step`` D of the cycle; ``nominal_u``;
    ``stabilise_name``, ``stabilise`` (N,) the stabilising control's values and ``gain``
    its LQR gain (:func:`placement_feedback`).
    """

    stones: np.ndarray
    footfalls: np.ndarray
    placement_error: np.ndarray
    targets: np.ndarray
    steps: np.ndarray
    controls: tuple
    u: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    states: np.ndarray
    method: str
    nominal_step: float
    nominal_u: np.ndarray
    stabilise_name: str | None = None
    stabilise: np.ndarray = None
    gain: np.ndarray = None

    @property
    def max_error(self) -> float:
        """Largest |placement error| over the strides that ran (NaN if none)."""
        e = np.abs(self.placement_error[np.isfinite(self.placement_error)])
        return float(e.max()) if e.size else float("nan")

    def status_counts(self) -> dict:
        return {status_word(int(c)): int(np.sum(self.status == c))
                for c in np.unique(self.status)}


def random_stones(nominal_step: float, num_stones: int, spread: float = 0.03,
                  seed: int = 0) -> np.ndarray:
    """Stone positions ``0, D1, D1 + D2, …`` with gaps ``D_k = D0 (1 + spread·ξ_k)``, ``ξ_k``
    standard normal clipped to ±2 (NumPy ``default_rng(seed)``: deterministic), as the
    walker's :func:`~jaxgait.walking.random_stones`.  ``num_stones + 1`` positions."""
    if not (isinstance(num_stones, numbers.Integral) and num_stones >= 1):
        raise ValueError(f"num_stones must be a positive integer, got {num_stones!r}")
    if not (np.isfinite(nominal_step) and nominal_step > 0):
        raise ValueError(f"nominal_step must be a finite distance > 0, got {nominal_step!r}")
    if not (np.isfinite(spread) and 0 <= spread < 0.5):
        raise ValueError(f"spread must lie in [0, 0.5), got {spread!r}")
    xi = np.clip(np.random.default_rng(seed).standard_normal(int(num_stones)), -2.0, 2.0)
    gaps = nominal_step * (1.0 + spread * xi)
    return np.concatenate([[0.0], np.cumsum(gaps)])


_METHODS = ("newton", "linear", "open")


def placement_feedback(lin: LandingLinearisation, place: str, stabilise: str, *, Q=None,
                       R=1.0):
    """LQR gain ``K`` for the control ``stabilise`` on the *zero dynamics* of exact
    placement by ``place``: with ``Δu_p = (ΔD* − C Δy − E_s Δu_s)/E_p`` every stride,

        Δy⁺ = (A − b_p C/E_p) Δy + (b_s − b_p E_s/E_p) Δu_s + b_p ΔD*/E_p,

    and ``Δu_s = −K Δy`` minimises Σ Δyᵀ Q Δy + R Δu_s² (``scipy.linalg.solve_discrete_are``;
    Q default the identity, "weighted … equally" as §9's LQR).  ``lin``: the linearisation
    at the nominal cycle with both controls.  **Returns** ``(K (n,), closed-loop
    eigenvalues, open zero-dynamics eigenvalues)``."""
    import scipy.linalg

    names = lin.controls
    if place not in names or stabilise not in names or place == stabilise:
        raise ValueError(f"place and stabilise must be two different names of {names}")
    A, B, C, E = (np.asarray(a) for a in (lin.A, lin.B, lin.C, lin.E))
    ip, js = names.index(place), names.index(stabilise)
    bp, bs, ep, es = B[:, ip], B[:, js], E[ip], E[js]
    Az = A - np.outer(bp, C) / ep
    bz = (bs - bp * es / ep)[:, None]
    n = A.shape[0]
    Q = np.eye(n) if Q is None else np.asarray(Q, np.float64)
    R = np.atleast_2d(np.asarray(R, np.float64))
    P = scipy.linalg.solve_discrete_are(Az, bz, Q, R)
    K = np.linalg.solve(R + bz.T @ P @ bz, bz.T @ P @ Az)[0]
    return K, np.linalg.eigvals(Az - bz @ K[None]), np.linalg.eigvals(Az)


def _check_stones(stones) -> np.ndarray:
    stones = np.asarray(stones, np.float64)
    if stones.ndim != 1 or stones.size < 2 or not np.all(np.isfinite(stones)) or \
            not np.all(np.diff(stones) > 0):
        raise ValueError("stones must be a 1-D array of at least 2 increasing positions")
    return stones


@dataclasses.dataclass(frozen=True)
class _Nominal:
    """A stepping-stones run's nominal stride: the cycle's params ``p`` (on its slope), landing
    state ``y_star``, linearisations (``nom`` in the placement controls, ``both`` with the
    stabilising one), step ``d0``, controls ``u0``, and the stabilising gain and value ``s0``."""

    p: object
    y_star: np.ndarray
    nom: LandingLinearisation
    both: LandingLinearisation | None
    d0: float
    u0: np.ndarray
    gain: np.ndarray | None
    s0: float | None


def _nominal(model, params, cycle, theta_ct, controls, stabilise, stance_only, Q, R) -> _Nominal:
    """The nominal stride of :func:`stepping_stones` (the cycle solved if not given)."""
    if cycle is None:
        cycle = find_cycle(model, params, theta_ct, progress=False)
    if int(cycle.status) != Status.OK:
        raise ValueError("the nominal cycle did not converge cleanly "
                         f"({status_word(int(cycle.status))})")
    p = params.replace(gamma=float(cycle.gamma))
    y_star, _, st0 = _takeoff_to_landing(model, jnp.asarray(cycle.state), p)
    if bool(is_fatal(st0)):
        raise ValueError(f"the cycle's flight failed ({status_word(int(st0))})")
    if stabilise is not None and (stabilise in controls or len(controls) != 1):
        raise ValueError("stabilise needs one placement control and must not be among them")
    nom = linearise_landing(y_star, p, controls, stance_only=stance_only, model=model)
    y_star = np.asarray(y_star)
    gain, s0, both = None, None, None
    if stabilise is not None:
        both = linearise_landing(y_star, p, controls + (stabilise,), stance_only=stance_only,
                                 model=model)
        gain, _, _ = placement_feedback(both, controls[0], stabilise, Q=Q, R=R)
        s0 = float(getattr(p, stabilise))
    return _Nominal(p=p, y_star=y_star, nom=nom, both=both, d0=float(nom.step),
                    u0=np.asarray(_control_values(p, controls)), gain=gain, s0=s0)


def _empty_run(stones, controls, method, stabilise, nominal: _Nominal) -> SteppingStones:
    """A :class:`SteppingStones` of ``stones`` with no stride run yet (at the first stone)."""
    n = stones.size - 1
    out = SteppingStones(
        stones=stones, footfalls=np.full(n + 1, np.nan), placement_error=np.full(n, np.nan),
        targets=np.full(n, np.nan), steps=np.full(n, np.nan), controls=controls,
        u=np.full((n, len(controls)), np.nan), iterations=np.zeros(n, np.int32),
        status=np.full(n, int(Status.INTERRUPTED), np.int32),
        states=np.full((n + 1, nominal.y_star.shape[0]), np.nan),
        method=method, nominal_step=nominal.d0, nominal_u=nominal.u0,
        stabilise_name=stabilise, stabilise=np.full(n, np.nan), gain=nominal.gain)
    out.footfalls[0], out.states[0] = stones[0], nominal.y_star
    return out


def _stone_stride(model, nominal: _Nominal, method, y, pk, target, stabilise_value, *,
                  controls, weights, tol, max_iterations, stance_only):
    """One stride of :func:`stepping_stones` from landing state ``y`` with params ``pk``
    towards ``target``: ``(u, step, next landing state, iterations, status)``."""
    if method == "newton":
        pl = _place_foot(model, y, pk, target, controls=controls, weights=weights, tol=tol,
                         max_iterations=max_iterations, max_halvings=6,
                         stance_only=stance_only)
        return pl.u, pl.step, pl.state, pl.iterations, pl.status
    u = nominal.u0
    if method == "linear":
        r = nominal.d0 + float(np.asarray(nominal.nom.C) @ (y - nominal.y_star)) - target
        if nominal.gain is not None:
            r += float(np.asarray(nominal.both.E)[1]) * (stabilise_value - nominal.s0)
        u = nominal.u0 + _min_norm_step(np.asarray(nominal.nom.E), r, weights)
    lin = _linearise(model, jnp.asarray(y), jnp.asarray(u), pk, controls, bool(stance_only))
    return u, float(lin.step), np.asarray(lin.state), 1, int(lin.status)


def stepping_stones(params, stones, *, cycle=None, theta_ct: float = 0.45,
                    controls=("l_theta",), stabilise: str | None = "T_T",
                    method: str = "newton", weights=None, Q=None, R=1.0,
                    tol: float = 1e-10, max_iterations: int = 12, stance_only: bool = True,
                    model: GaitModel | None = None, options=None,
                    progress: bool | None = None, throw: bool = False) -> SteppingStones:
    """Run the biped across ``stones`` choosing its controls at each touchdown (module
    docstring; the running analogue of the walker's figure 12).

    The run starts on the steady cycle (``cycle``: a converged
    :class:`~jaxgait.gait.CycleSolution` of ``params``; default: solved at ``theta_ct``) at
    its touchdown on ``stones[0]``, on the cycle's slope γ, with the cycle's controls as the
    nominal ones.  At every touchdown the next target is ``stones[k + 1]`` − the actual
    footfall; ``method``: ``"newton"`` (:func:`place_foot` on ``controls``), ``"linear"``
    (the control from the cycle's linearisation, ``Δu`` minimum-norm with
    ``E Δu = D* − D0 − C Δy``, applied without refinement) or ``"open"`` (the nominal
    controls).  Exact placement alone leaves the zero dynamics ``A − b C/E`` (for the
    default biped with ``l_theta`` unstable, |z| up to 4.9: such a run falls within a few
    stones), so ``stabilise`` (a control not in ``controls``; ``None``: none) is set each
    stride by the LQR feedback of :func:`placement_feedback` (weights ``Q``, ``R``) before
    the placement is solved.  A stride that fails ends the
    run (its status says why; the strides after it are ``interrupted``).  Ctrl-C keeps the
    strides run so far.  ``model`` and ``options`` (deprecated) as :func:`linearise_landing`
    (the default cycle is :func:`jaxgait.gait.find_cycle` on ``model``); ``throw``: raise
    :class:`~jaxgait.SolveError` naming the statuses if any stride did not succeed (after
    the run).  **Returns** :class:`SteppingStones`.
    """
    model = _landing_model(model, params, options, "stepping_stones")
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    controls = _check_controls(model, controls)
    stones = _check_stones(stones)
    w = np.ones(len(controls)) if weights is None else np.asarray(weights, np.float64)
    nominal = _nominal(model, params, cycle, theta_ct, controls, stabilise, stance_only, Q, R)
    out = _empty_run(stones, controls, method, stabilise, nominal)
    y, foot = nominal.y_star, stones[0]
    n = stones.size - 1
    show = n > 20 if progress is None else bool(progress)
    bar = progress_bar(range(n), desc="stepping stones", unit="stride", disable=not show)
    try:
        for k in bar:
            target = stones[k + 1] - foot
            out.targets[k] = target
            pk = nominal.p
            if nominal.gain is not None:
                us = nominal.s0 - float(nominal.gain @ (y - nominal.y_star))
                pk = eqx.tree_at(lambda q: getattr(q, stabilise), nominal.p, jnp.asarray(us))
                out.stabilise[k] = us
            u, step, y_new, it, st = _stone_stride(
                model, nominal, method, y, pk, target, out.stabilise[k], controls=controls,
                weights=w, tol=tol, max_iterations=max_iterations, stance_only=stance_only)
            out.u[k], out.iterations[k], out.status[k] = u, it, st
            if bool(is_fatal(st)):
                break
            foot = foot + step
            out.steps[k], out.footfalls[k + 1] = step, foot
            out.placement_error[k] = foot - stones[k + 1]
            out.states[k + 1] = y = y_new
    except KeyboardInterrupt:
        warnings.warn("stepping stones interrupted: kept the strides run so far", stacklevel=2)
    finally:
        bar.close()
    check_throw(out.status, throw, "stepping stones")
    return out
