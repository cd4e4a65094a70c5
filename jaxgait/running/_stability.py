"""Stride-to-stride stability (McGeer 1989 §6, eq 6): eigenvalues, eigenvectors, mode labels.

Solutions of the linearised S-to-S equations ``Δx_{n+1} = ∇S Δx_n`` go as ``zⁿ`` with ``z``
an eigenvalue of ∇S.  Modes are labelled as in the paper:

- **speed**: the eigenvector most parallel to the cycle family's own tangent
  ``dx*/dθ_CT`` (computed from the cycle's Jacobians by the implicit-function theorem) — for a
  conservative cycle its eigenvalue is exactly 1, because neighbouring cycles are fixed points;
- **totter** and **swing**: of the remaining four, the two of largest modulus are "totter"
  (the broad outer arc of figures 5–8) and the two smallest "swing" (the small inner arc).
  This magnitude rule is for one cycle; along a branch, labels are tracked continuously by
  eigenvector overlap instead (:mod:`jaxgait.running` continuation helpers).

Eigenvectors are normalised as in Table 2: unit 2-norm, phase chosen so that the θ_CT
component is real and non-negative; magnitude and phase are reported per component.
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

MODE_NAMES = ("speed", "swing", "totter", "slip")


class Modes(eqx.Module):
    """Eigen-analysis of ∇S at a cycle.

    - ``eigenvalues`` (5,) complex; ``eigenvectors`` (5, 5) complex, column ``i`` for
      eigenvalue ``i``, normalised (unit norm, θ_CT component real ≥ 0);
    - ``labels`` (5,) int: 0 speed, 1 swing, 2 totter, 3 slip (see :data:`MODE_NAMES`);
    - ``magnitude``/``phase`` of the eigenvalues and of the eigenvector components (Table 2).
    """

    eigenvalues: jax.Array
    eigenvectors: jax.Array
    labels: jax.Array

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
        """Largest |z| other than the speed mode's (the stability margin of the gait)."""
        return jnp.max(jnp.where(self.labels == 0, 0.0, jnp.abs(self.eigenvalues)), axis=-1)


def normalise_eigenvectors(vecs):
    """Unit 2-norm columns with the first (θ_CT) component real and non-negative."""
    vecs = vecs / jnp.linalg.norm(vecs, axis=0, keepdims=True)
    first = vecs[0]
    ph = jnp.where(jnp.abs(first) > 1e-14, first / jnp.abs(first), 1.0 + 0j)
    return vecs / ph[None, :]


def family_tangent(jacobian, dS_dgamma):
    """Tangent ``dx*/dθ_CT`` of the cycle family (IFT on eq 5 with θ_CT pinned)."""
    n = jacobian.shape[0]
    jz = jnp.concatenate([jacobian[:, 1:] - jnp.eye(n)[:, 1:], dS_dgamma[:, None]], axis=1)
    rhs = -(jacobian[:, 0] - jnp.eye(n)[:, 0])
    dz = jnp.linalg.solve(jz, rhs)
    t = jnp.concatenate([jnp.ones(1), dz[: n - 1]])
    return t / jnp.linalg.norm(t)


def modes(jacobian, dS_dgamma) -> Modes:
    """Eigenvalues/vectors of ∇S with speed / swing / totter labels (one cycle; vmappable)."""
    z, v = jnp.linalg.eig(jacobian)
    v = normalise_eigenvectors(v)
    t = family_tangent(jacobian, dS_dgamma).astype(v.dtype)
    overlap = jnp.abs(jnp.conj(v).T @ t)
    speed = jnp.argmax(overlap)
    n = z.shape[0]
    idx_n = jnp.arange(n)
    if n == 6:
        # finite friction: the "slip" mode is the other eigenvector most aligned with v_foot
        slip = jnp.argmax(jnp.where(idx_n == speed, -1.0, jnp.abs(v[5])))
    else:
        slip = -1
    taken = (idx_n == speed) | (idx_n == slip)
    mag = jnp.where(taken, -jnp.inf, jnp.abs(z))
    order = jnp.argsort(-mag)  # descending; speed/slip last
    rank = jnp.zeros(n, dtype=jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32))
    labels = jnp.where(idx_n == speed, 0,
                       jnp.where(idx_n == slip, 3, jnp.where(rank < 2, 2, 1))).astype(jnp.int32)
    # sort: speed, swing pair, totter pair (by label, then by phase for conjugate pairs)
    key = labels * 10.0 + jnp.angle(z)
    idx = jnp.argsort(key)
    return Modes(eigenvalues=z[idx], eigenvectors=v[:, idx], labels=labels[idx])
