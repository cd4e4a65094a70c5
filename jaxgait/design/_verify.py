"""Independent verification of a found design (any :class:`~jaxgait.gait.GaitModel`).

A design the optimiser reports (its parameters, its cycle, its stability margin ``max |z|``)
is checked by two computations that share nothing with the optimiser's warm-started,
differentiated iterates:

1. **Re-solve from the model's default guess** (not warm), with the gait layer's batched
   driver (:func:`~jaxgait.gait.find_cycle`), and compare with the optimiser's cycle (state
   and solved parameter, e.g. γ).  Newton from the default guess may land on another cycle or
   none: that is reported, not hidden.
2. **A nonlinear simulation**: ``strides`` strides of the stride map itself (McGeer 1989
   §10; :func:`jaxgait.control.transient`, one jitted scan, vmapped over perturbations) from
   perturbed take-off states ``x* + Δx_0``, and the observed rate at which the deviation
   decays (or grows) fitted and compared with the eigenvalues of ∇S (eq 6: Δx_k ≈ ∇Sᵏ Δx_0,
   so a mode decays as ``|z|ᵏ``).

**The deviation and the neutral speed mode.**  A conservative cycle belongs to a family of
cycles (McGeer 1989 §6: the speed eigenvalue 1, along the family tangent).  A perturbation
with a component along the family moves the biped onto a *neighbouring* cycle, so
``x_k − x*`` does not decay.  The deviation measured here is therefore the **stride
residual** ``r_k = x_{k+1} − x_k = S(x_k) − x_k``, which vanishes at *every* cycle (the
distance from the nearby cycle the trajectory settles on, not from x*), expressed in the
modal coordinates of the modes that count,

    e_k = ‖(w_iᴴ r_k)_{i counting}‖₂       (w_iᴴ the rows of V⁻¹: left eigenvectors),

(minus the same residual of the unperturbed cycle, simulated beside: Newton leaves ~1e-12,
which an unstable cycle amplifies like any perturbation), which drops the neutral modes'
components (to first order: a non-unit "neutral" speed
eigenvalue of a dissipative cycle, as the model labels it, is left out too) and, in the
linear regime, is a sum of pure exponentials ``|z_i − 1| |z_i|ᵏ |c_i|`` — no oscillation of a
complex pair, so a short window suffices.  (Any norm has the same asymptotic rate; this one
only removes the oscillation.  The eigenvectors define the norm; a wrong eigenvalue still
shows as a wrong rate.)  The perturbations are along the modes that count: one along all of
them together (its observed rate is compared with the largest |z|), and one along each mode
(a complex pair once, the real part of its eigenvector), amplitude ``amplitude``; the
trajectory along one mode is measured in that mode's coordinate(s) only (quadratic terms
seed every mode at ~amplitude²: next to an unstable mode a fast-decaying one would otherwise
be hidden after a few strides).

**The fit.**  For each trajectory the strides with ``floor < e_k < ceiling`` (before any
failure), from the first, are the window; the rate is ``exp`` of the least-squares slope of
``log e_k`` over the *later half* of that window (the earlier half lets faster modes die out;
the last 3 strides of a window shorter than 6).
``floor`` sits well above the rounding noise of a stride residual (~1e-14 for O(1) states);
``ceiling`` keeps the fit in the linear regime (the relative size of the quadratic terms is
about the deviation itself).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .._status import Status, status_word


@dataclasses.dataclass(frozen=True)
class Verification:
    """The independent check of one design (host-side NumPy).

    - ``design``: the design variables' values (names → floats); ``pinned_value``;
    - ``resolve_status``: status of the cycle re-solved from the model's default guess;
      ``state``/``solved``: that cycle (NaN where it did not converge);
      ``claimed_state``/``claimed_solved``: the optimiser's (``None`` when not given);
      ``cycle_difference``: max |Δ| over state and solved
      parameter between the two (NaN without a claim or without a re-solved cycle);
      ``same_cycle``: ``cycle_difference ≤ cycle_tol``;
    - ``eigenvalues`` (n,) of ∇S at the simulated cycle (the re-solved one, or, if Newton from
      the default guess did not reach the claimed cycle, the claimed one re-solved warm —
      ``simulated`` says which), ``neutral`` (n,): modes that do not count;
      ``predicted_rate``: their largest |z| over the modes that count; ``claimed_rate``: the
      optimiser's recorded ``max |z|`` (NaN if not given);
    - ``perturbation`` (B, n): the initial perturbations (row 0 along every counting mode,
      then one per mode); ``predicted`` (B,): the |z| each row should decay at (row 0: the
      largest); ``deviation`` (B, N): e_k (module docstring); ``observed`` (B,): the fitted
      rates; ``window`` (B, 2): the strides fitted ``[a, b)``; ``transient_status`` (B,),
      ``failed_at`` (B,) of each trajectory;
    - ``rate_tol``: the agreement tolerance on the rate (relative to ``max(1, predicted)``).
    """

    design: dict
    pinned_value: float | None
    resolve_status: int
    state: np.ndarray
    solved: float
    claimed_state: np.ndarray | None
    claimed_solved: float | None
    cycle_difference: float
    cycle_tol: float
    simulated: str
    eigenvalues: np.ndarray
    neutral: np.ndarray
    predicted_rate: float
    claimed_rate: float
    perturbation: np.ndarray
    predicted: np.ndarray
    deviation: np.ndarray
    observed: np.ndarray
    window: np.ndarray
    transient_status: np.ndarray
    failed_at: np.ndarray
    rate_tol: float

    @property
    def same_cycle(self) -> bool:
        """The re-solved cycle is the claimed one (True when no cycle was claimed)."""
        if self.claimed_state is None:
            return bool(self.resolve_status == Status.OK)
        return bool(self.cycle_difference <= self.cycle_tol)

    @property
    def observed_rate(self) -> float:
        """The fitted rate of the trajectory along every counting mode (compare with
        :attr:`predicted_rate`)."""
        return float(self.observed[0])

    @property
    def mode_agrees(self):
        """(B,) whether each trajectory's observed rate is its mode's |z| within
        ``rate_tol · max(1, |z|)`` (row 0: all modes together)."""
        return np.abs(self.observed - self.predicted) <= self.rate_tol * np.maximum(
            1.0, self.predicted)

    @property
    def claimed_stable(self) -> bool:
        return bool(self.predicted_rate < 1.0)

    @property
    def decays(self) -> bool:
        """Whether the simulated deviation decays (observed rate < 1)."""
        return bool(self.observed_rate < 1.0)

    @property
    def rate_agrees(self) -> bool:
        """Observed and predicted rates agree within ``rate_tol · max(1, predicted)`` and on
        the same side of 1."""
        ok = (abs(self.observed_rate - self.predicted_rate)
              <= self.rate_tol * max(1.0, self.predicted_rate))
        return bool(ok and self.decays == self.claimed_stable)

    @property
    def recorded_agrees(self) -> bool:
        """The optimiser's recorded max |z| equals the re-computed one within ``rate_tol``
        (True when none was recorded)."""
        return bool(not np.isfinite(self.claimed_rate)
                    or abs(self.claimed_rate - self.predicted_rate)
                    <= self.rate_tol * max(1.0, self.predicted_rate))

    @property
    def passed(self) -> bool:
        """Re-solved from the default guess to the same clean cycle (with the recorded
        max |z|), and the simulation decays (or grows) at the predicted rate."""
        return bool(self.resolve_status == Status.OK and self.same_cycle
                    and self.recorded_agrees and self.rate_agrees)

    def summary(self) -> dict:
        """JSON-ready dict (statuses in words)."""
        def f(v):
            return None if v is None or not np.isfinite(v) else float(v)

        counting = ~self.neutral
        return {
            "passed": self.passed,
            "resolved_from_default_guess": status_word(int(self.resolve_status)),
            "same_cycle": self.same_cycle,
            "cycle_difference": f(self.cycle_difference),
            "simulated_cycle": self.simulated,
            "predicted_max_abs_z": f(self.predicted_rate),
            "recorded_max_abs_z": f(self.claimed_rate),
            "observed_rate": f(self.observed_rate),
            "claimed": "stable" if self.claimed_stable else "unstable",
            "observed": "decays" if self.decays else "grows",
            "rate_agrees": self.rate_agrees,
            "rate_tol": self.rate_tol,
            "strides_fitted": [int(v) for v in self.window[0]],
            "strides": int(self.deviation.shape[1]),
            "transient": status_word(int(self.transient_status[0])),
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "counting": [bool(c) for c in counting],
            "modes": [{"predicted": f(p), "observed": f(o),
                       "strides_fitted": [int(a), int(b)],
                       "transient": status_word(int(s))}
                      for p, o, (a, b), s in zip(self.predicted[1:], self.observed[1:],
                                                  self.window[1:],
                                                  self.transient_status[1:])],
        }


def fit_rate(deviation, *, floor: float, ceiling: float, stop=None):
    """The observed rate of one deviation history ``e_k`` (N,): the window is the strides
    from the first with ``floor < e_k < ceiling`` (and ``k < stop``); the rate is ``exp`` of
    the least-squares slope of ``log e_k`` over the later half of it (the last 3 strides of
    a shorter window; NaN with fewer than 3).  **Returns** ``(rate, (a, b))``."""
    e = np.asarray(deviation, np.float64)
    n = e.shape[0] if stop is None else min(int(stop), e.shape[0])
    ok = np.isfinite(e[:n]) & (e[:n] > floor) & (e[:n] < ceiling)
    if n == 0 or not ok[0]:
        return float("nan"), (0, 0)
    b = int(np.argmin(ok)) if not ok.all() else n
    a = b // 2 if b - b // 2 >= 3 else max(0, b - 3)
    if b - a < 3:
        return float("nan"), (a, b)
    k = np.arange(a, b, dtype=np.float64)
    slope = np.polyfit(k, np.log(e[a:b]), 1)[0]
    return float(np.exp(slope)), (a, b)


def _perturbations(eigenvalues, eigenvectors, neutral, amplitude):
    """Row 0 along every counting mode (a complex pair by the real part of its eigenvector),
    then one row per counting mode (a pair once); each of 2-norm ``amplitude``.  **Returns**
    ``(Δx_0 (B, n), predicted |z| (B,), the mode indices each row measures)``."""
    z = np.asarray(eigenvalues)
    v = np.asarray(eigenvectors)
    counting = np.flatnonzero(~neutral)
    rows, rates, members = [], [], []
    for i in counting:
        pair = [k for k in counting if k != i and np.isclose(z[k], np.conj(z[i]))
                and abs(z[i].imag) > 0]
        if z[i].imag < 0 and pair:
            continue  # the pair's other member
        d = np.real(v[:, i])
        if np.linalg.norm(d) < 1e-8:
            d = np.imag(v[:, i])
        rows.append(d / np.linalg.norm(d))
        rates.append(abs(z[i]))
        members.append([int(i)] + [int(k) for k in pair[:1]])
    if not rows:
        raise ValueError("the cycle has no mode that counts for stability")
    all_modes = np.sum(rows, axis=0)
    all_modes = all_modes / np.linalg.norm(all_modes)
    dx = amplitude * np.vstack([all_modes[None]] + [r[None] for r in rows])
    pred = np.array([max(rates)] + rates)
    return dx, pred, [[int(k) for k in counting]] + members


def _check_arguments(model, strides, amplitude, floor, ceiling, rate_tol, cycle_tol) -> None:
    from ..gait import GaitModel

    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    if isinstance(strides, bool) or not isinstance(strides, (int, np.integer)) or strides < 4:
        raise ValueError(f"strides must be an integer ≥ 4, got {strides!r}")
    for name, v in (("amplitude", amplitude), ("floor", floor), ("ceiling", ceiling),
                    ("rate_tol", rate_tol), ("cycle_tol", cycle_tol)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if not floor < ceiling:
        raise ValueError(f"floor must be < ceiling, got {floor!r} ≥ {ceiling!r}")


def _resolve(model, params, pinned_value, claimed_state, claimed_solved, newton):
    """The cycle re-solved from the default guess and (if given, checked) from the claimed
    state, one problem per guess: ``(CycleSolution, the claimed state or None)``."""
    import jax.numpy as jnp

    from .._validate import broadcast_params
    from ..gait import find_cycle

    n = model.state_size
    g0, s0 = model.default_guess(params, None if model.pinned is None
                                 else jnp.asarray(pinned_value, jnp.float64))
    guesses = [np.asarray(g0, np.float64)]
    solved_guesses = [float(np.asarray(s0))]
    cs = None
    if claimed_state is not None:
        cs = np.asarray(claimed_state, np.float64)
        if cs.shape != (n,) or not np.all(np.isfinite(cs)):
            raise ValueError(f"claimed_state must be a finite ({n},) state "
                             f"({', '.join(model.state_names)}), got {cs.shape}")
        guesses.append(cs)
        solved_guesses.append(0.0 if claimed_solved is None else float(claimed_solved))
    # one or two guesses: the 2-lane bucket's compiled step, as every single cycle solves
    n_guess = len(guesses)  # one problem per guess: the design as a batch of them
    sol = find_cycle(model, broadcast_params(params, n_guess), pinned_value,
                     guess=np.stack(guesses),
                     solved_guess=(np.asarray(solved_guesses) if model.solved is not None
                                   else None),
                     driver="queue", workers=1, newton=newton, progress=False)
    return sol, cs


def _which_cycle(model, status, states, solved, cs, claimed_solved, cycle_tol):
    """``(max|Δ| of the re-solved cycle from the claimed one (NaN: none), the lane simulated,
    which cycle that is in words)``; ``ValueError`` if neither converged."""
    if cs is not None and status[0] == Status.OK:
        diff = np.max(np.abs(states[0] - cs))
        if model.solved is not None and claimed_solved is not None:
            diff = max(diff, abs(solved[0] - float(claimed_solved)))
        diff = float(diff)
    else:
        diff = float("nan")
    if status[0] == Status.OK and (cs is None or diff <= cycle_tol):
        return diff, 0, "re-solved from the default guess"
    if cs is not None and status[1] == Status.OK:
        return diff, 1, "the claimed cycle, re-solved from itself"
    if status[0] == Status.OK:
        return diff, 0, "re-solved from the default guess (the claimed state is not a cycle)"
    raise ValueError(f"no cycle to simulate: from the default guess "
                     f"{status_word(int(status[0]))}"
                     + (f", from the claimed state {status_word(int(status[1]))}"
                        if cs is not None else ""))


def _simulate(model, p_star, x_star, A, md, sol, j, dx, strides, progress):
    """The nonlinear transients from ``x* + dx`` (one lane each) and of the unperturbed cycle
    (lane 0)."""
    from ..control import Linearisation, transient

    n = model.state_size
    # lane 0: the unperturbed cycle (its residual, ~1e-12, grows at an unstable cycle's rate:
    # subtracted); one batch size per model (n + 2 lanes, padded): one compiled scan for all
    rows = dx.shape[0]
    lanes = np.vstack([np.zeros((1, n)), dx, np.repeat(dx[-1:], n + 1 - rows, axis=0)])
    lin = Linearisation(model=model, params=p_star, state=x_star, controls=np.zeros(0),
                        control_names=(), A=A, B=np.zeros((n, 0)), modes=md,
                        residual=float(np.asarray(sol.residual)[j]),
                        status=int(np.asarray(sol.status)[j]))
    return transient(lin, lanes, strides=int(strides), chunk_size=n + 2, progress=progress)


def _observed_rates(tr, rows, v, members, x_star, floor, ceiling):
    """``(deviations (rows, N), failed_at, observed rates, fit windows)`` of the transients."""
    states_k = np.asarray(tr.states)  # (lanes, N+1, n)
    resid = np.diff(states_k, axis=1)  # r_k = x_{k+1} − x_k, (lanes, N, n)
    resid = resid[1:rows + 1] - resid[:1]
    failed_at = np.asarray(tr.failed_at)[1:rows + 1]
    ref_fail = int(np.asarray(tr.failed_at)[0])
    if ref_fail >= 0:
        failed_at = np.where(failed_at < 0, ref_fail, np.minimum(failed_at, ref_fail))
    # modal coordinates w_iᴴ r_k (rows of V⁻¹: left eigenvectors); row 0 measures every
    # counting mode, each later row its own mode only (so that quadratic coupling into a
    # faster-growing mode does not hide a fast-decaying one)
    modal = np.einsum("in,bkn->bki", np.linalg.inv(v), resid.astype(complex))
    e = np.stack([np.linalg.norm(modal[b][:, members[b]], axis=-1) for b in range(rows)])
    scale = max(1.0, float(np.max(np.abs(x_star))))
    obs, win = [], []
    for b in range(rows):
        stop = None if failed_at[b] < 0 else int(failed_at[b])
        r, ab = fit_rate(e[b], floor=floor * scale, ceiling=ceiling, stop=stop)
        obs.append(r)
        win.append(ab)
    return e, failed_at, obs, win


def verify(model, params, pinned_value=None, *, claimed_state=None, claimed_solved=None,
           claimed_rate=None, design=None, strides: int = 200, amplitude: float = 1e-6,
           floor: float = 1e-11, ceiling: float = 1e-3, rate_tol: float = 0.01,
           cycle_tol: float = 1e-6, newton=None, progress: bool = False) -> Verification:
    """Verify one design of ``model`` independently (module docstring).

    **Arguments:**

    - ``model``, ``params`` (the design's parameters; the solved one, e.g. γ, is solved
      for), ``pinned_value`` (e.g. θ_CT or α0; default the model's);
    - ``claimed_state``/``claimed_solved``: the optimiser's cycle, compared with the
      re-solved one; ``claimed_rate``: its recorded max |z|; ``design``: names → values
      (reported only);
    - ``strides``: N strides simulated; ``amplitude``: 2-norm of each initial perturbation;
      ``floor``, ``ceiling``: the fit window on the deviation (module docstring; ``floor`` is
      relative to ``max(1, max|x*|)``);
    - ``rate_tol``: |observed − predicted| allowed, relative to ``max(1, predicted)`` (the
      fit is good to ~1e-5 where the window spans ≥ 10 strides and the largest |z| is well
      separated from the next; a fast-growing mode, |z| ≈ 3, crosses the window in 4–5
      strides: ~3e-3);
    - ``cycle_tol``: max |Δ(state, solved)| for "the same cycle" (Newton's tolerance is
      1e-10; a different cycle differs by O(1)).

    **Returns** :class:`Verification`.  ``ValueError`` for bad arguments, or when no cycle
    can be simulated (neither the default guess nor the claimed state converges).
    """
    import jax.numpy as jnp

    from ..gait import NewtonOptions, modes

    _check_arguments(model, strides, amplitude, floor, ceiling, rate_tol, cycle_tol)
    newton = NewtonOptions() if newton is None else newton
    params = model.validate(params)
    if model.pinned is not None:
        pinned_value = float(model.default_pinned if pinned_value is None else pinned_value)
    sol, cs = _resolve(model, params, pinned_value, claimed_state, claimed_solved, newton)
    status = np.asarray(sol.status)
    states = np.asarray(sol.state)
    solved = np.asarray(sol.solved, np.float64)
    diff, j, which = _which_cycle(model, status, states, solved, cs, claimed_solved, cycle_tol)
    x_star = states[j]
    p_star = params if model.solved is None else model.set_param(
        params, model.solved, jnp.asarray(solved[j], jnp.float64))
    A = np.asarray(sol.jacobian)[j]
    md = modes(model, jnp.asarray(A), jnp.asarray(np.asarray(sol.dS_dsolved)[j]))
    z = np.asarray(md.eigenvalues)
    v = np.asarray(md.eigenvectors)
    neutral = np.asarray(md.neutral)
    dx, pred, members = _perturbations(z, v, neutral, amplitude)
    rows = dx.shape[0]
    tr = _simulate(model, p_star, x_star, A, md, sol, j, dx, strides, progress)
    e, failed_at, obs, win = _observed_rates(tr, rows, v, members, x_star, floor, ceiling)
    counting = ~neutral
    return Verification(
        design=dict(design or {}), pinned_value=pinned_value,
        resolve_status=int(status[0]), state=states[0], solved=float(solved[0]),
        claimed_state=cs,
        claimed_solved=None if claimed_solved is None else float(claimed_solved),
        cycle_difference=diff, cycle_tol=float(cycle_tol), simulated=which,
        eigenvalues=z, neutral=neutral,
        predicted_rate=float(np.max(np.abs(z[counting]))),
        claimed_rate=float("nan") if claimed_rate is None else float(claimed_rate),
        perturbation=dx, predicted=pred, deviation=e, observed=np.asarray(obs),
        window=np.asarray(win, int), transient_status=np.asarray(tr.status)[1:rows + 1],
        failed_at=failed_at, rate_tol=float(rate_tol))
