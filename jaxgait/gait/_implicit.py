"""Steady cycles as differentiable functions of the design: implicit derivatives.

A cycle ``z*(θ)`` of ``F(z, θ) = S(x(z, θ); p(z, θ)) − x(z, θ) = 0`` (unknowns ``z`` = free
state entries and the solved parameter, :mod:`._problem`; ``θ`` = every float parameter and
the pinned coordinate) moves with the design as the implicit-function theorem says,

    dz* = −F_z⁻¹ F_θ dθ,

and every cycle quantity ``q(z, θ)`` — the stride outputs (speed, τ0, impulse, the energy
ledger …), and with ``order=2`` ∇S and ∂S/∂γ themselves — as ``dq = q_z dz* + q_θ dθ``.
:func:`steady_cycle` is a ``jax.custom_jvp`` whose rule computes the whole sensitivity matrix
``[q_z q_θ]`` once, by forward mode at the cycle (one tangent per unknown and per parameter;
second-order forward mode for ∇S), and applies it to the tangent.  The tangent map is then a
product with constant matrices and one linear solve, which JAX transposes: ``jax.jvp``,
``jax.jacfwd``, ``jax.grad`` and ``jax.vjp`` all work from this one rule, and reverse mode
never enters the integrators (whose ``while`` loops it could not run).

Eigenvalues of ∇S are differentiated as simple eigenvalues, ``dz_i = w_iᴴ d∇S v_i / w_iᴴ v_i``
with ``w_iᴴ`` the rows of ``V⁻¹`` (left eigenvectors; McGeer 1989 eq 6 for ∇S): infinite at a
repeated eigenvalue (where a complex pair meets the real axis), as the eigenvalues themselves
are not differentiable there.  Quantities whose derivative is not computed carry NaN
derivatives, never zeros: the eigenvectors, ∇S with ``order=1``, and everything of a cycle that
did not converge (its ``status`` says why; its values are NaN too, as every
:class:`~jaxgait.gait.CycleSolution`'s).
"""
from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .._status import Status, check_throw, is_flag
from ._model import GaitModel
from ._newton import CycleSolution, NewtonOptions, solve_cycle
from ._problem import pack, unpack


def _inexact(a):
    return eqx.is_array(a) and jnp.issubdtype(a.dtype, jnp.inexact)


def _as_arrays(tree):
    return jax.tree.map(lambda a: jnp.asarray(a) if isinstance(a, (float, int)) else a, tree)


def _zero_tangent(a):
    a = jnp.asarray(a)
    if jnp.issubdtype(a.dtype, jnp.inexact):
        return jnp.zeros_like(a)
    return np.zeros(a.shape, jax.dtypes.float0)


def _nan_tangent(a):
    a = jnp.asarray(a)
    if jnp.issubdtype(a.dtype, jnp.inexact):
        return jnp.full_like(a, jnp.nan)
    return np.zeros(a.shape, jax.dtypes.float0)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _cycle(model, newton, order, params, pinned, x0, solved0):
    if model.pinned is not None:
        x0 = x0.at[model.pinned].set(pinned)
    return solve_cycle(model, x0, solved0, params, newton)


def _quantities(model, order, dyn_static, z, theta):
    """The cycle quantities as one flat vector: ``(S − x, stride-output floats[, ∇S,
    ∂S/∂p_solved])`` at unknowns ``z`` and parameters ``theta`` (float params, pinned)."""
    unravel, static = dyn_static
    params = eqx.combine(unravel(theta[:-1]), static)
    x, prm = unpack(model, z, theta[-1], params)
    xn, out, _ = model.stride(x, prm)
    out_f, _ = ravel_pytree(eqx.filter(out, _inexact))
    parts = [xn - x, out_f]
    if order >= 2:
        n = model.state_size

        def step(w):
            p = prm if model.solved is None else model.set_param(prm, model.solved, w[n])
            return model.stride(w[:n], p)[0]

        s_now = (jnp.zeros(1) if model.solved is None
                 else jnp.reshape(model.get_param(prm, model.solved), (1,)))
        jw = jax.jacfwd(step)(jnp.concatenate([x, s_now.astype(x.dtype)]))
        parts += [jnp.ravel(jw[:, :n]), jw[:, n] if model.solved is not None else jnp.zeros(n)]
    return jnp.concatenate(parts)


@_cycle.defjvp
def _cycle_jvp(model, newton, order, primals, tangents):
    # A Python float given to ``jax.jvp``/``jax.grad`` reaches this rule as a Python float (the
    # tracer's primal, and its tangent, are not converted): as arrays, so that the float filter
    # below keeps every differentiated leaf (it dropped them, giving a silent zero derivative).
    params, pinned, x0, solved0 = primals
    dparams, dpinned, _, _ = tangents
    params, dparams = _as_arrays(params), _as_arrays(dparams)
    pinned, dpinned = jnp.asarray(pinned, jnp.float64), jnp.asarray(dpinned, jnp.float64)
    sol = _cycle(model, newton, order, params, pinned, x0, solved0)
    n = model.state_size
    nz = model.n_unknowns

    dyn, static = eqx.partition(params, _inexact)
    flat, unravel = ravel_pytree(dyn)
    dflat = ravel_pytree(eqx.filter(dparams, _inexact))[0]
    theta = jnp.concatenate([flat, jnp.reshape(pinned, (1,)).astype(flat.dtype)])
    dtheta = jnp.concatenate([dflat, jnp.reshape(dpinned, (1,)).astype(flat.dtype)])
    if model.pinned is None:  # no pinned coordinate: its slot is inert
        dtheta = dtheta.at[-1].set(0.0)

    # the iteration's last point (a failure's state is NaN; its derivatives are NaN anyway,
    # and a stride at a finite point costs what it did in the solve)
    z = pack(model, sol.last_iterate, sol.last_solved if model.solved is not None else None)
    q_fn = lambda zt: _quantities(model, order, (unravel, static), zt[:nz], zt[nz:])  # noqa: E731
    dq = jax.jacfwd(q_fn)(jnp.concatenate([z, theta]))
    q_z, q_t = dq[:, :nz], dq[:, nz:]
    dz = -jnp.linalg.solve(q_z[:n], q_t[:n] @ dtheta)
    dqs = q_z @ dz + q_t @ dtheta
    converged = (sol.status == Status.OK) | is_flag(sol.status)
    scale = jnp.where(converged, 1.0, jnp.nan)
    dz, dqs = dz * scale, dqs * scale

    dx, _ = unpack(model, dz, dtheta[-1] * scale, params)
    d_solved = dz[len(model.free)] if model.solved is not None else 0.0 * scale
    out_f, out_unravel = ravel_pytree(eqx.filter(sol.stride, _inexact))
    k = out_f.shape[0]
    d_out_f = out_unravel(dqs[n:n + k])
    d_stride = jax.tree.map(lambda a: _zero_tangent(a), sol.stride)
    d_stride = eqx.combine(d_out_f, eqx.filter(d_stride, lambda a: not _inexact(a)))
    if order >= 2:
        d_jac = jnp.reshape(dqs[n + k:n + k + n * n], (n, n))
        d_dsds = dqs[n + k + n * n:]
        v = sol.modes.eigenvectors
        d_eig = jnp.diagonal(jnp.linalg.solve(v, d_jac.astype(v.dtype) @ v))
    else:
        d_jac = jnp.full((n, n), jnp.nan)
        d_dsds = jnp.full((n,), jnp.nan)
        d_eig = jnp.full((n,), jnp.nan, sol.modes.eigenvalues.dtype)
    d_modes = jax.tree.map(_zero_tangent, sol.modes)
    d_modes = eqx.tree_at(lambda m: (m.eigenvalues, m.eigenvectors), d_modes,
                          (d_eig, _nan_tangent(sol.modes.eigenvectors)))
    d_sol = CycleSolution(
        state=dx, solved=jnp.asarray(d_solved, sol.solved.dtype), jacobian=d_jac,
        dS_dsolved=d_dsds, stride=d_stride, residual=jnp.zeros_like(sol.residual),
        iterations=_zero_tangent(sol.iterations), status=_zero_tangent(sol.status),
        modes=d_modes, gait=_zero_tangent(sol.gait), last_iterate=dx,
        last_solved=jnp.asarray(d_solved, sol.last_solved.dtype))
    return sol, d_sol


def steady_cycle(model: GaitModel, params, pinned_value=None, *, guess=None, solved_guess=None,
                 newton: NewtonOptions = NewtonOptions(), order: int = 2,
                 throw: bool = False) -> CycleSolution:
    """The steady cycle of ``model`` for one parameter set, **differentiable** with respect to
    every float field of ``params`` and to ``pinned_value`` (see the module docstring).

    Same Newton iteration as :func:`~jaxgait.gait.solve_cycle` (``lax.while_loop``), so it
    runs under ``jit`` and ``vmap`` (one lane per parameter set; for large batches without
    derivatives :func:`~jaxgait.gait.find_cycle` is faster).  ``guess``/``solved_guess``
    default to ``model.default_guess`` (the guess's pinned entry is replaced by
    ``pinned_value``); they do not affect the derivatives.  ``order=2`` also differentiates
    ∇S, ∂S/∂p_solved and the eigenvalues (second-order forward mode through the stride: about
    ``n + 1`` times the work of ``order=1``); ``order=1`` gives them NaN derivatives.

    **Returns** a :class:`CycleSolution`; differentiable: ``state``, ``solved`` (γ), the float
    leaves of ``stride`` (the model's outputs), and with ``order=2`` ``jacobian``,
    ``dS_dsolved`` and ``modes.eigenvalues``.  A cycle that did not converge has NaN
    values and derivatives (its last iterate in ``last_iterate``) and keeps its status.
    ``throw``: raise :class:`~jaxgait.SolveError` naming the status in words if the cycle is
    not clean (``status`` not OK); eager calls only (under ``jit``/``vmap``/``grad`` read
    ``status``).
    """
    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    from .._validate import model_params, pinned as check_pinned, real

    params = _as_arrays(model_params(model, params))
    check_pinned(model, pinned_value, batch=False)  # NaN, strings, out of range: refused
    for name, v in (("guess", guess), ("solved_guess", solved_guess)):
        if v is not None:
            real(name, v)
    if model.pinned is None:
        if pinned_value is not None:
            raise ValueError(f"{type(model).__name__} has no pinned coordinate; pinned_value "
                             "must be None")
        pinned = jnp.zeros(())
    else:
        pinned = jnp.asarray(model.default_pinned if pinned_value is None else pinned_value,
                             jnp.float64)
        if pinned.ndim != 0:
            raise ValueError(f"{model.pinned_name} must be a scalar (vmap for batches), got "
                             f"shape {pinned.shape}")
    if guess is None:
        x0, s0 = model.default_guess(params, pinned if model.pinned is not None else None)
    else:
        x0 = jnp.asarray(guess, jnp.float64)
        if x0.shape != (model.state_size,):
            raise ValueError(f"guess must have shape ({model.state_size},) "
                             f"({', '.join(model.state_names)}), got {x0.shape}")
        s0 = jnp.zeros(())
    if solved_guess is not None:
        s0 = solved_guess
    s0 = jnp.asarray(0.0 if s0 is None else s0, jnp.float64)
    sol = _cycle(model, newton, order, params, pinned, jnp.asarray(x0, jnp.float64), s0)
    check_throw(sol.status, throw, "steady cycle")
    return sol
