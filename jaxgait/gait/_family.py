"""Families of steady cycles and their root loci, through the generic :mod:`continuation`.

The gait side hands continuation the cycle equations as ``F(u, p) = S(x; p) − x`` with one
name as the continuation parameter ``p`` (:class:`FamilyProblem`):

- a model parameter (``K_hip``, a touchdown angle …): ``u = z = (x[free], p_solved)`` at a
  fixed pinned coordinate;
- the pinned coordinate (``model.pinned_name``, e.g. θ_CT — the speed control of McGeer 1989
  figures 3, 5, 8): ``u = z`` and ``x_pinned = p``;
- the solved parameter (``model.solved``, e.g. the slope γ): the pinned coordinate is freed,
  ``u = x``.

At every point the extras reuse the corrector's Jacobian ``∂F/∂(u, p)`` for ∇S (one more
stride, forward-mode in the pinned direction, when that column is not in it) and record the
eigen-analysis (:func:`~jaxgait.gait.modes`); the bifurcation test functions are those of
:func:`continuation.fixed_point_tests` (flip, Neimark–Sacker, branch point, stability boundary)
on the multipliers with the model's neutral modes set to 0.  Mode labels are assigned at the
first point and then *tracked* by eigenvector overlap (:func:`track_modes`), so each
eigenvalue is a continuous curve.  A branch ends at the parameter bound, after ``max_steps``,
or at the first point whose stride is not a clean cycle (its status in words), or where the
model says so (:meth:`~jaxgait.gait.FamilyOutputs.family_stop`).
"""
from __future__ import annotations

import dataclasses
import json
import os
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import continuation

from .._compile import compiler_options
from .._exported import StoredJit, callable_key, model_key
from .._status import Status, is_converged, status_word
from ._capabilities import FamilyOutputs
from ._model import GaitModel, defines, hooks
from ._problem import pack, unpack
from ._stability import modes


@dataclasses.dataclass(frozen=True)
class FamilyProblem:
    """Hashable residual ``F(u, p, params, pinned_value) = S(x; p) − x`` with ``param`` as the
    continuation parameter; ``adjust(params, base_params) -> params`` (hashable, optional)
    changes the parameters along the branch (e.g. K_hip for a constant scissor frequency)."""

    model: GaitModel
    param: str
    adjust: Callable | None = None

    def compiler_options(self, batched: bool):
        """The corrector's compiler options (the continuation layer asks): one branch's
        corrector is a small program (compile time is what it costs), a batch of branches a
        batch."""
        return compiler_options(None if batched else 1)

    def jit_program(self, fn, name: str, problem, batched: bool):
        """How the continuation layer compiles the programs around this residual (its
        ``jit_program`` hook): with :func:`compiler_options`, through the store of lowered
        programs (:mod:`jaxgait._exported`), so that a warm process does not trace a family's
        corrector again.  The key names what the program traces: the continuation layer's
        program (``name``, ``batched``, Newton's iteration limit), this problem (the model,
        ``param``, ``adjust``), the extras and the test functions; one of them that cannot
        be named (a lambda, a user's function) keeps the program from being stored."""
        extras = problem.extras_fn
        if isinstance(extras, FamilyExtras) and extras.problem is self:
            extras_part = "FamilyExtras(self)"
        else:
            extras_part = callable_key(extras)
        parts = ("continuation", name, bool(batched), int(problem.max_newton),
                 model_key(self.model), self.param, callable_key(self.adjust), extras_part,
                 tuple((test_name, callable_key(test.fn)) for test_name, test in problem.tests))
        return StoredJit(fn, self.compiler_options(batched), parts)

    @property
    def kind(self) -> str:
        if self.param == self.model.pinned_name and self.model.pinned is not None:
            return "pinned"
        if self.param == self.model.solved:
            return "solved"
        return "param"

    def unpack(self, u, p, params, pinned_value):
        m = self.model
        if self.kind == "solved":
            x, prm = u, m.set_param(params, m.solved, p)
        elif self.kind == "pinned":
            x, prm = unpack(m, u, p, params)
        else:
            x, prm = unpack(m, u, pinned_value, m.set_param(params, self.param, p))
        if self.adjust is not None:
            prm = self.adjust(prm, params)
        return x, prm

    def u_of(self, x, solved):
        """The continuation unknowns of a cycle ``(x, solved)``."""
        m = self.model
        if self.kind == "solved":
            return jnp.asarray(x, jnp.float64)
        return pack(m, x, solved)

    def output_shape(self, u, p, params, pinned_value):
        """The shape of ``F``'s value, ``(state_size,)``, without tracing the stride (the
        continuation layer's ``output_shape`` hook: its check of ``F``'s shape)."""
        return jax.ShapeDtypeStruct((self.model.state_size,), jnp.float64)

    def __call__(self, u, p, params, pinned_value):
        x, prm = self.unpack(u, p, params, pinned_value)
        xn, _, _ = self.model.stride(x, prm)
        return xn - x


@dataclasses.dataclass(frozen=True)
class FamilyExtras:
    """Per-point outputs of a family; reuses the corrector's Jacobian ``jf = ∂F/∂(u, p)``."""

    problem: FamilyProblem

    def __call__(self, u, p, *args):  # pragma: no cover - the corrector uses from_jacobian
        jf = jax.jacfwd(lambda v: self.problem(v[:-1], v[-1], *args))(
            jnp.concatenate([u, jnp.reshape(p, (1,))]))
        return self.from_jacobian(u, p, jf, *args)

    def from_jacobian(self, u, p, jf, *args):
        prob = self.problem
        m = prob.model
        x, prm = prob.unpack(u, p, *args)
        n = m.state_size
        eye = jnp.eye(n)
        n_free = len(m.free)
        free = jnp.asarray(m.free, int)
        if prob.kind == "solved":
            _, out, st = m.stride(x, prm)
            jac, dsds = jf[:, :n] + eye, jf[:, n]
        else:
            dsds = jf[:, n_free] if m.solved is not None else jnp.zeros(n)
            cols = jf[:, :n_free] + eye[:, free]
            if m.pinned is None:
                _, out, st = m.stride(x, prm)
                jac = cols
            else:
                k = m.pinned
                if prob.kind == "pinned":
                    _, out, st = m.stride(x, prm)
                    col = jf[:, n] + eye[:, k]
                else:
                    def f(v):
                        xn, o, s = m.stride(x.at[k].set(v), prm)
                        return xn, (o, s)

                    _, col, (out, st) = jax.jvp(f, (x[k],), (jnp.ones(()),), has_aux=True)
                jac = jnp.concatenate([cols[:, :k], col[:, None], cols[:, k:]], axis=1)
        md = modes(m, jac, dsds)
        extras = {
            "eigenvalues": md.eigenvalues, "eigenvectors": md.eigenvectors, "labels": md.labels,
            "neutral": md.neutral, "multipliers": md.multipliers, "state": x,
            "solved": m.get_param(prm, m.solved) if m.solved is not None else jnp.nan,
            "status": st,
        }
        extras.update(hooks(m).family_outputs(out, prm))
        return extras


class GaitFamily(eqx.Module):
    """A traced family of steady cycles.

    - ``param``: the parameter's name; ``p`` (N,) its values;
    - ``states`` (N, n) cycle states, ``solved`` (N,) the solved parameter (also ``gamma``),
      ``outputs``: dict of (N,) arrays (the model's :meth:`~FamilyOutputs.family_outputs`);
    - ``eigenvalues`` (N, n) complex, each column one continuous curve, ``labels`` (N, n)
      mode labels of each curve, ``neutral`` (N, n);
    - ``mode_names``: the model's label names; ``stop_reason`` (continuation's), ``end`` (why
      the family ends, in words);
    - ``branch``: the :class:`continuation.Branch` (special points: stability boundary, flip,
      Neimark–Sacker, branch point, fold).

    Only converged cycles carry results (as :class:`~jaxgait.gait.CycleSolution`): a point
    whose stride failed has NaN states, solved value, eigenvalues and outputs.
    """

    param: str = eqx.field(static=True)
    p: np.ndarray
    states: np.ndarray
    solved: np.ndarray
    outputs: dict
    eigenvalues: np.ndarray
    labels: np.ndarray
    neutral: np.ndarray
    mode_names: tuple = eqx.field(static=True)
    stop_reason: str = eqx.field(static=True)
    end: str = eqx.field(static=True)
    branch: object = eqx.field(static=True)

    @property
    def gamma(self):
        return self.solved

    @property
    def max_magnitude(self):
        """Largest |z| of the modes that count, per point."""
        return np.where(self.neutral, 0.0, np.abs(self.eigenvalues)).max(axis=1)

    def save(self, directory: str) -> str:
        """Write ``branch.npz`` (the continuation branch) and ``family.npz`` + ``family.json``
        (tracked eigenvalues, outputs, metadata) into ``directory``; returns it.
        :meth:`load` reads it back exactly."""
        os.makedirs(directory, exist_ok=True)
        self.branch.save(os.path.join(directory, "branch.npz"))
        np.savez(os.path.join(directory, "family.npz"), p=self.p, states=self.states,
                 solved=self.solved, eigenvalues=self.eigenvalues, labels=self.labels,
                 neutral=self.neutral, **{f"out_{k}": v for k, v in self.outputs.items()})
        meta = {"param": self.param, "stop_reason": self.stop_reason, "end": self.end,
                "points": int(len(self.p)), "mode_names": list(self.mode_names),
                "special_points": [{"kind": sp.kind, "p": float(sp.p)}
                                   for sp in self.branch.special_points]}
        with open(os.path.join(directory, "family.json"), "w") as fh:
            json.dump(meta, fh, indent=2)
        return directory

    @classmethod
    def load(cls, directory: str) -> "GaitFamily":
        """Read a family written by :meth:`save`."""
        with open(os.path.join(directory, "family.json")) as fh:
            meta = json.load(fh)
        with np.load(os.path.join(directory, "family.npz"), allow_pickle=False) as d:
            arrays = {k: d[k] for k in d.files}
        branch = continuation.Branch.load(os.path.join(directory, "branch.npz"))
        outputs = {k[4:]: v for k, v in arrays.items() if k.startswith("out_")}
        return cls(param=meta["param"], p=arrays["p"], states=arrays["states"],
                   solved=arrays["solved"], outputs=outputs, eigenvalues=arrays["eigenvalues"],
                   labels=arrays["labels"], neutral=arrays["neutral"],
                   mode_names=tuple(meta["mode_names"]), stop_reason=meta["stop_reason"],
                   end=meta["end"], branch=branch)


def track_modes(eigenvalues, eigenvectors, labels0):
    """Order eigenvalues so that each column is one continuous curve.

    At each point the new eigenvectors are matched to the previous ones by maximising the
    total overlap ``|v_prevᴴ v_new|`` (Hungarian assignment, SciPy's
    ``linear_sum_assignment``; a small eigenvalue-distance term breaks ties between the nearly
    parallel eigenvectors of a colliding pair).
    **Returns:** ``(eigenvalues (N, n), labels (N, n), permutations (N, n))``; labels follow
    the curves.
    """
    from scipy.optimize import linear_sum_assignment

    z = np.asarray(eigenvalues)
    v = np.asarray(eigenvectors)
    n_pts, n = z.shape
    out_z = np.empty_like(z)
    out_v = np.empty_like(v)
    perms = np.empty((n_pts, n), dtype=int)
    out_z[0], out_v[0], perms[0] = z[0], v[0], np.arange(n)
    for k in range(1, n_pts):
        ov = np.abs(np.conj(out_v[k - 1]).T @ v[k])  # (prev, new)
        dz = np.abs(out_z[k - 1][:, None] - z[k][None, :])
        rows, cols = linear_sum_assignment(-ov + 0.1 * dz)
        perm = np.empty(n, dtype=int)
        perm[rows] = cols
        out_z[k] = z[k][perm]
        out_v[k] = v[k][:, perm]
        perms[k] = perm
    labels = np.broadcast_to(np.asarray(labels0), (n_pts, n)).copy()
    return out_z, labels, perms


def family_problem(model: GaitModel, param: str, params, pinned_value=None, *, adjust=None):
    """The cycle equations of ``model`` as a generic continuation problem in ``param``.

    **Returns:** ``(F, args)`` with ``F(u, p, *args) = S(x; p) − x`` for
    ``continuation.trace(F, u0, p0, args=args, ...)`` or ``continuation.trace_batch``.
    """
    _check_param(model, param)
    params = model.validate(params)
    pv = jnp.asarray(model.default_pinned if pinned_value is None else pinned_value,
                     jnp.float64) if model.pinned is not None else jnp.zeros(())
    return FamilyProblem(model, param, adjust), (params, pv)


def _check_param(model, param):
    names = tuple(model.param_names) + tuple(n for n in (model.pinned_name, model.solved)
                                             if n is not None)
    if param not in names:
        raise ValueError(f"param must be one of {', '.join(names)}; got {param!r}")
    if param == model.solved and model.pinned is None:
        raise ValueError(f"{param} is solved for; a model without a pinned coordinate cannot "
                         "continue in it")


def trace_family(model: GaitModel, param: str, p_from: float, p_to: float, params, *,
                 pinned_value=None, start=None, adjust=None, max_steps: int = 200,
                 ds: float | None = None, ds_max: float | None = None, progress: bool = False,
                 callback=None, newton_tol: float = 1e-10) -> GaitFamily:
    """Continue a steady cycle of ``model`` in ``param`` from ``p_from`` towards ``p_to``.

    **Arguments:** ``param`` (a model parameter, the pinned coordinate's name or the solved
    parameter's), the range, base ``params``, ``pinned_value`` (held unless it is the
    parameter), ``start`` (a converged :class:`~jaxgait.gait.CycleSolution` at ``p_from``;
    found by :func:`~jaxgait.gait.find_cycle` if omitted), ``adjust`` (see
    :class:`FamilyProblem`), ``max_steps``, ``ds`` (initial arclength step; default
    |p_to − p_from|/40), ``ds_max`` (default max(|p_to − p_from|/10, ds)), ``progress`` bar,
    ``callback(branch_so_far)``, ``newton_tol``.  Ctrl-C returns the family traced so far.

    **Returns:** :class:`GaitFamily`.  Raises ``ValueError`` for bad input and if no cycle is
    found at the start.
    """
    from ._api import find_cycle

    _check_param(model, param)
    if not (np.isfinite(p_from) and np.isfinite(p_to)) or p_from == p_to:
        raise ValueError(f"need finite p_from != p_to; got {p_from}, {p_to}")
    params = model.validate(params)
    problem = FamilyProblem(model, param, adjust)
    kind = problem.kind
    if model.pinned is not None:
        pv = model.default_pinned if pinned_value is None else float(pinned_value)
        if kind == "pinned":
            pv = float(p_from)
    else:
        pv = None
    base = params
    if kind != "pinned":
        base = model.validate(model.set_param(params, param, float(p_from)))
    start_params = base if adjust is None else adjust(base, params)
    if start is None:
        start = find_cycle(model, start_params, pv, progress=False)
    if int(start.status) != Status.OK:
        raise ValueError(f"no steady cycle at {param} = {p_from:g} to start from: "
                         f"{status_word(start.status)}")
    u0 = problem.u_of(start.state, start.solved)
    extras = FamilyExtras(problem)
    end_info = {"end": None}

    def status_fn(u, p, ex):
        code = int(np.asarray(ex["status"]))
        if code != Status.OK:
            end_info["end"] = f"{status_word(code)} at {param} = {float(p):.6g}"
            return False
        why = hooks(model).family_stop({k: np.asarray(v) for k, v in ex.items()})
        if why:
            end_info["end"] = f"{why} at {param} = {float(p):.6g}"
            return False
        return True

    regime_fn = None
    if defines(model, "regime") and type(model).regime is not FamilyOutputs.regime:
        def regime_fn(u, p, ex):
            return model.regime({k: np.asarray(v) for k, v in ex.items()})

    span = abs(p_to - p_from)
    ds = span / 40 if ds is None else ds
    lo, hi = min(p_from, p_to), max(p_from, p_to)
    options = continuation.ContinuationOptions(
        ds=ds, max_steps=max_steps, ds_min=ds * 1e-4,
        ds_max=max(span / 10, ds) if ds_max is None else ds_max, newton_tol=newton_tol,
        max_newton=10, progress=bool(progress))
    br = continuation.trace(
        problem, jnp.asarray(u0), float(p_from), p_min=lo, p_max=hi,
        direction=1 if p_to > p_from else -1, options=options, extras_fn=extras,
        test_functions=continuation.fixed_point_tests(stability_boundary=True),
        status_fn=status_fn, callback=callback, regime_fn=regime_fn,
        args=(params, jnp.asarray(0.0 if pv is None else pv, jnp.float64)))
    return family_from_branch(model, param, br, end_info["end"])


_REASONS = {"p_max": "reached the end of the range", "p_min": "reached the end of the range",
            "max_steps": "stopped after max_steps", "interrupted": "interrupted",
            "corrector_failed": "the corrector failed (the family may fold back or end)",
            "initial_correction_failed": "the start could not be corrected onto a cycle"}


def family_from_branch(model: GaitModel, param: str, br, end: str | None = None) -> GaitFamily:
    """A :class:`GaitFamily` from a traced branch whose extras are :class:`FamilyExtras`'s
    (e.g. one branch of :func:`continuation.trace_batch`): tracked modes and outputs.

    A branch with no corrected point (``trace_batch``'s ``stop_reason =
    "initial_correction_failed"``, or ``"interrupted"`` before its start was corrected: one
    uncorrected guess, no extras) gives an *empty* family: no points (``p``, ``states``,
    ``eigenvalues`` … of length 0, ``outputs`` an empty dict), its ``stop_reason`` the
    branch's and ``end`` saying why (with the branch's message)."""
    if br.extras is None:
        return _empty_family(model, param, br, end)
    ex = br.extras
    z, lab, _ = track_modes(ex["eigenvalues"], ex["eigenvectors"],
                                np.asarray(ex["labels"])[0])
    # labels (and so neutrality) are assigned at the first point and follow the curves
    neutral = np.broadcast_to(np.asarray(ex["neutral"])[0], lab.shape).copy()
    skip = {"eigenvalues", "eigenvectors", "labels", "neutral", "multipliers", "state",
            "solved", "status"}
    outputs = {k: np.asarray(v) for k, v in ex.items() if k not in skip}
    states, solved = np.asarray(ex["state"]), np.asarray(ex["solved"])
    # only converged points carry results (CycleSolution's rule): a point whose stride failed
    # (kind fatal: only ever a batch branch's start that its status_fn rejected, as trace
    # stores no rejected point) is NaN; a flagged stride keeps its numbers
    failed = ~np.asarray(is_converged(np.asarray(ex["status"]))).reshape(-1)
    if failed.any():
        def nan(a):
            return np.where(failed.reshape((-1,) + (1,) * (a.ndim - 1)), np.nan, a)

        states, solved, z = nan(states), nan(solved), nan(z)
        outputs = {k: nan(v) if v.dtype.kind in "fc" else v for k, v in outputs.items()}
    return GaitFamily(param=param, p=np.asarray(br.p), states=states,
                      solved=solved, outputs=outputs, eigenvalues=z,
                      labels=lab, neutral=neutral, mode_names=tuple(model.mode_names),
                      stop_reason=br.stop_reason,
                      end=end or _REASONS.get(br.stop_reason, br.stop_reason), branch=br)


def _empty_family(model: GaitModel, param: str, br, end: str | None) -> GaitFamily:
    """The family of a branch with no corrected point: no points, and why."""
    n = model.state_size
    why = end or _REASONS.get(br.stop_reason, br.stop_reason)
    if br.message:
        why = f"{why}: {br.message}"
    return GaitFamily(param=param, p=np.zeros(0), states=np.zeros((0, n)), solved=np.zeros(0),
                      outputs={}, eigenvalues=np.zeros((0, n), np.complex128),
                      labels=np.zeros((0, n), np.int32), neutral=np.zeros((0, n), bool),
                      mode_names=tuple(model.mode_names), stop_reason=br.stop_reason,
                      end=why, branch=br)
