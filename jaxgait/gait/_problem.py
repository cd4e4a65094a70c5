"""The cycle problem ``S(x; p) − x = 0``: one packing of pinned and free coordinates.

The unknowns of a cycle solve are ``z = (x[free], p_solved)``: the state entries that are not
pinned, then the solved parameter (if the model has one, e.g. the slope γ of McGeer 1989
eq 5).  Every solver, driver and continuation problem of the layer packs and unpacks through
the two functions here.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ._model import GaitModel


def pack(model: GaitModel, x, solved=None, xp=jnp):
    """``z = (x[free], solved)`` from a state and the solved parameter's value; ``x`` may
    carry leading batch axes (``solved`` then has them too).  ``xp=numpy`` packs host arrays
    on the host (a queue's guesses: no eager device programs)."""
    x = xp.asarray(x, np.float64)
    z = x[..., np.asarray(model.free, int)] if model.pinned is not None else x
    if model.solved is not None:
        solved = xp.asarray(solved, np.float64)
        z = xp.concatenate([z, xp.reshape(solved, solved.shape + (1,))], axis=-1)
    return z


def unpack(model: GaitModel, z, pinned_value, params):
    """``(x, params)`` from the unknowns ``z``, the pinned coordinate's value and the other
    parameters (the solved one is overwritten)."""
    n_free = len(model.free)
    xf = z[:n_free]
    if model.pinned is None:
        x = xf
    else:
        k = model.pinned
        x = jnp.concatenate([xf[:k], jnp.reshape(pinned_value, (1,)).astype(xf.dtype), xf[k:]])
    if model.solved is not None:
        params = model.set_param(params, model.solved, z[n_free])
    return x, params


def solved_value(model: GaitModel, z):
    """The solved parameter's value in ``z`` (NaN when the model solves none)."""
    if model.solved is None:
        return jnp.full((), jnp.nan, z.dtype)
    return z[len(model.free)]


def newton_matrix(model: GaitModel, jac_z):
    """``∂(S − x)/∂z`` from ``jac_z = ∂S/∂z`` (the free columns of the identity removed)."""
    n = model.state_size
    eye = jnp.eye(n)
    cols = eye[:, jnp.asarray(model.free, int)] if model.pinned is not None else eye
    if model.solved is not None:
        cols = jnp.concatenate([cols, jnp.zeros((n, 1))], axis=1)
    return jac_z - cols


def full_jacobian(model: GaitModel, jac_z, pinned_column=None):
    """∇S (n × n) from ``jac_z = ∂S/∂z`` and, for a pinned model, the column ∂S/∂x_pinned;
    **returns** ``(∇S, ∂S/∂p_solved)`` (zeros when the model solves no parameter)."""
    n = model.state_size
    n_free = len(model.free)
    free_cols = jac_z[:, :n_free]
    if model.pinned is None:
        jac = free_cols
    else:
        k = model.pinned
        jac = jnp.concatenate([free_cols[:, :k], pinned_column[:, None], free_cols[:, k:]], axis=1)
    dsds = jac_z[:, n_free] if model.solved is not None else jnp.zeros(n, jac_z.dtype)
    return jac, dsds
