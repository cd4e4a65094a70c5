"""Stride-to-stride stability of a cycle (McGeer 1989 §6, eq 6; 1988 eqs 22–26).

Solutions of the linearised stride-to-stride equations ``Δx_{n+1} = ∇S Δx_n`` go as ``zⁿ``
with ``z`` an eigenvalue of ∇S.  The layer computes the eigen-decomposition, normalises the
eigenvectors as McGeer's Table 2 does (unit 2-norm, the pinned coordinate's component real and
non-negative; the first component for models without one) and lets the model label the modes
(:meth:`~jaxgait.gait.GaitModel.label_modes`), handing it the tangent of the cycle family
through the pinned coordinate (the implicit-function theorem on ``S(x; p) − x = 0``): for a
conservative gait neighbouring cycles are fixed points too, so ∇S has the eigenvalue 1 along
that tangent (the neutral *speed* mode of the running paper).
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._model import GaitModel


class Modes(eqx.Module):
    """Eigen-analysis of ∇S at a cycle.

    - ``eigenvalues`` (n,) complex; ``eigenvectors`` (n, n) complex, column ``i`` for
      eigenvalue ``i``, normalised as Table 2 (unit norm, reference component real ≥ 0);
    - ``labels`` (n,) int: the model's mode labels (``model.mode_names``), sorted by label
      then by phase;
    - ``neutral`` (n,) bool: modes that do not count for stability (the speed mode);
    - ``magnitude``/``phase`` of the eigenvalues and of the eigenvector components (Table 2).
    """

    eigenvalues: jax.Array
    eigenvectors: jax.Array
    labels: jax.Array
    neutral: jax.Array

    @property
    def magnitude(self):
        return jnp.abs(self.eigenvalues)

    @property
    def phase(self):
        return jnp.angle(self.eigenvalues)

    @property
    def vector_magnitude(self):
        return jnp.abs(self.eigenvectors)

    @property
    def vector_phase(self):
        return jnp.angle(self.eigenvectors)

    @property
    def max_magnitude(self):
        """Largest |z| of the modes that count (the stability margin of the gait); NaN where
        an eigenvalue is NaN (a failed solve)."""
        mag = jnp.where(self.neutral, 0.0, jnp.abs(self.eigenvalues))
        # NaN said explicitly: XLA:CPU's max over the last axis of a batch of ~900 rows or
        # more returns −inf for a row holding NaN (jax 0.10.2), i.e. "|z| < 1, stable"
        return jnp.where(jnp.any(jnp.isnan(mag), axis=-1), jnp.nan, jnp.max(mag, axis=-1))

    @property
    def multipliers(self):
        """The eigenvalues with the neutral ones set to 0: for the bifurcation test functions
        of :func:`continuation.fixed_point_problem` (a zero multiplier contributes a constant
        factor to each test, so the neutral speed mode cannot trigger one)."""
        return jnp.where(self.neutral, 0.0, self.eigenvalues)


def normalise_eigenvectors(vecs, index: int = 0):
    """Unit 2-norm columns with component ``index`` real and non-negative (Table 2)."""
    vecs = vecs / jnp.linalg.norm(vecs, axis=0, keepdims=True)
    ref = vecs[index]
    ph = jnp.where(jnp.abs(ref) > 1e-14, ref / jnp.abs(ref), 1.0 + 0j)
    return vecs / ph[None, :]


def family_tangent(model: GaitModel, jacobian, dS_dsolved):
    """Unit tangent ``dx*/dx_pinned`` of the cycle family (IFT on ``S(x; p) − x = 0`` with
    the pinned coordinate as the family's parameter); ``None`` if the model lacks a pinned
    coordinate or a solved parameter."""
    if model.pinned is None or model.solved is None:
        return None
    n = jacobian.shape[0]
    k = model.pinned
    free = jnp.asarray(model.free, int)
    eye = jnp.eye(n)
    jz = jnp.concatenate([(jacobian - eye)[:, free], dS_dsolved[:, None]], axis=1)
    dz = jnp.linalg.solve(jz, -(jacobian[:, k] - eye[:, k]))
    t = jnp.zeros(n, dz.dtype).at[free].set(dz[: n - 1]).at[k].set(1.0)
    return t / jnp.linalg.norm(t)


def modes(model: GaitModel, jacobian, dS_dsolved=None) -> Modes:
    """Eigenvalues and normalised eigenvectors of ∇S, labelled by the model (one cycle;
    vmappable)."""
    n = jacobian.shape[0]
    if dS_dsolved is None:
        dS_dsolved = jnp.zeros(n, jacobian.dtype)
    z, v = jnp.linalg.eig(jacobian)
    v = normalise_eigenvectors(v, 0 if model.pinned is None else model.pinned)
    t = family_tangent(model, jacobian, dS_dsolved)
    labels = jnp.asarray(model.label_modes(z, v, None if t is None else t.astype(v.dtype)),
                         jnp.int32)
    key = labels * 10.0 + jnp.angle(z)
    idx = jnp.argsort(key)
    labels = labels[idx]
    neutral = jnp.zeros(n, bool)
    for lab in model.neutral_modes:
        neutral = neutral | (labels == lab)
    return Modes(eigenvalues=z[idx], eigenvectors=v[:, idx], labels=labels, neutral=neutral)
