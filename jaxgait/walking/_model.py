"""McGeer's exact walker as a :class:`jaxgait.gait.GaitModel` (McGeer 1988, exact stance).

**State** ``x = (α, Ω_C, Ω_F)``: the start-of-step state of :func:`~jaxgait.walking.exact_step`
(step angle and leg speeds just after support transfer).  **Pinned**: α (index 0, continuation
name ``"alpha0"``): the step angle sets the cycle, as in eq 21 of the paper.  **Solved**: the
slope ``"gamma"``: the cycle equations ``S(α0, Ω0; γ) − (α0, Ω0) = 0`` are three equations in
``(Ω_C, Ω_F, γ)``.

**Parameters** are an :class:`ExactWalkerParams`: the :class:`WalkerParams` of the machine
(``walker``), which has no slope, plus the slope ``gamma`` (a field of its own, so that the
layer can solve it and continuation can vary it).  :meth:`ExactWalker.set_param` /
:meth:`~ExactWalker.get_param` take ``"gamma"`` or any :class:`WalkerParams` field name.
:meth:`ExactWalker.validate` also accepts a bare :class:`WalkerParams` (slope 0: it is solved).

**Outputs** of a stride: the :class:`~jaxgait.walking.ExactStep` itself (``tau`` the step
period, ``x_minus`` the pre-transfer state ``(θ_C, θ_F, Ω_C, Ω_F)``, ``state``, ``status``).

**Modes.**  ∇S has three eigenvalues and, with α0 pinned and γ solved, no structural one at 1:
at a fixed slope the walker's cycles are isolated (as for eq 21: two roots or none, §8), and
heel strike dissipates energy, so no neighbouring cycle is a fixed point of the same map (for
the default biped 0.05 ≤ α0 ≤ 0.4 the closest eigenvalue to 1 is 0.987 at α0 = 0.05, tending
to 1 only as α0 → 0, where the energy lost per step vanishes).  :attr:`ExactWalker.neutral_modes`
is therefore empty.  Labels (:attr:`MODE_NAMES`): *speed* (label 0) is, of the real
eigenvalues (a real 3 × 3 matrix has at least one), the one whose eigenvector is most parallel
to the family tangent ``dx*/dα0`` — at small steps the eigenvalue near 1 (step size and speed
changing together decay slowly: 0.99 at α0 = 0.05, 0.52 at 0.3 for the default biped); the
other two are *swing* (label 1): the swing leg's phase and speed at heel strike, a complex
pair for the default biped (so a pair always shares a label), two real eigenvalues with
strong stance/hip torques.  With massless legs (the simplest walker) one eigenvalue is
exactly 0 — the swing leg keeps no memory — and the names lose their meaning.

:class:`ExactWalkerAtSlope` is the same machine with the slope *given* and nothing pinned:
the unknowns are the whole state (used by
:func:`~jaxgait.walking.exact_steady_cycle_at_slope`).
"""
from __future__ import annotations

import math
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..gait import GaitModel
from ..hybrid import PhaseOptions
from ._cycle import _linear_cycle_core
from ._exact import DEFAULT_OPTIONS, exact_step
from ._params import PARAMETER_NAMES, WalkerParams, as_float_params

STATE_NAMES = ("alpha", "omega_c", "omega_f")
MODE_NAMES = ("speed", "swing")
#: WalkerParams fields the exact walker ignores (no leg-length change; the torso is perfectly
#: stabilised, so the swaying torso's gains do not enter): not offered for continuation
_UNUSED = ("delta_l", "omega_T", "zeta_T")


@jax.jit
def _linear_guess(p, alpha0):
    # jitted, so that find_cycle's vmapped default guess compiles as one program (eager it
    # runs the linearised solve's scans op by op: ~40 % longer)
    _, gamma, omega, _, _ = _linear_cycle_core(p, alpha0, jnp.zeros(2))
    return gamma, omega


class ExactWalkerParams(eqx.Module):
    """Parameters of :class:`ExactWalker`: the machine ``walker`` (:class:`WalkerParams`) and
    the slope ``gamma`` (solved for by :class:`ExactWalker`, given to
    :class:`ExactWalkerAtSlope`).  Fields may carry one common leading batch axis."""

    walker: WalkerParams = WalkerParams()
    gamma: jax.Array | float = 0.0


def _as_params(params) -> ExactWalkerParams:
    if isinstance(params, WalkerParams):
        return ExactWalkerParams(walker=params, gamma=0.0)
    if not isinstance(params, ExactWalkerParams):
        raise ValueError(f"params must be ExactWalkerParams (or WalkerParams), got "
                         f"{type(params).__name__}")
    return params


class ExactWalker(GaitModel):
    """McGeer's walker with exact nonlinear stance for the gait layer (see the module
    docstring); ``options`` are the stance integration's :class:`PhaseOptions`."""

    options: PhaseOptions = eqx.field(static=True, default=DEFAULT_OPTIONS)

    state_names: ClassVar[tuple] = STATE_NAMES
    pinned: ClassVar[int] = 0
    pinned_name: ClassVar[str] = "alpha0"
    #: step angles in (0, 1) rad (the fall guard is at |θ_C| = 1.2), default 0.3
    pinned_range: ClassVar[tuple] = (0.0, 1.0)
    default_pinned: ClassVar[float] = 0.3
    solved: ClassVar[str] = "gamma"
    param_names: ClassVar[tuple] = tuple(n for n in PARAMETER_NAMES if n not in _UNUSED)
    #: constant stance and hip torques, set step by step (1988 §11, eq 30)
    control_names: ClassVar[tuple] = ("T_C", "T_H")
    mode_names: ClassVar[tuple] = MODE_NAMES
    neutral_modes: ClassVar[tuple] = ()

    def validate(self, params):
        params = _as_params(params)
        dl = params.walker.delta_l
        if not isinstance(dl, jax.core.Tracer) and np.any(np.asarray(dl) != 0.0):
            raise ValueError("the exact walker does not model delta_l (leg-length change); "
                             "it must be 0")
        return params

    def get_param(self, params, name):
        if name == "gamma":
            return params.gamma
        if name in PARAMETER_NAMES:
            return getattr(params.walker, name)
        raise ValueError(f"unknown exact-walker parameter {name!r}; known: "
                         f"{['gamma', *PARAMETER_NAMES]}")

    def set_param(self, params, name, value):
        if name == "gamma":
            return eqx.tree_at(lambda q: q.gamma, params, value)
        if name in PARAMETER_NAMES:
            return eqx.tree_at(lambda q: getattr(q.walker, name), params, value)
        raise ValueError(f"unknown exact-walker parameter {name!r}; known: "
                         f"{['gamma', *PARAMETER_NAMES]}")

    def stride(self, x, params):
        out = exact_step(params.walker, x, params.gamma, options=self.options)
        return out.state, out, out.status

    def default_guess(self, params, pinned_value=0.3):
        """The linearised cycle (:func:`~jaxgait.walking.linear_steady_cycle`'s solve) at ``α0``:
        ``(α0, Ω0)`` and its slope."""
        alpha0 = jnp.asarray(pinned_value, jnp.float64)
        gamma, omega = _linear_guess(as_float_params(params.walker), alpha0)
        return jnp.concatenate([alpha0[None], omega]), gamma

    def label_modes(self, z, v, t):
        # speed: of the real eigenvalues (∇S is 3 × 3 and real, so there is at least one; a
        # complex pair always shares a label), the one whose eigenvector is most parallel to
        # the family tangent — or, without a tangent, the one with the largest real part
        n = z.shape[0]
        real = jnp.abs(z.imag) <= 1e-12 * jnp.maximum(1.0, jnp.abs(z))
        score = z.real if t is None else jnp.abs(jnp.conj(v).T @ t)
        speed = jnp.argmax(jnp.where(real, score, -jnp.inf))
        return jnp.where(jnp.arange(n) == speed, 0, 1).astype(jnp.int32)


class ExactWalkerAtSlope(ExactWalker):
    """The exact walker on a given slope (``params.gamma``): nothing pinned, nothing solved;
    the unknowns are ``(α0, Ω_C, Ω_F)``.  Mode labels: *speed* is the largest real eigenvalue
    (there is no family tangent), the others *swing*.  The default guess is the linearised
    cycle at α0 = 0.3 (not on the given slope): pass a guess."""

    pinned: ClassVar = None
    pinned_name: ClassVar = None
    pinned_range: ClassVar[tuple] = (-math.inf, math.inf)
    default_pinned: ClassVar = None
    solved: ClassVar = None
    param_names: ClassVar[tuple] = ("gamma",) + ExactWalker.param_names

    def default_guess(self, params, pinned_value=None):
        x0, _ = super().default_guess(params, 0.3)
        return x0, jnp.zeros(())
