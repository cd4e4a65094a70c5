"""Helpers and constants shared by the running-biped tests (imported by conftest and tests)."""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxgait import running as R

#: the Table 1 biped's half-scissor cycle at θ_CT = 0.45 as quoted in the brief (5 figures)
DEFAULT_CYCLE_STATE = np.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])

#: conservative bipeds (d_leg = d_hip = l_theta = T_T = 0, gamma solved ≈ 0, w = 0) used by the
#: energy, symmetry and eigenvalue-1 tests; entry 0 is the default (Table 1) biped.
CONSERVATIVE_CASES = [
    (0.45, {}),
    (0.50, {"K_leg": 15.0, "K_hip": 0.15}),
    (0.55, {"K_hip": 0.3}),
    (0.45, {"R": 0.1, "m_T": 0.6, "c": 0.5}),
]

BATCH = 8  # the one batch size used for vmapped strides (padded where fewer are needed)


def stack_params(dicts):
    """A batched RunningParams from a list of keyword dicts (missing keys: Table 1 values)."""
    keys = sorted({k for d in dicts for k in d})
    base = R.default_params()
    kw = {k: np.array([d.get(k, float(getattr(base, k))) for d in dicts]) for k in keys}
    if not kw:
        kw = {"K_leg": np.full(len(dicts), float(base.K_leg))}
    return R.RunningParams.create(**kw)


def pad_batch(x, params, n=BATCH):
    """Pad a batch of states (m, 5) and params (m,) to ``n`` by repeating the last element."""
    m = x.shape[0]
    idx = np.minimum(np.arange(n), m - 1)
    return jnp.asarray(np.asarray(x)[idx]), jax.tree.map(lambda a: jnp.asarray(a)[idx], params)


def mirror_of_takeoff(x):
    """Time-reversed mirror image of a take-off state (see test_symmetry.py for the
    derivation): (θ_C, θ_F, Ω_C, Ω_F, l̇_C) → (−θ_C, 2π − θ_F, Ω_C, Ω_F, −l̇_C)."""
    x = np.asarray(x)
    return np.array([-x[0], 2 * math.pi - x[1], x[2], x[3], -x[4]])
