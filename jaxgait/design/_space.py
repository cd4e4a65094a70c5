"""A box of design variables and its unconstrained reparametrisation.

Each design variable is a model parameter (``model.param_names``) or the pinned coordinate
(``model.pinned_name``, e.g. θ_CT, which sets the runner's speed), with bounds ``(lo, hi)``.
The optimiser works on unconstrained ``u``:

- both bounds finite: ``θ = lo + (hi − lo)·σ(u)`` (σ the logistic function);
- only ``lo`` finite: ``θ = lo + softplus(u)``; only ``hi``: ``θ = hi − softplus(−u)``;
- none: ``θ = u``;

so every iterate lies strictly inside the box and no step can leave it (the reparametrised
problem has no bound constraints left).  The other parameters are those of ``base``.
"""
from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..gait import GaitModel


def _softplus(u):
    return jnp.logaddexp(u, 0.0)


def _inv_softplus(y):
    return y + np.log(-np.expm1(-y))


@dataclasses.dataclass(frozen=True)
class DesignSpace:
    """Design variables of ``model`` (names → ``(lo, hi)``), the parameters ``base`` for the
    rest, and the pinned coordinate's value ``pinned_value`` when it is not a variable."""

    model: GaitModel
    base: object
    bounds: dict
    pinned_value: float | None = None

    def __post_init__(self):
        m = self.model
        if not isinstance(m, GaitModel):
            raise ValueError(f"model must be a GaitModel, got {type(m).__name__}")
        allowed = set(m.param_names) | ({m.pinned_name} if m.pinned is not None else set())
        if not self.bounds:
            raise ValueError("bounds must name at least one design variable")
        for name, b in self.bounds.items():
            if name == m.solved:
                raise ValueError(f"{name!r} is solved for by the cycle; it cannot be a design "
                                 "variable")
            if name not in allowed:
                raise ValueError(f"unknown design variable {name!r}; allowed: "
                                 f"{sorted(allowed)}")
            lo, hi = (float(b[0]), float(b[1]))
            if not (lo < hi) or math.isnan(lo) or math.isnan(hi):
                raise ValueError(f"bounds of {name} must satisfy lo < hi, got {b!r}")
        object.__setattr__(self, "bounds", {k: (float(v[0]), float(v[1]))
                                            for k, v in self.bounds.items()})
        if m.pinned is not None and m.pinned_name not in self.bounds:
            pv = m.default_pinned if self.pinned_value is None else self.pinned_value
            object.__setattr__(self, "pinned_value", float(pv))
        object.__setattr__(self, "base", m.validate(self.base))

    def __hash__(self):
        return id(self)

    @property
    def names(self) -> tuple:
        return tuple(self.bounds)

    @property
    def size(self) -> int:
        return len(self.bounds)

    def values(self, u):
        """Design-variable values ``θ`` (same shape as ``u``, last axis = variables)."""
        cols = []
        for j, (lo, hi) in enumerate(self.bounds.values()):
            x = u[..., j]
            if math.isfinite(lo) and math.isfinite(hi):
                cols.append(lo + (hi - lo) * jax.nn.sigmoid(x))
            elif math.isfinite(lo):
                cols.append(lo + _softplus(x))
            elif math.isfinite(hi):
                cols.append(hi - _softplus(-x))
            else:
                cols.append(x)
        return jnp.stack(cols, axis=-1)

    def unconstrained(self, theta):
        """Inverse of :meth:`values` (NumPy; θ strictly inside the box)."""
        theta = np.asarray(theta, np.float64)
        cols = []
        for j, (lo, hi) in enumerate(self.bounds.values()):
            x = theta[..., j]
            if np.any(x <= lo) or np.any(x >= hi):
                raise ValueError(f"{self.names[j]} = {x} must lie strictly inside ({lo}, {hi})")
            if math.isfinite(lo) and math.isfinite(hi):
                f = (x - lo) / (hi - lo)
                cols.append(np.log(f) - np.log1p(-f))
            elif math.isfinite(lo):
                cols.append(_inv_softplus(x - lo))
            elif math.isfinite(hi):
                cols.append(-_inv_softplus(hi - x))
            else:
                cols.append(x)
        return np.stack(cols, axis=-1)

    def params(self, u):
        """``(params, pinned_value)`` of one design ``u`` (traceable)."""
        theta = self.values(u)
        prm = self.base
        pinned = self.pinned_value
        for j, name in enumerate(self.names):
            if self.model.pinned is not None and name == self.model.pinned_name:
                pinned = theta[j]
            else:
                prm = self.model.set_param(prm, name, theta[j])
        return prm, (None if self.model.pinned is None else jnp.asarray(pinned, jnp.float64))

    def at(self, theta):
        """``(params, pinned_value)`` of one design given by its *values* ``θ`` (d,) (NumPy;
        e.g. a row of :attr:`DesignResult.theta`), without the reparametrisation."""
        theta = np.asarray(theta, np.float64)
        if theta.shape != (self.size,):
            raise ValueError(f"theta must have shape ({self.size},) ({', '.join(self.names)}), "
                             f"got {theta.shape}")
        prm, pinned = self.base, self.pinned_value
        for name, value in zip(self.names, theta):
            if self.model.pinned is not None and name == self.model.pinned_name:
                pinned = float(value)
            else:
                prm = self.model.set_param(prm, name, jnp.asarray(value, jnp.float64))
        return prm, (None if self.model.pinned is None else float(pinned))

    def sample(self, n: int, seed: int = 0, margin: float = 0.02):
        """``n`` designs by Latin-hypercube sampling of the box (finite bounds; the fraction
        ``margin`` of each side excluded), reproducible from ``seed``: **returns** θ (n, d)."""
        if int(n) < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        rng = np.random.default_rng(seed)
        d = self.size
        cells = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
        frac = (cells + rng.uniform(size=(n, d))) / n
        frac = margin + (1 - 2 * margin) * frac
        out = np.empty((n, d))
        for j, (lo, hi) in enumerate(self.bounds.values()):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"sampling needs finite bounds; {self.names[j]} has "
                                 f"({lo}, {hi})")
            out[:, j] = lo + (hi - lo) * frac[:, j]
        return out
