"""Gradient-based design optimisation through the steady cycle, on optax.

The loss of one design ``u`` (unconstrained coordinates of a :class:`DesignSpace`) is built on
the differentiable cycle of :func:`jaxgait.gait.steady_cycle` (implicit derivatives, exact):

    L(u) = f + Σ_i [λ_i h_i + ρ/2 h_i²] + Σ_j ρ/2 [max(0, g_j + μ_j/ρ)² − (μ_j/ρ)²]

— the augmented Lagrangian (Powell–Hestenes–Rockafellar) of the objective ``f`` with equality
targets ``h_i = q_i − target = 0`` (e.g. a speed V = 2: θ_CT is then a design variable and the
target is met by the multiplier, not by pinning, so the same mechanism serves any output) and
inequalities ``g_j = q_j − bound ≤ 0`` (e.g. ``soft_spectral_radius ≤ 0.95``, ``−impulse ≤ 0``).
Every ``multiplier_every`` steps ``λ ← λ + ρ h``, ``μ ← max(0, μ + ρ g)``.

Many starts run at once (``vmap`` over designs; each lane's cycle re-solved from its previous
cycle).  Steps are proposed by an optax optimiser (Adam by default) and *accepted only if the
cycle at the trial design converges* as a clean cycle (status OK — a flagged cycle, e.g. swing
clearance violated, is refused too) with a finite loss and gradient; a refused step is never
used: the lane keeps its design, its optimiser state and its proposed update, and tries half
the step next time (doubling back to the full step after each accepted one).
"""
from __future__ import annotations

import dataclasses
import json
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate
from .._compile import jit
from .._progress import progress_bar
from .._status import Status, status_word
from ..gait import NewtonOptions, default_guesses, steady_cycle
from ._multistart import (MultistartOptions, clone_dead_lanes, initial_designs, run,
                          where_lanes)
from ._space import DesignSpace


@dataclasses.dataclass(frozen=True)
class Constraint:
    """``fn(sol, params) = target`` (``kind="eq"``) or ``fn(sol, params) ≤ target``
    (``kind="le"``); ``fn`` traceable, differentiable through the cycle."""

    fn: Callable
    kind: str
    target: float
    name: str

    def __post_init__(self):
        if self.kind not in ("eq", "le"):
            raise ValueError(f"kind must be 'eq' or 'le', got {self.kind!r}")


def equal(fn, target, name="equality") -> Constraint:
    """Equality target ``fn(sol, params) = target``."""
    return Constraint(fn, "eq", float(target), name)


def at_most(fn, bound, name="upper limit") -> Constraint:
    """Inequality ``fn(sol, params) ≤ bound``."""
    return Constraint(fn, "le", float(bound), name)


def at_least(fn, bound, name="lower limit") -> Constraint:
    """Inequality ``fn(sol, params) ≥ bound``."""
    return Constraint(lambda s, p: -fn(s, p), "le", -float(bound), name)


@dataclasses.dataclass
class DesignResult:
    """History of a multi-start optimisation (NumPy arrays; ``T`` recorded steps, ``N``
    starts, ``d`` variables, ``c`` constraints).

    - ``names``, ``bounds``; ``theta`` (T, N, d) the accepted design at each step;
    - ``objective`` (T, N), ``constraints`` (T, N, c) (``q − target``: 0 for equalities,
      ≤ 0 when an inequality holds), ``max_abs_z`` (T, N) the true stability margin;
    - ``loss`` (T, N), ``accepted`` (T, N) whether the step's trial was accepted,
      ``step_scale`` (T, N), ``trial_status`` (T, N) the status of each step's trial cycle
      (``Status.NONFINITE`` for a converged one with a non-finite loss or gradient; −1 for a
      lane that did not move), ``status`` (N,) of each start's last cycle;
    - ``state`` (N, n) and ``solved`` (N,) the final cycles; ``meta`` (seed, optimiser, …).
    """

    names: tuple
    bounds: dict
    constraint_names: tuple
    constraint_kinds: tuple
    theta: np.ndarray
    objective: np.ndarray
    constraints: np.ndarray
    max_abs_z: np.ndarray
    loss: np.ndarray
    accepted: np.ndarray
    step_scale: np.ndarray
    trial_status: np.ndarray
    status: np.ndarray
    state: np.ndarray
    solved: np.ndarray
    meta: dict
    #: the :class:`DesignSpace` (not saved: ``None`` after :meth:`load`)
    space: object = dataclasses.field(default=None, repr=False, compare=False)

    def feasible(self, tol: float = 1e-3):
        """(N,) whether each start's final design meets every constraint within ``tol``
        and has a clean cycle."""
        if self.theta.shape[0] == 0:
            return np.zeros(self.status.shape, bool)
        c = self.constraints[-1]
        ok = self.status == Status.OK
        for j, kind in enumerate(self.constraint_kinds):
            ok &= (np.abs(c[:, j]) <= tol) if kind == "eq" else (c[:, j] <= tol)
        return ok

    def best(self, tol: float = 1e-3) -> int:
        """Index of the feasible start with the lowest final objective (ValueError if none)."""
        ok = self.feasible(tol)
        if not ok.any():
            raise ValueError("no start ended feasible (see constraints and status)")
        f = np.where(ok, self.objective[-1], np.inf)
        return int(np.argmin(f))

    def design(self, i: int) -> dict:
        """Final design variables of start ``i`` as a dict."""
        return {k: float(v) for k, v in zip(self.names, self.theta[-1, i])}

    def verify(self, i: int | None = None, *, space: DesignSpace | None = None, **kwargs):
        """Verify start ``i``'s final design independently (default: :meth:`best`):
        :func:`jaxgait.design.verify` on its parameters, with its recorded cycle and max |z|
        as the claims.  ``space``: the :class:`DesignSpace` (needed after :meth:`load`);
        ``kwargs`` go to :func:`~jaxgait.design.verify`.  **Returns**
        :class:`~jaxgait.design.Verification`."""
        from ._verify import verify

        space = self.space if space is None else space
        if not isinstance(space, DesignSpace):
            raise ValueError("space must be the DesignSpace the result was optimised over "
                             "(a loaded result does not keep it)")
        if tuple(space.names) != tuple(self.names):
            raise ValueError(f"space has the variables {space.names}, the result {self.names}")
        n = self.theta.shape[1]
        i = self.best() if i is None else int(i)
        if not (0 <= i < n):
            raise ValueError(f"i must lie in [0, {n}), got {i}")
        prm, pinned = space.at(self.theta[-1, i])
        model = space.model
        return verify(model, prm, pinned, claimed_state=self.state[i],
                      claimed_solved=(float(self.solved[i]) if model.solved is not None
                                      else None),
                      claimed_rate=float(self.max_abs_z[-1, i]), design=self.design(i),
                      **kwargs)

    def save(self, path: str) -> str:
        """Write ``path`` (``.npz``: arrays) and ``path`` with ``.json`` (metadata)."""
        base = path[:-4] if path.endswith(".npz") else path
        arrays = {k: getattr(self, k) for k in ("theta", "objective", "constraints",
                                                 "max_abs_z", "loss", "accepted",
                                                 "step_scale", "trial_status", "status",
                                                 "state", "solved")}
        np.savez(base + ".npz", **arrays)
        meta = dict(self.meta, names=list(self.names), bounds=self.bounds,
                    constraint_names=list(self.constraint_names),
                    constraint_kinds=list(self.constraint_kinds),
                    status_words=[status_word(s) for s in self.status])
        with open(base + ".json", "w") as fh:
            json.dump(meta, fh, indent=2)
        return base + ".npz"

    @classmethod
    def load(cls, path: str) -> "DesignResult":
        base = path[:-4] if path.endswith(".npz") else path
        with open(base + ".json") as fh:
            meta = json.load(fh)
        with np.load(base + ".npz") as d:
            arrays = {k: d[k] for k in d.files}
        # histories written before refusal reasons were recorded
        arrays.setdefault("trial_status", np.full(arrays["accepted"].shape, -1, np.int32))
        names = tuple(meta.pop("names"))
        bounds = {k: tuple(v) for k, v in meta.pop("bounds").items()}
        cn = tuple(meta.pop("constraint_names"))
        ck = tuple(meta.pop("constraint_kinds"))
        meta.pop("status_words", None)
        return cls(names=names, bounds=bounds, constraint_names=cn, constraint_kinds=ck,
                   meta=meta, **arrays)


def _lagrangian(f, cvals, kinds, lam, rho):
    total = f
    for j, kind in enumerate(kinds):
        c = cvals[j]
        if kind == "eq":
            total = total + lam[j] * c + 0.5 * rho * c * c
        else:
            total = total + 0.5 * rho * (jnp.maximum(0.0, c + lam[j] / rho) ** 2
                                         - (lam[j] / rho) ** 2)
    return total


def _check_request(space, constraints, steps, rho, multiplier_every, history, guess,
                   solved_guess):
    """The argument checks of :func:`optimise` (``ValueError`` naming the argument);
    **returns** ``(constraints, guess, solved_guess)`` as tuples / float64 arrays."""
    if not isinstance(space, DesignSpace):
        raise ValueError(f"space must be a DesignSpace, got {type(space).__name__}")
    if history is not None:  # written after the work: refused before it
        _validate.npz_json(history, "history")
    guess, solved_guess = (None if v is None else _validate.real(k, v)
                           for k, v in (("guess", guess), ("solved_guess", solved_guess)))
    constraints = tuple(constraints)
    for c in constraints:
        if not isinstance(c, Constraint):
            raise ValueError(f"constraints must be Constraint terms (design.equal / at_most / "
                             f"at_least), got {type(c).__name__}")
    if not (isinstance(steps, int) and steps >= 0):
        raise ValueError(f"steps must be a non-negative integer, got {steps!r}")
    if not (rho > 0):
        raise ValueError(f"rho must be > 0, got {rho}")
    if not (isinstance(multiplier_every, int) and multiplier_every >= 1):
        raise ValueError(f"multiplier_every must be a positive integer, got {multiplier_every!r}")
    return constraints, guess, solved_guess


def _first_guesses(space, u, guess, solved_guess):
    """The first cycles' guesses of every start: the model's default guesses, or ``guess``
    (N, n) (its pinned coordinate set to each start's) and ``solved_guess`` (N,)."""
    model = space.model
    p_all, pin_all = jax.vmap(space.params)(jnp.asarray(u))
    g_def, s_def = default_guesses(model, p_all, pin_all if model.pinned is not None else None)
    if guess is None:
        guess = np.asarray(g_def)
    else:
        guess = np.array(guess, np.float64)
        if guess.shape != np.shape(g_def):
            raise ValueError(f"guess must have shape {np.shape(g_def)} (starts, state), got "
                             f"{guess.shape}")
        if model.pinned is not None:
            guess[:, model.pinned] = np.asarray(pin_all)
    if solved_guess is None:
        solved_guess = np.asarray(s_def, np.float64)
    else:
        solved_guess = np.broadcast_to(np.asarray(solved_guess, np.float64),
                                       np.shape(s_def)).copy()
    return guess, solved_guess


@dataclasses.dataclass
class _Lanes:
    """The state of every lane between steps (host arrays, leading axis the lanes): the
    accepted designs ``u`` with their loss, gradient and cycle outputs ``aux`` (whose
    ``state``/``solved`` are the next trial's guesses), the proposed update ``delta``, the
    optimiser state, the step scale, the multipliers ``lam``; ``rec`` the recorded history;
    ``keep`` the starts that had a first cycle, ``meta`` the result's metadata."""

    u: np.ndarray
    loss: np.ndarray
    grad: np.ndarray
    aux: dict
    delta: np.ndarray
    opt_state: object
    scale: np.ndarray
    lam: np.ndarray
    rec: dict
    keep: np.ndarray
    meta: dict


_RECORDED = ("theta", "objective", "constraints", "max_abs_z", "loss", "accepted", "step_scale",
             "trial_status")


class _DesignSteps:
    """The solver of :func:`optimise` (the :class:`~._multistart.MultistartSolver` protocol):
    the compiled batched loss and gradient, the optimiser's update and the refused-step rule
    (module docstring)."""

    def __init__(self, space, objective, constraints, opt, *, rho, multiplier_every, order,
                 newton, min_step_scale):
        model = space.model
        self.space, self.constraints, self.opt = space, constraints, opt
        self.kinds = tuple(c.kind for c in constraints)
        self.rho, self.multiplier_every = rho, multiplier_every
        self.min_step_scale = min_step_scale
        kinds = self.kinds

        def loss_one(u1, x0, s0, lam):
            prm, pin = space.params(u1)
            sol = steady_cycle(model, prm, pin, guess=x0,
                               solved_guess=None if model.solved is None else s0,
                               newton=newton, order=order)
            f = objective(sol, prm)
            cv = jnp.stack([c.fn(sol, prm) - c.target for c in constraints]) if constraints \
                else jnp.zeros(0)
            total = _lagrangian(f, cv, kinds, lam, rho)
            aux = dict(f=f, c=cv, status=sol.status, state=sol.state, solved=sol.solved,
                       max_abs_z=sol.modes.max_magnitude)
            return total, aux

        self.value_grad = jit(jax.vmap(jax.value_and_grad(loss_one, has_aux=True)))
        self.update = jit(jax.vmap(opt.update))

    def _evaluate(self, u, aux, lam):
        (loss, t_aux), grad = self.value_grad(jnp.asarray(u), aux["state"], aux["solved"], lam)
        return np.asarray(loss), t_aux, np.asarray(grad)

    def init(self, theta0, u, guess, solved_guess, meta) -> _Lanes:
        """The first cycles of every start (by the same compiled loss and gradient as the
        steps), dead lanes cloned, the first proposed update and the first record."""
        n_starts = u.shape[0]
        lam = np.zeros((n_starts, len(self.constraints)))
        loss, aux, grad = self._evaluate(u, dict(state=guess, solved=solved_guess), lam)
        st = np.asarray(aux["status"])
        keep = st == Status.OK
        dropped = [{"theta": dict(zip(self.space.names, map(float, theta0[i]))),
                    "status": status_word(int(st[i]))} for i in np.flatnonzero(~keep)]
        clone = clone_dead_lanes(keep, st)
        u, loss, grad = u[clone], loss[clone], grad[clone]
        aux = {k: np.asarray(v)[clone] for k, v in aux.items()}
        if not np.all(np.isfinite(grad)):
            raise ValueError("the loss has a non-finite gradient at a converged cycle; if it "
                             "uses ∇S or eigenvalues, use order=2")
        opt_state = jax.vmap(self.opt.init)(jnp.asarray(u))
        delta, opt_state = self.update(jnp.asarray(grad), opt_state, jnp.asarray(u))
        lanes = _Lanes(u=u, loss=loss, grad=grad, aux=aux, delta=np.asarray(delta),
                       opt_state=opt_state, scale=np.ones(n_starts), lam=lam,
                       rec={k: [] for k in _RECORDED}, keep=keep,
                       meta=dict(meta, dropped_starts=dropped))
        self._record(lanes, np.ones(n_starts, bool), aux["status"].astype(np.int32))
        return lanes

    def _record(self, s: _Lanes, acc, trial_status):
        n = s.u.shape[0]
        for k, v in zip(_RECORDED, (
                np.asarray(self.space.values(jnp.asarray(s.u))), np.asarray(s.aux["f"]),
                np.asarray(s.aux["c"]).reshape(n, len(self.constraints)),
                np.asarray(s.aux["max_abs_z"]), s.loss, acc, s.scale.copy(), trial_status)):
            s.rec[k].append(v)

    def _propose(self, s: _Lanes, mask):
        """New proposed updates (and optimiser states) of the lanes in ``mask``."""
        d_new, s_new = self.update(jnp.asarray(s.grad), s.opt_state, jnp.asarray(s.u))
        s.delta = where_lanes(mask, np.asarray(d_new), s.delta)
        s.opt_state = where_lanes(mask, s_new, s.opt_state)

    def terminate(self, s: _Lanes) -> bool:
        return not (s.scale >= self.min_step_scale).any()

    def step(self, s: _Lanes, k: int):
        moving = s.scale >= self.min_step_scale
        trial = s.u + (s.scale * moving)[:, None] * s.delta
        t_loss, t_aux, t_grad = self._evaluate(trial, s.aux, s.lam)
        t_st = np.asarray(t_aux["status"])
        finite = np.isfinite(t_loss) & np.all(np.isfinite(t_grad), axis=1)
        acc = moving & (t_st == Status.OK) & finite
        # why a trial was refused: its cycle's status, or NONFINITE for a converged cycle
        # whose loss or gradient is not finite (−1: the lane did not move)
        why = np.where(moving, np.where((t_st == Status.OK) & ~finite, int(Status.NONFINITE),
                                        t_st), -1).astype(np.int32)
        s = dataclasses.replace(s, u=where_lanes(acc, trial, s.u),
                                loss=where_lanes(acc, t_loss, s.loss),
                                grad=where_lanes(acc, t_grad, s.grad),
                                aux=where_lanes(acc, {q: np.asarray(t_aux[q]) for q in s.aux},
                                                s.aux))
        if acc.any():
            self._propose(s, acc)
        s.scale = np.where(acc, np.minimum(1.0, 2 * s.scale),
                           np.where(moving, 0.5 * s.scale, s.scale))
        if self._updates_multipliers(k):
            c = s.aux["c"]
            s.lam = np.where(np.array(self.kinds) == "eq", s.lam + self.rho * c,
                             np.maximum(0.0, s.lam + self.rho * c))
            # the loss and its gradient change with the multipliers: re-evaluate at the
            # accepted designs (same cycles) and propose the next steps from there
            s.loss, aux2, s.grad = self._evaluate(s.u, s.aux, s.lam)
            self._propose(s, np.asarray(aux2["status"]) == Status.OK)
        # recorded before a periodic save, so the saved history's last design is the one
        # whose cycle is saved as ``state``/``solved``
        self._record(s, acc, why)
        return s, (acc, moving)

    def _updates_multipliers(self, k: int) -> bool:
        """Step ``k`` ends with a multiplier update (every ``multiplier_every`` steps, with
        constraints)."""
        return bool(self.constraints) and (k + 1) % self.multiplier_every == 0

    def save_after(self, k: int) -> bool:
        """After every multiplier update."""
        return self._updates_multipliers(k)

    def postfix(self, s: _Lanes, info) -> dict:
        acc, moving = info
        return dict(best=f"{np.nanmin(s.aux['f']):.4g}", accepted=f"{acc.sum()}/{moving.sum()}")

    def result(self, s: _Lanes) -> DesignResult:
        keep = s.keep
        return DesignResult(
            names=self.space.names, bounds=self.space.bounds,
            constraint_names=tuple(c.name for c in self.constraints),
            constraint_kinds=self.kinds,
            **{k: np.asarray(v)[:, keep] for k, v in s.rec.items()},
            status=np.asarray(s.aux["status"])[keep].astype(np.int32),
            state=s.aux["state"][keep], solved=s.aux["solved"][keep],
            meta=dict(s.meta, steps_done=len(s.rec["loss"]) - 1), space=self.space)


def optimise(space: DesignSpace, objective: Callable, *, constraints=(), starts=16,
             seed: int = 0, steps: int = 100, optimizer=None, rho: float = 10.0,
             multiplier_every: int = 10, order: int = 2,
             newton: NewtonOptions = NewtonOptions(), min_step_scale: float = 1e-4,
             progress: bool | None = None, history: str | None = None, guess=None,
             solved_guess=None) -> DesignResult:
    """Minimise ``objective(sol, params)`` over ``space`` subject to ``constraints``.

    **Arguments:**

    - ``space``: :class:`DesignSpace`; ``objective(sol, params) -> scalar`` traceable (``sol``
      the differentiable :class:`~jaxgait.gait.CycleSolution`, ``params`` the model's
      parameters); e.g. :func:`soft_spectral_radius` or ``lambda s, p: s.solved`` (γ: the
      specific resistance of a passive runner, McGeer 1989 eq 7).
    - ``constraints``: :func:`equal`, :func:`at_most`, :func:`at_least` terms.
    - ``starts``: the number of starts (Latin hypercube of the box, from ``seed``) or an
      array (N, d) of initial designs.  Starts whose first cycle does not converge from the
      model's default guess (or ``guess``) are dropped (listed with their status in ``meta``); the rest
      run together (one ``vmap``), each lane's cycle re-solved from its previous one.
    - ``steps``: optimiser steps; ``optimizer``: an ``optax.GradientTransformation``
      (default ``optax.adam(0.05)`` on the unconstrained coordinates).
    - ``rho``, ``multiplier_every``: the augmented Lagrangian's penalty and multiplier update
      period (module docstring).
    - ``order``: 2 if the objective or a constraint uses ∇S or eigenvalues (second-order
      implicit derivatives), else 1 (cheaper).  A non-finite gradient at a converged cycle
      (e.g. an eigenvalue loss with ``order=1``) raises ``ValueError``.
    - ``history``: a path; the result is saved there after every ``multiplier_every`` steps
      and at the end (so an interrupted run keeps its history).
    - ``guess`` (N, n), ``solved_guess`` (N,): the first cycles' guesses (e.g. cycles
      continued to the starts by homotopy, where the default guess finds none); default
      ``model.default_guess`` of each start.

    **Returns** :class:`DesignResult`.  Ctrl-C stops after the current step and returns what
    was computed.  The loop is :func:`jaxgait.design._multistart.run`'s (shared with
    :func:`identify`).
    """
    constraints, guess, solved_guess = _check_request(space, constraints, steps, rho,
                                                      multiplier_every, history, guess,
                                                      solved_guess)
    theta0, u = initial_designs(space, starts, seed)
    import optax  # here: ~0.7 s of every process's start otherwise

    opt = optax.adam(0.05) if optimizer is None else optimizer
    solver = _DesignSteps(space, objective, constraints, opt, rho=rho,
                          multiplier_every=multiplier_every, order=order, newton=newton,
                          min_step_scale=min_step_scale)
    guess, solved_guess = _first_guesses(space, u, guess, solved_guess)
    meta = dict(seed=int(seed), steps=int(steps), starts=int(u.shape[0]), rho=float(rho),
                multiplier_every=int(multiplier_every), order=int(order),
                optimizer=repr(opt) if optimizer is not None else "optax.adam(0.05)",
                model=type(space.model).__name__)
    state = solver.init(theta0, u, guess, solved_guess, meta)
    options = MultistartOptions(steps=steps, history=history,
                                progress=True if progress is None else progress,
                                desc="design steps", unit="step")
    return run(solver, state, options, bar=progress_bar).result
