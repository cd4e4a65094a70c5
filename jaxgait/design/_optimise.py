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
import os
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import _validate
from .._compile import jit
from .._progress import progress_bar
from .._status import Status, status_word
from ..gait import NewtonOptions, default_guesses, steady_cycle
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
    was computed.
    """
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
    model = space.model
    if isinstance(starts, (int, np.integer)):
        theta0 = space.sample(int(starts), seed)
    else:
        theta0 = np.asarray(starts, np.float64)
        if theta0.ndim != 2 or theta0.shape[1] != space.size:
            raise ValueError(f"starts must be an int or an array (N, {space.size}) of "
                             f"{space.names}, got shape {theta0.shape}")
    u = space.unconstrained(theta0)
    n_starts = u.shape[0]
    opt = optax.adam(0.05) if optimizer is None else optimizer
    kinds = tuple(c.kind for c in constraints)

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

    value_grad = jit(jax.vmap(jax.value_and_grad(loss_one, has_aux=True)))
    update = jit(jax.vmap(opt.update))

    # first cycles of every start, from the model's default guesses (or ``guess``), by the same compiled
    # (vmapped) loss and gradient as the steps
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
    lam = np.zeros((n_starts, len(constraints)))
    (loss, aux), grad = value_grad(jnp.asarray(u), guess, solved_guess, lam)
    loss, grad = np.asarray(loss), np.asarray(grad)
    st = np.asarray(aux["status"])
    keep = st == Status.OK
    dropped = [{"theta": dict(zip(space.names, map(float, theta0[i]))),
                "status": status_word(int(st[i]))} for i in np.flatnonzero(~keep)]
    if not keep.any():
        raise ValueError(f"none of the {n_starts} starts has a cycle from the model's default "
                         f"guess (first: {dropped[0]['status']}); narrow the bounds")
    # lanes without a cycle become copies of the first start that has one (same compiled
    # batch shape, no Newton work wasted on them) and are left out of the result
    clone = np.where(keep, np.arange(n_starts), np.flatnonzero(keep)[0])
    u, loss, grad = u[clone], loss[clone], grad[clone]
    guess, solved_guess = np.asarray(aux["state"])[clone], np.asarray(aux["solved"])[clone]
    aux = {k: np.asarray(v)[clone] for k, v in aux.items()}
    if not np.all(np.isfinite(grad)):
        raise ValueError("the loss has a non-finite gradient at a converged cycle; if it "
                         "uses ∇S or eigenvalues, use order=2")
    opt_state = jax.vmap(opt.init)(jnp.asarray(u))
    delta, opt_state = update(jnp.asarray(grad), opt_state, jnp.asarray(u))
    delta = np.asarray(delta)
    scale = np.ones(n_starts)
    rec = {k: [] for k in ("theta", "objective", "constraints", "max_abs_z", "loss",
                           "accepted", "step_scale", "trial_status")}

    def record(acc, trial_status):
        rec["theta"].append(np.asarray(space.values(jnp.asarray(u))))
        rec["objective"].append(np.asarray(aux_u["f"]))
        rec["constraints"].append(np.asarray(aux_u["c"]).reshape(n_starts, len(constraints)))
        rec["max_abs_z"].append(np.asarray(aux_u["max_abs_z"]))
        rec["loss"].append(loss)
        rec["accepted"].append(acc)
        rec["step_scale"].append(scale.copy())
        rec["trial_status"].append(trial_status)

    aux_u = {k: np.asarray(v) for k, v in aux.items()}
    record(np.ones(n_starts, bool), np.asarray(aux_u["status"]).astype(np.int32))
    meta = dict(seed=int(seed), steps=int(steps), starts=int(n_starts), rho=float(rho),
                multiplier_every=int(multiplier_every), order=int(order),
                optimizer=repr(opt) if optimizer is not None else "optax.adam(0.05)",
                model=type(model).__name__, dropped_starts=dropped)

    def result():
        status = np.asarray(aux_u["status"])
        return DesignResult(
            names=space.names, bounds=space.bounds,
            constraint_names=tuple(c.name for c in constraints), constraint_kinds=kinds,
            **{k: np.asarray(v)[:, keep] for k, v in rec.items()},
            status=status[keep].astype(np.int32), state=guess[keep],
            solved=solved_guess[keep], meta=dict(meta, steps_done=len(rec["loss"]) - 1),
            space=space)

    show = progress if progress is not None else True
    bar = progress_bar(range(steps), desc="design steps", unit="step", disable=not show)
    try:
        for k in bar:
            moving = scale >= min_step_scale
            if not moving.any():
                break
            trial = u + (scale * moving)[:, None] * delta
            (t_loss, t_aux), t_grad = value_grad(jnp.asarray(trial), guess, solved_guess, lam)
            t_loss, t_grad = np.asarray(t_loss), np.asarray(t_grad)
            t_st = np.asarray(t_aux["status"])
            finite = np.isfinite(t_loss) & np.all(np.isfinite(t_grad), axis=1)
            acc = moving & (t_st == Status.OK) & finite
            # why a trial was refused: its cycle's status, or NONFINITE for a converged cycle
            # whose loss or gradient is not finite (−1: the lane did not move)
            why = np.where(moving, np.where((t_st == Status.OK) & ~finite, int(Status.NONFINITE),
                                            t_st), -1).astype(np.int32)
            u = np.where(acc[:, None], trial, u)
            loss = np.where(acc, t_loss, loss)
            grad = np.where(acc[:, None], t_grad, grad)
            for key in aux_u:
                a = np.asarray(t_aux[key])
                aux_u[key] = np.where(acc.reshape((-1,) + (1,) * (a.ndim - 1)), a, aux_u[key])
            guess, solved_guess = aux_u["state"], aux_u["solved"]
            if acc.any():
                d_new, s_new = update(jnp.asarray(grad), opt_state, jnp.asarray(u))
                delta = np.where(acc[:, None], np.asarray(d_new), delta)
                opt_state = jax.tree.map(
                    lambda a, b: jnp.where(acc.reshape((-1,) + (1,) * (a.ndim - 1)), a, b),
                    s_new, opt_state)
            scale = np.where(acc, np.minimum(1.0, 2 * scale), np.where(moving, 0.5 * scale,
                                                                        scale))
            if constraints and (k + 1) % multiplier_every == 0:
                c = aux_u["c"]
                lam = np.where(np.array(kinds) == "eq", lam + rho * c,
                               np.maximum(0.0, lam + rho * c))
                # the loss and its gradient change with the multipliers: re-evaluate at the
                # accepted designs (same cycles) and propose the next steps from there
                (loss, aux2), grad = value_grad(jnp.asarray(u), guess, solved_guess, lam)
                loss, grad = np.asarray(loss), np.asarray(grad)
                ok2 = np.asarray(aux2["status"]) == Status.OK
                d_new, s_new = update(jnp.asarray(grad), opt_state, jnp.asarray(u))
                delta = np.where(ok2[:, None], np.asarray(d_new), delta)
                opt_state = jax.tree.map(
                    lambda a, b: jnp.where(ok2.reshape((-1,) + (1,) * (a.ndim - 1)), a, b),
                    s_new, opt_state)
            # record the step before a periodic save, so the saved history's last design is
            # the one whose cycle is saved as ``state``/``solved``
            record(acc, why)
            if constraints and (k + 1) % multiplier_every == 0 and history:
                result().save(history)
            if show:
                bar.set_postfix(best=f"{np.nanmin(aux_u['f']):.4g}",
                                accepted=f"{acc.sum()}/{moving.sum()}")
    except KeyboardInterrupt:
        pass
    finally:
        bar.close()
    res = result()
    if history:
        res.save(history)
    return res
