"""Families of steady running cycles and their root loci (figures 3–14, 18–23 of McGeer 1989).

The generic :mod:`continuation` package traces ``F(u, p) = 0``; this module hands it the
steady-cycle equations of eq 5 with one model parameter as ``p``:

- ``param = "theta_ct"`` (the speed control of figures 3, 5, 8): ``u = (θ_F, Ω_C, Ω_F, l̇_C, γ)``
  and θ_CT = p;
- ``param = "gamma"`` (slope): θ_CT is freed instead, ``u = (θ_C, θ_F, Ω_C, Ω_F, l̇_C)``;
- any other parameter (``K_hip``, ``K_leg``, ``d_leg``, ``d_hip``, ``R``, ``r_gyr``, ``c``,
  ``m_T``, ``w``, ``l_theta``, ``T_T``, ``mu``, ``m_f``): ``u = (θ_F, Ω_C, Ω_F, l̇_C, γ)`` at fixed
  θ_CT.  With ``constant_scissor=True`` (for ``r_gyr``, ``c``, ``m_T``, ``w``) ``K_hip`` is
  adjusted along the branch so that ω_sc (eq 64) keeps its starting value (§12.2–12.4).

Along the branch the eigenvalues of ∇S are recorded; their mode labels (speed / swing /
totter) are assigned at the first point by :func:`modes` and then *tracked* from point to point
by eigenvector overlap (an assignment problem), not by sorting, so each eigenvalue is a
continuous curve — including where a complex pair collides on the real axis and splits.
The branch ends at the parameter bound, after ``max_steps``, or where the cycle stops being
physical: the status of the first rejected point (e.g. swing foot touching down before lift-off,
figure 4's failure; negative impulse; no take-off) is reported in words, as is a vanishing
flight phase.
"""
from __future__ import annotations

import dataclasses
import json
import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import continuation

from .._status import Status, status_word
from ._api import find_cycle
from ._cycle import NewtonOptions
from ._dynamics import scissor_frequency
from ._params import PARAM_NAMES, RunningParams, default_params, validate
from ._stability import MODE_NAMES, modes
from ._stride import FRICTION_OPTIONS, StrideOptions, options_for, stride

CONTINUABLE = ("theta_ct",) + tuple(PARAM_NAMES)
SCISSOR_PARAMS = ("r_gyr", "c", "m_T", "w")
#: flight times below this end a branch ("the flight phase vanishes", figure 4)
MIN_FLIGHT_TIME = 1e-3


def _k_hip_for(omega_sc, p: RunningParams):
    """K_hip giving scissor frequency ``omega_sc`` (eq 64 solved for K_hip)."""
    return 0.5 * omega_sc**2 * p.m_leg * (p.r_gyr**2 + (1.0 - p.c) ** 2 + p.w**2)


def constant_scissor_k_hip(params: RunningParams, **changes):
    """K_hip that keeps ω_sc (eq 64) of ``params`` fixed after changing ``r_gyr``, ``c``,
    ``m_T`` or ``w`` (§12.2–12.4).  Works on batches."""
    bad = set(changes) - set(SCISSOR_PARAMS)
    if bad:
        raise ValueError(f"constant_scissor_k_hip changes only {SCISSOR_PARAMS}; got {sorted(bad)}")
    w_sc = scissor_frequency(params)
    return _k_hip_for(w_sc, params.replace(**changes))


@dataclasses.dataclass(frozen=True)
class _CycleProblem:
    """Hashable residual of eq 5 with ``param`` as the continuation parameter."""

    param: str
    constant_scissor: bool
    options: StrideOptions

    @property
    def n(self) -> int:
        return self.options.state_size

    def unpack(self, u, p, params, theta_ct, omega_sc):
        n = self.n
        if self.param == "gamma":
            return u, params.replace(gamma=p)
        th = p if self.param == "theta_ct" else theta_ct
        x = jnp.concatenate([jnp.reshape(th, (1,)), u[: n - 1]])
        prm = params.replace(gamma=u[n - 1])
        if self.param not in ("theta_ct",):
            prm = prm.replace(**{self.param: p})
        if self.constant_scissor:
            prm = prm.replace(K_hip=_k_hip_for(omega_sc, prm))
        return x, prm

    def __call__(self, u, p, params, theta_ct, omega_sc):
        x, prm = self.unpack(u, p, params, theta_ct, omega_sc)
        return stride(x, prm, self.options).state - x


@dataclasses.dataclass(frozen=True)
class _CycleExtras:
    """Per-point outputs; reuses the corrector's Jacobian ``jf = ∂F/∂(u, p)``."""

    problem: _CycleProblem

    def __call__(self, u, p, *args):  # pragma: no cover - the corrector uses from_jacobian
        jf = jax.jacfwd(lambda v: self.problem(v[:-1], v[-1], *args))(
            jnp.concatenate([u, jnp.reshape(p, (1,))]))
        return self.from_jacobian(u, p, jf, *args)

    def from_jacobian(self, u, p, jf, *args):
        prob = self.problem
        x, prm = prob.unpack(u, p, *args)
        n = prob.n
        eye = jnp.eye(n)
        if prob.param == "gamma":
            res = stride(x, prm, prob.options)
            jac = jf[:, :n] + eye
            dsdg = jf[:, n]
        else:
            dsdg = jf[:, n - 1]
            if prob.param == "theta_ct":
                res = stride(x, prm, prob.options)
                col0 = jf[:, n] + eye[:, 0]
            else:
                def f(th):
                    r = stride(x.at[0].set(th), prm, prob.options)
                    return r.state, r

                _, col0, res = jax.jvp(f, (x[0],), (jnp.ones(()),), has_aux=True)
            jac = jnp.concatenate([col0[:, None], jf[:, : n - 1] + eye[:, 1:n]], axis=1)
        m = modes(jac, dsdg)
        # non-speed multipliers, for the stability test functions
        z = m.eigenvalues
        nonspeed = m.labels != 0
        return {
            "eigenvalues": z, "eigenvectors": m.eigenvectors, "labels": m.labels,
            "state": x, "gamma": prm.gamma, "K_hip": prm.K_hip,
            "speed": res.speed, "tau0": res.tau0, "tau_c": res.tau_c, "tau_b": res.tau_b,
            "s": res.s, "impulse": res.impulse, "status": res.status,
            "friction_work": res.energy["friction"],
            "unit_circle": jnp.max(jnp.where(nonspeed, jnp.abs(z), 0.0)) - 1.0,
            "flip_test": jnp.real(jnp.prod(jnp.where(nonspeed, z + 1.0, 1.0))),
            "ns_test": jnp.real(_bialternate(z, nonspeed)),
        }


def _bialternate(z, mask):
    n = z.shape[0]
    out = jnp.ones((), dtype=z.dtype)
    for i in range(n):
        for j in range(i + 1, n):
            use = mask[i] & mask[j]
            out = out * jnp.where(use, z[i] * z[j] - 1.0, 1.0)
    return out


def _test_unit_circle(u, p, extras, *args):
    return extras["unit_circle"]


def _test_flip(u, p, extras, *args):
    return extras["flip_test"]


def _test_ns(u, p, extras, *args):
    return extras["ns_test"]


def _is_ns(u, p, extras):
    z = np.asarray(extras["eigenvalues"])
    lab = np.asarray(extras["labels"])
    zz = z[lab != 0]
    return bool(np.any((np.abs(zz.imag) > 1e-8) & (np.abs(np.abs(zz) - 1.0) < 1e-4)))


_TESTS = {
    "stability_boundary": continuation.TestFunction(_test_unit_circle),
    "flip": continuation.TestFunction(_test_flip),
    "neimark_sacker": continuation.TestFunction(_test_ns, validate=_is_ns),
}


class GaitFamily(eqx.Module):
    """A traced family of steady cycles.

    - ``param``: the parameter's name; ``p`` (N,) its values;
    - ``states`` (N, 5) take-off states ((N, 6) with friction), ``gamma`` (N,), and ``outputs`` dict with ``speed``,
      ``tau0``, ``tau_c``, ``tau_b``, ``s``, ``impulse``, ``K_hip`` (N,) each;
    - ``eigenvalues`` (N, 5) complex, each column one continuous curve, ``labels`` (N, 5) mode
      codes (0 speed, 1 swing, 2 totter) of each curve;
    - ``stop_reason`` (continuation's), ``end`` (why the family ends, in words);
    - ``branch``: the :class:`continuation.Branch` (special points: stability boundary,
      flip, Neimark–Sacker, fold).
    """

    param: str = eqx.field(static=True)
    p: np.ndarray
    states: np.ndarray
    gamma: np.ndarray
    outputs: dict
    eigenvalues: np.ndarray
    labels: np.ndarray
    stop_reason: str = eqx.field(static=True)
    end: str = eqx.field(static=True)
    branch: object = eqx.field(static=True)

    def save(self, directory: str) -> str:
        """Write ``branch.npz`` (the continuation branch) and ``family.npz`` + ``family.json``
        (tracked eigenvalues, outputs, metadata) into ``directory``; returns it."""
        os.makedirs(directory, exist_ok=True)
        self.branch.save(os.path.join(directory, "branch.npz"))
        np.savez(os.path.join(directory, "family.npz"), p=self.p, states=self.states,
                 gamma=self.gamma, eigenvalues=self.eigenvalues, labels=self.labels,
                 **{f"out_{k}": v for k, v in self.outputs.items()})
        meta = {"param": self.param, "stop_reason": self.stop_reason, "end": self.end,
                "points": int(len(self.p)),
                "special_points": [{"kind": sp.kind, "p": float(sp.p)}
                                   for sp in self.branch.special_points]}
        with open(os.path.join(directory, "family.json"), "w") as fh:
            json.dump(meta, fh, indent=2)
        return directory


def track_modes(eigenvalues, eigenvectors, labels0):
    """Order eigenvalues so that each column is one continuous curve.

    At each point the new eigenvectors are matched to the previous ones by maximising the
    total overlap ``|v_prevᴴ v_new|`` (Hungarian assignment; a small eigenvalue-distance
    term breaks ties between the nearly parallel eigenvectors of a colliding pair).
    **Returns:** ``(eigenvalues (N, n), labels (N, n))`` re-ordered; labels follow the curves.
    """
    from scipy.optimize import linear_sum_assignment

    z = np.asarray(eigenvalues)
    v = np.asarray(eigenvectors)
    n_pts, n = z.shape
    out_z = np.empty_like(z)
    out_v = np.empty_like(v)
    out_z[0], out_v[0] = z[0], v[0]
    for k in range(1, n_pts):
        ov = np.abs(np.conj(out_v[k - 1]).T @ v[k])  # (prev, new)
        dz = np.abs(out_z[k - 1][:, None] - z[k][None, :])
        cost = -ov + 0.1 * dz
        rows, cols = linear_sum_assignment(cost)
        perm = np.empty(n, dtype=int)
        perm[rows] = cols
        out_z[k] = z[k][perm]
        vk = v[k][:, perm]
        # keep a continuous phase convention for the next overlap
        out_v[k] = vk
    labels = np.broadcast_to(np.asarray(labels0), (n_pts, n)).copy()
    return out_z, labels


def family_problem(param: str, params: RunningParams | None = None, *, theta_ct: float = 0.45,
                   constant_scissor: bool = False, stride_options: StrideOptions | None = None):
    """The steady-cycle equations as a generic continuation problem.

    **Returns:** ``(F, args)`` with ``F(u, p, *args) = S(x; p) − x`` for
    ``continuation.trace(F, u0, p0, args=args, ...)`` or ``continuation.trace_batch`` (many
    branches at once).  ``u`` is ``(θ_F, Ω_C, Ω_F, l̇_C, [v_foot,] γ)`` (θ_CT pinned) or, for
    ``param="gamma"``, the take-off state.  Use :func:`trace_family` for the full analysis.
    """
    if param not in CONTINUABLE:
        raise ValueError(f"param must be one of {', '.join(CONTINUABLE)}; got {param!r}")
    params = default_params() if params is None else validate(params)
    if stride_options is None:
        stride_options = FRICTION_OPTIONS if param == "mu" else options_for(params)
    problem = _CycleProblem(param, constant_scissor, stride_options)
    return problem, (params, jnp.asarray(theta_ct, jnp.float64), scissor_frequency(params))


def trace_family(param: str, p_from: float, p_to: float, params: RunningParams | None = None,
                 *, theta_ct: float = 0.45, start=None, constant_scissor: bool = False,
                 max_steps: int = 200, ds: float | None = None, ds_max: float | None = None,
                 stride_options: StrideOptions | None = None, progress: bool = False,
                 callback=None) -> GaitFamily:
    """Continue a steady running cycle in ``param`` from ``p_from`` towards ``p_to``.

    **Arguments:** ``param`` (one of :data:`CONTINUABLE`), the range, base ``params``
    (default biped), ``theta_ct`` (fixed unless it is the parameter), ``start`` (a converged
    :class:`CycleSolution` at ``p_from``; found by :func:`find_cycle` if omitted),
    ``constant_scissor`` (adjust K_hip to keep ω_sc, for r_gyr/c/m_T/w), ``max_steps``,
    ``ds`` (initial arclength step; default |p_to − p_from|/40), ``ds_max`` (largest step;
    default max(|p_to − p_from|/10, ds)), ``progress`` bar, and
    ``callback(branch_so_far)``.  Ctrl-C returns the family traced so far.

    **Returns:** :class:`GaitFamily`.  Raises ``ValueError`` for bad input and if no cycle is
    found at the start.
    """
    if param not in CONTINUABLE:
        raise ValueError(f"param must be one of {', '.join(CONTINUABLE)}; got {param!r}")
    if constant_scissor and param not in SCISSOR_PARAMS:
        raise ValueError(f"constant_scissor applies to {SCISSOR_PARAMS}, not {param!r}")
    if not (np.isfinite(p_from) and np.isfinite(p_to)) or p_from == p_to:
        raise ValueError(f"need finite p_from != p_to; got {p_from}, {p_to}")
    params = default_params() if params is None else validate(params)
    if param not in ("theta_ct",):
        params = validate(params.replace(**{param: p_from}))
    if stride_options is None:
        stride_options = FRICTION_OPTIONS if param == "mu" else options_for(params)
    th0 = p_from if param == "theta_ct" else theta_ct
    omega_sc = scissor_frequency(params)
    if start is None:
        start = find_cycle(params, theta_ct=th0, progress=False, stride_options=stride_options)
    if int(start.status) != Status.OK:
        raise ValueError(f"no steady cycle at {param} = {p_from:g} to start from: "
                         f"{status_word(start.status)}")
    x0 = np.asarray(start.state)
    u0 = x0 if param == "gamma" else np.concatenate([x0[1:], [float(start.gamma)]])
    problem = _CycleProblem(param, constant_scissor, stride_options)
    extras = _CycleExtras(problem)
    end_info = {"end": None}

    def status_fn(u, p, ex):
        code = int(np.asarray(ex["status"]))
        if code != Status.OK:
            end_info["end"] = f"{status_word(code)} at {param} = {float(p):.6g}"
            return False
        if float(np.asarray(ex["tau_b"])) < MIN_FLIGHT_TIME:
            end_info["end"] = f"the flight phase vanishes at {param} = {float(p):.6g}"
            return False
        return True

    span = abs(p_to - p_from)
    ds = span / 40 if ds is None else ds
    lo, hi = min(p_from, p_to), max(p_from, p_to)
    br = continuation.trace(
        problem, jnp.asarray(u0), float(p_from), ds=ds, max_steps=max_steps, p_min=lo,
        p_max=hi, direction=1 if p_to > p_from else -1,
        ds_max=max(span / 10, ds) if ds_max is None else ds_max,
        ds_min=ds * 1e-4,
        newton_tol=1e-10, max_newton=10, extras_fn=extras, test_functions=_TESTS,
        status_fn=status_fn, progress=progress, callback=callback,
        args=(params, jnp.asarray(theta_ct, jnp.float64), omega_sc))
    ex = br.extras
    z, lab = track_modes(ex["eigenvalues"], ex["eigenvectors"], np.asarray(ex["labels"])[0])
    reasons = {"p_max": "reached the end of the range", "p_min": "reached the end of the range",
               "max_steps": "stopped after max_steps", "interrupted": "interrupted",
               "corrector_failed": "the corrector failed (the family may fold back or end)"}
    end = end_info["end"] or reasons.get(br.stop_reason, br.stop_reason)
    outputs = {k: np.asarray(ex[k]) for k in ("speed", "tau0", "tau_c", "tau_b", "s",
                                               "impulse", "K_hip", "friction_work")}
    return GaitFamily(param=param, p=np.asarray(br.p), states=np.asarray(ex["state"]),
                      gamma=np.asarray(ex["gamma"]), outputs=outputs, eigenvalues=z, labels=lab,
                      stop_reason=br.stop_reason, end=end, branch=br)
