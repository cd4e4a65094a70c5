"""Least-squares identification of a design from published cycle quantities (any gait model).

Given printed values ``y_i`` of cycle quantities ``q_i`` — entries of the stride Jacobian ∇S
(McGeer 1989 eq 2, printed for the figure-2 cycle as eq 24), of the control Jacobian
∇_c S = ∂S/∂(controls) (eq 22, printed as eq 25), stride outputs such as τ0, functions of the
parameters such as the scissor period (eq 64) — find the designs θ that minimise

    Φ(θ) = ½ Σ_i r_i²,      r_i = (q_i(θ) − y_i) / σ_i,

with ``σ_i`` half a unit in the last printed digit (:func:`printed`): ``|r_i| ≤ 1`` is a fit
at the printed precision.  Every ``q_i`` is evaluated *at the steady cycle of θ*, which moves
with θ; its exact derivative is

    dq/dθ = ∂q/∂x · dx*/dθ + ∂q/∂θ,     dx*/dθ from the implicit-function theorem,

taken by forward mode: the cycle ``x*(θ)`` (and the solved slope γ*) by
:func:`jaxgait.gait.steady_cycle` (first order is enough for the cycle), and ∇S, ∂S/∂γ and
∇_c S as ``jax.jacfwd`` of the stride at ``(x*(θ), γ*(θ), θ)`` — so ``jacfwd`` over θ of the
whole gives the second derivatives ∂²S/∂x∂x, ∂²S/∂x∂θ, ∂²S/∂c∂x, ∂²S/∂c∂θ through the
integrators and events, no finite differences.

**Algorithm:** Levenberg–Marquardt (Marquardt's diagonal scaling, Nielsen's damping update)
on the unconstrained coordinates ``u`` of a :class:`~jaxgait.design.DesignSpace` (so every
iterate stays strictly inside the physical box), all starts at once: one compiled function —
``vmap`` over the starts of the quantities and their Jacobian, fixed batch shape — serves every
start and every iteration; the LM linear algebra (d × d) runs on the host in NumPy.  A trial
step whose cycle does not converge (or has a non-finite value) is refused and the damping
raised, as for a step that does not lower Φ.  (optimistix's ``LevenbergMarquardt`` would trace
the residual inside its own solver loop — a second compilation of the second-order stride
per problem — and has no notion of a refused step with a lost cycle; hence the small host
loop.)

At the end, :meth:`IdentificationResult.minima` groups the starts into distinct minima and
reports each with its residual per entry; Gauss–Newton standard errors
``sqrt(diag((J_θᵀ J_θ)⁻¹))`` (in units where ``σ`` is the printed precision) show how well the
printed data pin each parameter.
"""
from __future__ import annotations

import dataclasses
import decimal
import json
import math
import time
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate
from .._compile import jit
from .._progress import progress_bar
from .._status import Status, status_word
from ..gait import CycleSolution, NewtonOptions, default_guesses, hooks, steady_cycle
from ._multistart import (MultistartOptions, clone_dead_lanes, initial_designs, run,
                          where_lanes)
from ._space import DesignSpace


# ---------------------------------------------------------------------------- targets


@dataclasses.dataclass(frozen=True)
class Target:
    """Printed value(s) ``value`` with half-unit tolerance(s) ``tol`` (same shape)."""

    value: np.ndarray
    tol: np.ndarray

    def __post_init__(self):
        v = np.asarray(self.value, np.float64)
        t = np.broadcast_to(np.asarray(self.tol, np.float64), v.shape).copy()
        if not np.all(np.isfinite(v)):
            raise ValueError("target values must be finite")
        if not np.all(t > 0):
            raise ValueError(f"target tolerances must be > 0, got {t}")
        object.__setattr__(self, "value", v)
        object.__setattr__(self, "tol", t)


def _half_unit(s: str) -> float:
    d = decimal.Decimal(s.strip())
    return 0.5 * 10.0 ** d.as_tuple().exponent


def printed(values) -> Target:
    """A :class:`Target` from numbers as printed (strings, nested lists of strings): each value
    with the tolerance half a unit in its last printed digit, e.g. ``"0.002"`` → ±0.0005,
    ``"6.0"`` → ±0.05, ``"1.26"`` → ±0.005."""
    arr = np.asarray(values, dtype=object)
    flat = [str(s) for s in arr.ravel()]
    try:
        v = np.array([float(s) for s in flat]).reshape(arr.shape)
        t = np.array([_half_unit(s) for s in flat]).reshape(arr.shape)
    except (ValueError, decimal.InvalidOperation):
        raise ValueError(f"printed values must be decimal numbers as strings, got {values!r:.80}"
                         ) from None
    return Target(v, t)


# ---------------------------------------------------------------------------- quantities


class CycleFeatures(eqx.Module):
    """What a quantity may depend on, at the steady cycle of one design (all differentiable
    with respect to the design):

    - ``sol``: the :class:`~jaxgait.gait.CycleSolution` of
      :func:`~jaxgait.gait.steady_cycle` (``order=1``: its ``state``, ``solved`` and stride
      outputs carry derivatives; use ``jacobian`` below, not ``sol.jacobian``);
    - ``params``: the model's parameters of the design; ``pinned``: the pinned value;
    - ``jacobian``: ∇S = ∂S/∂x at the cycle (eq 2); ``dS_dsolved``: ∂S/∂γ (eq 3);
    - ``control_jacobian``: ∇_c S = ∂S/∂(``model.control_names``) (eq 22), (n, n_c).
    """

    sol: CycleSolution
    params: object
    pinned: jax.Array
    jacobian: jax.Array
    dS_dsolved: jax.Array
    control_jacobian: jax.Array


@dataclasses.dataclass(frozen=True)
class Quantity:
    """A named cycle quantity ``fn(features) -> array`` (any fixed shape); ``labels``: one name
    per element (flattened, C order), or ``None`` for ``name[i,j]``."""

    name: str
    fn: Callable
    labels: tuple | None = None


def stride_jacobian(model, name: str = "grad_S") -> Quantity:
    """∇S at the cycle (McGeer 1989 eq 2), entries labelled ``grad_S[row,column]`` by the
    model's state names (row: the component of S, column: the state it is differentiated
    by)."""
    s = model.state_names
    return Quantity(name, lambda f: f.jacobian,
                    tuple(f"{name}[{a},{b}]" for a in s for b in s))


def control_jacobian(model, name: str = "grad_c_S") -> Quantity:
    """∇_c S at the cycle (McGeer 1989 eq 22: columns ``model.control_names``)."""
    s, c = model.state_names, model.control_names
    if not c:
        raise ValueError(f"{type(model).__name__} has no control_names; ∇_c S is undefined")
    return Quantity(name, lambda f: f.control_jacobian,
                    tuple(f"{name}[{a},{b}]" for a in s for b in c))


def output(name: str, fn: Callable) -> Quantity:
    """A scalar (or array) quantity ``fn(features)``, e.g. ``lambda f: f.sol.stride.tau0``."""
    return Quantity(name, fn, None)


def _cycle_features(model, space: DesignSpace, newton, u, guess, solved_guess):
    prm, pin = space.params(u)
    sol = steady_cycle(model, prm, pin, guess=guess,
                       solved_guess=None if model.solved is None else solved_guess,
                       newton=newton, order=1)
    n = model.state_size
    controls = model.control_names
    it = hooks(model).for_iterations()

    def step(w):
        p = prm
        if model.solved is not None:
            p = model.set_param(p, model.solved, w[n])
        for k, name in enumerate(controls):
            p = model.set_param(p, name, w[n + 1 + k])
        return it.stride(w[:n], p)[0]

    # at the iteration's last point: the cycle where it converged; where it did not (the
    # cycle's state is NaN, the start or trial is refused by its status) a finite point, so
    # that the stride costs no more than in the solve
    s_now = sol.last_solved if model.solved is not None else jnp.zeros(())
    c_now = [jnp.asarray(model.get_param(prm, c), jnp.float64) for c in controls]
    w0 = jnp.concatenate([sol.last_iterate,
                          jnp.reshape(s_now, (1,)).astype(sol.last_iterate.dtype)]
                         + [jnp.reshape(c, (1,)) for c in c_now])
    jw = jax.jacfwd(step)(w0)
    return CycleFeatures(sol=sol, params=prm,
                         pinned=jnp.zeros(()) if pin is None else pin,
                         jacobian=jw[:, :n], dS_dsolved=jw[:, n], control_jacobian=jw[:, n + 1:])


class IdentificationProblem:
    """The quantities to fit, on a :class:`DesignSpace`; holds the one compiled evaluator
    (quantities and their exact Jacobian with respect to ``u``, ``vmap`` over starts), so
    that every :func:`identify` call with the same problem and the same number of starts
    reuses it (different targets included: the targets enter on the host)."""

    def __init__(self, space: DesignSpace, quantities, *,
                 newton: NewtonOptions = NewtonOptions()):
        if not isinstance(space, DesignSpace):
            raise ValueError(f"space must be a DesignSpace, got {type(space).__name__}")
        quantities = tuple(quantities)
        if not quantities:
            raise ValueError("quantities must name at least one Quantity")
        for q in quantities:
            if not isinstance(q, Quantity):
                raise ValueError(f"quantities must be Quantity terms (design.stride_jacobian, "
                                 f"control_jacobian, output), got {type(q).__name__}")
        names = [q.name for q in quantities]
        if len(set(names)) != len(names):
            raise ValueError(f"quantity names must be distinct, got {names}")
        self.space = space
        self.model = space.model
        self.quantities = quantities
        self.newton = newton
        self._compiled = {}
        # shapes and labels (abstract evaluation: nothing is compiled or run)
        n = self.model.state_size
        def all_quantities(u):
            f = _cycle_features(self.model, space, newton, u, jnp.zeros(n), jnp.zeros(()))
            return [jnp.asarray(q.fn(f)) for q in quantities]

        shapes = jax.eval_shape(all_quantities, jnp.zeros(space.size))
        self.shapes = {q.name: tuple(s.shape) for q, s in zip(quantities, shapes)}
        labels, slices, k = [], {}, 0
        for q in quantities:
            shape = self.shapes[q.name]
            size = int(np.prod(shape, dtype=int))
            if q.labels is not None:
                if len(q.labels) != size:
                    raise ValueError(f"quantity {q.name}: {len(q.labels)} labels for {size} "
                                     "elements")
                labels += list(q.labels)
            elif size == 1 and not shape:
                labels.append(q.name)
            else:
                labels += [f"{q.name}[{','.join(map(str, i))}]" for i in np.ndindex(*shape)]
            slices[q.name] = slice(k, k + size)
            k += size
        self.labels = tuple(labels)
        self.slices = slices
        self.size = k

    def __hash__(self):
        return id(self)

    def _one(self, u, guess, solved_guess):
        def q_of(u):
            f = _cycle_features(self.model, self.space, self.newton, u, guess, solved_guess)
            q = jnp.concatenate([jnp.ravel(jnp.asarray(qq.fn(f), jnp.float64))
                                 for qq in self.quantities])
            aux = dict(status=f.sol.status, state=f.sol.state, solved=f.sol.solved,
                       jacobian=f.jacobian, dS_dsolved=f.dS_dsolved)
            return q, (q, aux)

        jac, (q, aux) = jax.jacfwd(q_of, has_aux=True)(u)
        aux = {k: jax.lax.stop_gradient(v) for k, v in aux.items()}
        return dict(aux, q=q, dq_du=jac,
                    dtheta_du=jnp.diagonal(jax.jacfwd(self.space.values)(u)))

    def evaluate(self, u, guess, solved_guess):
        """Batched (N starts): ``dict(q (N, m), dq_du (N, m, d), dtheta_du (N, d), status,
        state, solved, jacobian, dS_dsolved)``; compiled once per batch size."""
        u = jnp.asarray(u, jnp.float64)
        N = u.shape[0]
        if N not in self._compiled:
            self._compiled[N] = jit(jax.vmap(self._one))
        out = self._compiled[N](u, jnp.asarray(guess, jnp.float64),
                                jnp.asarray(solved_guess, jnp.float64))
        return {k: np.asarray(v) for k, v in out.items()}

    def default_guesses(self, u):
        m = self.model
        p_all, pin_all = jax.vmap(self.space.params)(jnp.asarray(u))
        return default_guesses(m, p_all, pin_all if m.pinned is not None else None)

    def target_vectors(self, targets: dict):
        """``(y, σ, fitted)`` flat over the problem's elements; quantities without a target
        are reported but not fitted (``fitted`` False, σ = ∞)."""
        unknown = set(targets) - set(self.slices)
        if unknown:
            raise ValueError(f"targets for unknown quantities {sorted(unknown)}; known: "
                             f"{list(self.slices)}")
        y = np.zeros(self.size)
        s = np.full(self.size, np.inf)
        for name, t in targets.items():
            if not isinstance(t, Target):
                raise ValueError(f"target {name!r} must be a Target (design.printed(...) or "
                                 f"design.Target(value, tol)), got {type(t).__name__}")
            shape = self.shapes[name]
            if t.value.shape != shape:
                raise ValueError(f"target {name!r} has shape {t.value.shape}; the quantity has "
                                 f"shape {shape}")
            y[self.slices[name]] = t.value.ravel()
            s[self.slices[name]] = t.tol.ravel()
        fitted = np.isfinite(s)
        if not fitted.any():
            raise ValueError("targets must give at least one value to fit")
        return y, s, fitted


# ---------------------------------------------------------------------------- result


@dataclasses.dataclass
class IdentificationResult:
    """A multi-start identification (NumPy; ``N`` starts, ``d`` design variables, ``m``
    quantities, ``T`` recorded iterations).

    - ``names``, ``bounds``; ``labels`` (m,) the quantities' element names; ``target`` (m,),
      ``tol`` (m,) (``inf``: reported, not fitted);
    - ``theta0`` (N, d) the starts; ``theta`` (N, d) the final designs; ``q`` (N, m) their
      quantities; ``residual`` (N, m) ``(q − target)/tol`` (0 where not fitted); ``cost``
      (N,) ``½ Σ r²``; ``std_error`` (N, d) Gauss–Newton standard errors of θ (``inf``
      for a variable along a direction the data do not determine); ``residual_jacobian``
      (N, m, d) ``∂r/∂θ`` at the final designs (for :meth:`directions`);
    - ``status`` (N,) of the final cycles (−1: a start that never had a cycle), ``state``
      (N, n), ``solved`` (N,), ``jacobian`` (N, n, n) ∇S; ``dS_dsolved`` (N, n);
      only starts with a cycle carry results (:class:`~jaxgait.gait.CycleSolution`'s rule):
      a start of status −1 is NaN in every per-start array but ``theta0``;
    - ``cost_history`` (T, N), ``damping_history`` (T, N); ``meta`` (algorithm, timings,
      ``stop_reason`` per start: a minimum is a start stopped by ``gtol`` or ``xtol``; one
      stopped by the damping limit or the iteration count may still be on its way).
    """

    names: tuple
    bounds: dict
    labels: tuple
    target: np.ndarray
    tol: np.ndarray
    theta0: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    residual: np.ndarray
    cost: np.ndarray
    std_error: np.ndarray
    residual_jacobian: np.ndarray
    status: np.ndarray
    state: np.ndarray
    solved: np.ndarray
    jacobian: np.ndarray
    dS_dsolved: np.ndarray
    cost_history: np.ndarray
    damping_history: np.ndarray
    meta: dict

    _ARRAYS = ("target", "tol", "theta0", "theta", "q", "residual", "cost", "std_error",
               "residual_jacobian", "status", "state", "solved", "jacobian", "dS_dsolved", "cost_history",
               "damping_history")

    @property
    def fitted(self):
        return np.isfinite(self.tol)

    def max_abs_residual(self):
        """(N,) the largest |r_i| over the fitted entries (≤ 1: within the printed
        precision everywhere)."""
        return np.max(np.abs(self.residual[:, self.fitted]), axis=1)

    def minima(self, rtol: float = 1e-3):
        """Distinct minima among the starts with a clean final cycle, best first: a list of
        dicts ``(index, starts, stop_reason, theta, cost, max_abs_residual, std_error)`` (a
        start stopped by the damping limit or the iteration count is reported too: read its
        ``stop_reason``) — starts whose
        designs agree within ``rtol`` of the box width in every variable (or the scale of the
        value, for an infinite box side) are one minimum."""
        ok = np.flatnonzero(self.status == Status.OK)
        order = ok[np.argsort(self.cost[ok])]
        scale = np.array([hi - lo if math.isfinite(hi - lo) else max(1.0, abs(lo) + abs(hi))
                          for lo, hi in (self.bounds[n] for n in self.names)])
        scale = np.where(np.isfinite(scale), scale, 1.0)
        groups = []
        for i in order:
            for g in groups:
                if np.all(np.abs(self.theta[i] - self.theta[g[0]]) <= rtol * scale):
                    g.append(int(i))
                    break
            else:
                groups.append([int(i)])
        mar = self.max_abs_residual()
        why = self.meta.get("stop_reason", [None] * len(self.cost))
        return [dict(index=g[0], starts=g, stop_reason=why[g[0]], theta=dict(zip(self.names, map(float,
                                                                          self.theta[g[0]]))),
                     cost=float(self.cost[g[0]]), max_abs_residual=float(mar[g[0]]),
                     std_error=dict(zip(self.names, map(float, self.std_error[g[0]]))))
                for g in groups]

    def directions(self, i: int):
        """``(singular values (d,), V (d, d))`` of ``∂r/∂θ`` at start ``i`` (rows of V: the
        directions in θ, best determined first); a singular value ≈ 0 is a direction along
        which the fitted data do not change — a family of equally good designs."""
        _, sv, vt = np.linalg.svd(self.residual_jacobian[i], full_matrices=True)
        full = np.zeros(vt.shape[0])
        full[:sv.size] = sv
        return full, vt

    def best(self) -> int:
        """Index of the start with the least cost among those with a clean cycle."""
        ok = self.status == Status.OK
        if not ok.any():
            raise ValueError("no start ended with a clean cycle")
        return int(np.argmin(np.where(ok, self.cost, np.inf)))

    def design(self, i: int) -> dict:
        return {k: float(v) for k, v in zip(self.names, self.theta[i])}

    def table(self, i: int) -> list:
        """Rows ``(label, target, tol, value, residual)`` of start ``i`` (every quantity)."""
        return [(lab, float(self.target[k]), float(self.tol[k]), float(self.q[i, k]),
                 float(self.residual[i, k])) for k, lab in enumerate(self.labels)]

    def save(self, path: str) -> str:
        """Write ``path`` (``.npz``, the arrays) and ``path`` with ``.json`` (the rest)."""
        base = path[:-4] if path.endswith(".npz") else path
        np.savez(base + ".npz", **{k: getattr(self, k) for k in self._ARRAYS})
        meta = dict(self.meta, names=list(self.names),
                    bounds={k: list(v) for k, v in self.bounds.items()},
                    labels=list(self.labels),
                    status_words=[status_word(int(s)) if s >= 0 else "no start cycle"
                                  for s in self.status])
        with open(base + ".json", "w") as fh:
            json.dump(meta, fh, indent=2, default=float)
        return base + ".npz"

    @classmethod
    def load(cls, path: str) -> "IdentificationResult":
        base = path[:-4] if path.endswith(".npz") else path
        with open(base + ".json") as fh:
            meta = json.load(fh)
        with np.load(base + ".npz") as d:
            arrays = {k: d[k] for k in d.files}
        if "residual_jacobian" not in arrays:  # results written before it was recorded
            arrays["residual_jacobian"] = np.full(arrays["q"].shape + arrays["theta"].shape[1:],
                                                  np.nan)
        names = tuple(meta.pop("names"))
        bounds = {k: tuple(v) for k, v in meta.pop("bounds").items()}
        labels = tuple(meta.pop("labels"))
        meta.pop("status_words", None)
        return cls(names=names, bounds=bounds, labels=labels, meta=meta, **arrays)


# ---------------------------------------------------------------------------- solver


def _std_error(jr, dtheta_du):
    """Gauss–Newton standard errors of θ, ``sqrt(diag((J_θᵀ J_θ)⁻¹))`` with
    ``J_θ = J_u / (dθ/du)``, by SVD; ``inf`` for a variable with a component along a direction
    the data do not determine (singular value below 1e-10 of the largest)."""
    jt = jr / dtheta_du[None, :]
    if not np.all(np.isfinite(jt)):
        return np.full(dtheta_du.shape, np.nan)
    _, sv, vt = np.linalg.svd(jt, full_matrices=True)
    d = vt.shape[0]
    s_all = np.zeros(d)
    s_all[:sv.size] = sv
    null = s_all <= 1e-10 * max(s_all.max(), 1e-300)
    var = np.sum(np.where(null[:, None], 0.0, vt**2 / np.where(null, 1.0, s_all)[:, None] ** 2),
                 axis=0)
    touched = np.any(null[:, None] & (np.abs(vt) > 1e-6), axis=0)
    return np.where(touched, np.inf, np.sqrt(var))


@dataclasses.dataclass
class _LMLanes:
    """The state of every lane between iterations (host arrays, leading axis the lanes): the
    accepted designs ``u`` with their evaluation ``cur`` (whose ``state``/``solved`` are the
    next trial's guesses), residuals ``r`` and their Jacobian ``jr``, ``cost``, the damping
    ``lam`` and its growth factor ``nu``, the lanes still iterating (``active``) and why each
    stopped; the cost and damping histories; ``alive`` the starts that had a first cycle;
    ``started`` the ``time.perf_counter()`` of the first evaluation."""

    u: np.ndarray
    cur: dict
    r: np.ndarray
    jr: np.ndarray
    cost: np.ndarray
    lam: np.ndarray
    nu: np.ndarray
    active: np.ndarray
    stop: list
    hist_cost: list
    hist_lam: list
    alive: np.ndarray
    theta0: np.ndarray
    meta: dict
    started: float


class _LevenbergMarquardt:
    """The solver of :func:`identify` (the :class:`~._multistart.MultistartSolver` protocol):
    one batched evaluation of the quantities and their Jacobian per iteration, the d × d
    linear algebra on the host (module docstring)."""

    def __init__(self, problem, targets, *, gtol, xtol):
        self.problem, self.space = problem, problem.space
        self.y, self.sig, fitted = problem.target_vectors(targets)
        self.w = np.where(fitted, 1.0 / np.where(fitted, self.sig, 1.0), 0.0)
        self.gtol, self.xtol = gtol, xtol

    def residuals(self, ev):
        r = (ev["q"] - self.y[None]) * self.w[None]
        jr = ev["dq_du"] * self.w[None, :, None]
        return r, jr

    def init(self, theta0, u, damping, meta) -> _LMLanes:
        """The first evaluation of every start (from the model's default guesses), dead
        lanes cloned; the wall time (``meta``'s ``first_evaluation_s``, ``wall_s``) counts
        from here."""
        started = time.perf_counter()
        N = u.shape[0]
        guess, sguess = self.problem.default_guesses(u)
        ev = self.problem.evaluate(u, guess, sguess)
        t_first = time.perf_counter() - started
        alive = ev["status"] == Status.OK
        clone = clone_dead_lanes(alive, ev["status"])
        u = u[clone]
        ev = {k: v[clone] for k, v in ev.items()}
        r, jr = self.residuals(ev)
        cost = 0.5 * np.sum(r**2, axis=1)
        lam = np.full(N, float(damping))
        meta = dict(meta, first_evaluation_s=t_first,
                    dead_starts=[dict(zip(self.space.names, map(float, theta0[i])))
                                 for i in np.flatnonzero(~alive)])
        return _LMLanes(u=u, cur=dict(ev), r=r, jr=jr, cost=cost, lam=lam,
                        nu=np.full(N, 2.0), active=alive.copy(),
                        stop=["iterations used up" if ok else "no cycle at the start"
                              for ok in alive],
                        hist_cost=[cost.copy()], hist_lam=[lam.copy()], alive=alive,
                        theta0=theta0, meta=meta, started=started)

    def terminate(self, s: _LMLanes) -> bool:
        return not s.active.any()

    def _trial_steps(self, s: _LMLanes):
        """The damped Gauss–Newton steps of the active lanes, the gradient and JᵀJ."""
        g = np.einsum("nmd,nm->nd", s.jr, s.r)
        A = np.einsum("nmd,nme->nde", s.jr, s.jr)
        diag = np.maximum(np.diagonal(A, axis1=1, axis2=2), 1e-12 * np.maximum(
            1.0, np.max(np.diagonal(A, axis1=1, axis2=2), axis=1, keepdims=True)))
        delta = np.zeros_like(s.u)
        for i in np.flatnonzero(s.active):
            try:
                delta[i] = -np.linalg.solve(A[i] + s.lam[i] * np.diag(diag[i]), g[i])
            except np.linalg.LinAlgError:
                delta[i] = 0.0
        return delta, g, A

    def step(self, s: _LMLanes, k: int):
        active, lam, nu, u = s.active, s.lam, s.nu, s.u
        delta, g, A = self._trial_steps(s)
        pred = -(np.einsum("nd,nd->n", delta, g)
                 + 0.5 * np.einsum("nd,nde,ne->n", delta, A, delta))
        trial = np.where(active[:, None], u + delta, u)
        t_ev = self.problem.evaluate(trial, s.cur["state"], s.cur["solved"])
        t_r, t_jr = self.residuals(t_ev)
        t_cost = 0.5 * np.sum(t_r**2, axis=1)
        finite = (np.isfinite(t_cost) & np.all(np.isfinite(t_jr), axis=(1, 2)))
        ok = active & (t_ev["status"] == Status.OK) & finite
        rho = np.where(ok & (pred > 0), (s.cost - t_cost) / np.where(pred > 0, pred, 1.0),
                       -1.0)
        acc = ok & (rho > 0)
        # Nielsen's update: shrink λ after a good step, grow it (doubling ν) after a bad one
        lam = np.where(acc, lam * np.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3),
                       np.where(active, lam * nu, lam))
        nu = np.where(acc, 2.0, np.where(active, 2.0 * nu, nu))
        small = np.linalg.norm(delta, axis=1) <= self.xtol * (np.linalg.norm(u, axis=1)
                                                              + self.xtol)
        s = dataclasses.replace(s, u=where_lanes(acc, trial, u), lam=lam, nu=nu,
                                cur=where_lanes(acc, {q: t_ev[q] for q in s.cur}, s.cur),
                                r=where_lanes(acc, t_r, s.r), jr=where_lanes(acc, t_jr, s.jr),
                                cost=where_lanes(acc, t_cost, s.cost), stop=list(s.stop))
        gnew = np.max(np.abs(np.einsum("nmd,nm->nd", s.jr, s.r)), axis=1)
        for i in np.flatnonzero(active):
            if gnew[i] <= self.gtol:
                s.stop[i] = "gradient below gtol"
            elif acc[i] and small[i]:
                s.stop[i] = "step below xtol"
            elif lam[i] >= 1e12:
                s.stop[i] = "damping above 1e12 (no step lowers the cost with a clean cycle)"
        s.active = active & ~(gnew <= self.gtol) & ~(acc & small) & (lam < 1e12)
        s.hist_cost.append(s.cost.copy())
        s.hist_lam.append(lam.copy())
        return s, acc

    def save_after(self, k: int) -> bool:
        """After every iteration."""
        return True

    def postfix(self, s: _LMLanes, acc) -> dict:
        return dict(best=f"{np.min(np.where(s.alive, s.cost, np.inf)):.4g}",
                    accepted=f"{acc.sum()}/{(s.active | acc).sum()}")

    def result(self, s: _LMLanes) -> IdentificationResult:
        alive, cur, N = s.alive, s.cur, s.u.shape[0]
        status = np.where(alive, cur["status"], -1).astype(np.int32)
        theta = np.asarray(self.space.values(jnp.asarray(s.u)))
        r_now, jr_now = self.residuals(cur)
        se = np.stack([_std_error(jr_now[i], cur["dtheta_du"][i]) for i in range(N)])
        with np.errstate(divide="ignore", invalid="ignore"):
            jt = jr_now / cur["dtheta_du"][:, None, :]

        # only starts with a cycle carry results: a dead start's lane ran a copy of a live
        # one, whose numbers are not its own (NaN; its start is in theta0)
        def nan(a, axis=0):
            a = np.array(a, dtype=np.float64)
            np.moveaxis(a, axis, 0)[~alive] = np.nan
            return a

        return IdentificationResult(
            names=self.space.names, bounds=self.space.bounds, labels=self.problem.labels,
            target=self.y, tol=self.sig, theta0=s.theta0, theta=nan(theta), q=nan(cur["q"]),
            residual=nan(r_now), cost=nan(0.5 * np.sum(r_now**2, axis=1)), std_error=nan(se),
            residual_jacobian=nan(jt), status=status,
            state=nan(cur["state"]), solved=nan(cur["solved"]), jacobian=nan(cur["jacobian"]),
            dS_dsolved=nan(cur["dS_dsolved"]), cost_history=nan(s.hist_cost, 1),
            damping_history=nan(s.hist_lam, 1),
            meta=dict(s.meta, iterations_done=len(s.hist_cost) - 1,
                      wall_s=time.perf_counter() - s.started,
                      lanes_stopped=int((~s.active).sum()), stop_reason=list(s.stop)))


def identify(problem: IdentificationProblem, targets: dict, *, starts=8, seed: int = 0,
             iterations: int = 30, damping: float = 1e-3, gtol: float = 1e-8,
             xtol: float = 1e-10, progress: bool | None = None,
             history: str | None = None, max_seconds: float | None = None
             ) -> IdentificationResult:
    """Fit ``targets`` (``{quantity name: Target}``) over ``problem.space`` by
    Levenberg–Marquardt from many starts at once (module docstring).

    **Arguments:**

    - ``starts``: a number (Latin hypercube of the box, from ``seed``) or an array (N, d) of
      initial designs (physical values, strictly inside the box).  Starts without a cycle from
      the model's default guess are carried as copies of a live one and reported with status
      −1 (so the batch keeps its compiled shape).
    - ``iterations``: LM iterations (each one batched evaluation of the quantities and their
      Jacobian at the trial designs); ``damping``: the initial λ (relative to diag JᵀJ).
    - ``gtol``: a lane stops when ``‖Jᵀr‖∞ ≤ gtol``; ``xtol``: or when its accepted step is
      below ``xtol (‖u‖ + xtol)``; or when λ exceeds 1e12.
    - ``history``: a path; the result is saved there after every iteration.
    - ``max_seconds``: stop (and return what was computed) after this wall time (≥ 0).

    **Returns** :class:`IdentificationResult`.  Ctrl-C stops after the current iteration and
    returns what was computed.  The loop is :func:`jaxgait.design._multistart.run`'s (shared
    with :func:`optimise`).
    """
    if not isinstance(problem, IdentificationProblem):
        raise ValueError(f"problem must be an IdentificationProblem, got "
                         f"{type(problem).__name__}")
    if not (isinstance(iterations, int) and iterations >= 0):
        raise ValueError(f"iterations must be a non-negative integer, got {iterations!r}")
    if history is not None:  # written after the work: refused before it
        _validate.npz_json(history, "history")
    if not (damping > 0):
        raise ValueError(f"damping must be > 0, got {damping}")
    options = MultistartOptions(steps=iterations, history=history,
                                progress=True if progress is None else progress,
                                desc="LM iterations", unit="it", max_seconds=max_seconds)
    solver = _LevenbergMarquardt(problem, targets, gtol=gtol, xtol=xtol)
    theta0, u = initial_designs(problem.space, starts, seed)
    meta = dict(algorithm="Levenberg-Marquardt (Marquardt scaling, Nielsen damping update), "
                          "exact forward-mode Jacobian through the cycle",
                model=type(problem.model).__name__, seed=int(seed), starts=int(u.shape[0]),
                iterations=int(iterations))
    state = solver.init(theta0, u, damping, meta)
    return run(solver, state, options, started=state.started, bar=progress_bar).result
