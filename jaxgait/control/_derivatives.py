"""Control derivatives of the stride map and the linearised stride-to-stride equations.

McGeer 1989 §9: besides ∇S (eq 2) the stride function's gradients with respect to the
parameters that can be varied from one stride to the next — the controls, for the runner the
stance thrust ``l_theta`` and the stance/torso torque ``T_T`` —

    ∇_c S ≡ [∂S/∂l_θ  ∂S/∂T_T]                                         (22)

turn the linearised stride-to-stride equations (6) into the standard form of discrete
optimal control,

    Δx_{n+1} ≈ ∇S Δx_n + ∇_c S Δc_n                                     (23)

Both matrices come from one forward-mode pass (``jax.jacfwd`` with ``n + m`` tangents: the
state and the controls), exact up to the integration error of the stride (the event-time
sensitivities of the hybrid layer are included).  The solved parameter (the slope γ) is held
at its cycle value: the controls act on a biped running down a given slope.  Written once on
the gait layer, for any :class:`~jaxgait.gait.GaitModel` that declares
:attr:`~jaxgait.gait.GaitModel.control_names` (the runner's ``("l_theta", "T_T")``, the exact
walker's ``("T_C", "T_H")`` of McGeer 1988 eq 30).
"""
from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._compile import jit
from .._status import Status, status_word
from ..gait import GaitModel, Modes, hooks, modes as _modes


def check_controls(model: GaitModel, controls) -> tuple:
    """``controls`` as a tuple of names among ``model.control_names`` (``None``: all of
    them); ``ValueError`` otherwise."""
    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    if controls is None:
        controls = tuple(model.control_names)
    elif isinstance(controls, str):
        controls = (controls,)
    controls = tuple(controls)
    if not model.control_names:
        raise ValueError(f"{type(model).__name__} declares no controls (control_names is "
                         "empty): there is nothing to differentiate with respect to")
    bad = [c for c in controls if c not in model.control_names]
    if bad or not controls or len(set(controls)) != len(controls):
        raise ValueError(f"controls must be distinct names among {model.control_names}, got "
                         f"{controls!r}")
    return controls


def set_controls(model: GaitModel, params, controls: tuple, values):
    """``params`` with the named controls set to ``values`` (traceable)."""
    for i, name in enumerate(controls):
        params = model.set_param(params, name, values[i])
    return params


def control_values(model: GaitModel, params, controls: tuple):
    """The named controls' values in ``params``, as a float64 array ``(m,)``."""
    return jnp.stack([jnp.asarray(model.get_param(params, c), jnp.float64) for c in controls]) \
        if controls else jnp.zeros((0,))


def stride_and_control_jacobian(model: GaitModel, x, params, controls: tuple):
    """``(x⁺, outputs, status, ∇S, ∇_c S)`` for one state: the stride, its state Jacobian
    ``(n, n)`` (eq 2) and its control Jacobian ``(n, m)`` (eq 22, columns in the order of
    ``controls``), in one forward-mode pass (jit/vmap-able; ``controls`` static)."""
    x = jnp.asarray(x, jnp.float64)
    n = x.shape[0]
    c0 = control_values(model, params, controls)

    def f(v):
        xn, out, st = model.stride(v[:n], set_controls(model, params, controls, v[n:]))
        return xn, (xn, out, st)

    jac, (xn, out, st) = jax.jacfwd(f, has_aux=True)(jnp.concatenate([x, c0]))
    return xn, out, st, jac[:, :n], jac[:, n:]


_JACOBIANS: dict = {}


def _jacobian_fn(model, controls):
    key = (model, controls)
    if key not in _JACOBIANS:
        _JACOBIANS[key] = jit(  # one linearisation: a small program
            lambda x, p: stride_and_control_jacobian(model, x, p, controls), lanes=1)
    return _JACOBIANS[key]


class Linearisation(eqx.Module):
    """The linearised stride-to-stride equations (23) about a steady cycle.

    - ``model``: the :class:`~jaxgait.gait.GaitModel`; ``params``: its parameters at the
      cycle (the solved parameter, e.g. γ, set to its cycle value);
    - ``state``: the cycle's state x* ``(n,)``; ``controls``: the nominal control values c*
      ``(m,)`` (their values in ``params``); ``control_names``: their names;
    - ``A``: ∇S ``(n, n)`` and ``B``: ∇_c S ``(n, m)`` at the cycle (eq 23; exact);
    - ``modes``: the open-loop eigen-analysis of ``A`` (:class:`~jaxgait.gait.Modes`, the
      model's labels, e.g. speed / swing / totter);
    - ``residual``: max|S(x*) − x*| with these parameters (how periodic the cycle is);
      ``status``: the stride's status at the cycle.

    Host-side container (NumPy arrays); build it with :func:`linearise`.
    """

    model: GaitModel = eqx.field(static=True)
    params: object
    state: np.ndarray
    controls: np.ndarray
    control_names: tuple = eqx.field(static=True)
    A: np.ndarray
    B: np.ndarray
    modes: Modes
    residual: float
    status: int

    @property
    def state_names(self) -> tuple:
        return tuple(self.model.state_names)

    @property
    def reference(self) -> int:
        """The eigenvector component made real and non-negative (Table 2): the pinned one."""
        return 0 if self.model.pinned is None else int(self.model.pinned)

    def select(self, controls) -> "Linearisation":
        """The same linearisation with only the named controls (columns of ``B``)."""
        controls = (controls,) if isinstance(controls, str) else tuple(controls)
        bad = [c for c in controls if c not in self.control_names]
        if bad or not controls:
            raise ValueError(f"controls must be among {self.control_names}, got {controls!r}")
        idx = [self.control_names.index(c) for c in controls]
        return Linearisation(model=self.model, params=self.params, state=self.state,
                             controls=self.controls[idx], control_names=controls,
                             A=self.A, B=self.B[:, idx], modes=self.modes,
                             residual=self.residual, status=self.status)


def linearise(model: GaitModel, cycle, params, *, controls=None) -> Linearisation:
    """∇S and ∇_c S (eqs 22–23) at a converged steady cycle.

    **Arguments:**

    - ``model``: the :class:`~jaxgait.gait.GaitModel` the cycle was solved with (e.g.
      ``jaxgait.running.running_model(params)``);
    - ``cycle``: one converged :class:`~jaxgait.gait.CycleSolution` (unbatched) of it;
    - ``params``: the parameters it was solved with (the solved parameter is replaced by the
      cycle's value);
    - ``controls``: names among ``model.control_names`` (default: all of them).

    **Returns:** :class:`Linearisation`.  ``A`` is recomputed with the controls' tangents in
    the same forward-mode pass as ``B`` (it equals ``cycle.jacobian`` to rounding).  The pass
    runs ``hooks(model).for_iterations()`` (the same next state without work that does not feed back
    into the motion, e.g. the runner's energy ledger: a third cheaper to compile).

    Raises ``ValueError`` for a batched or unconverged cycle, or a model without controls.
    """
    controls = check_controls(model, controls)
    x = np.asarray(cycle.state, np.float64)
    if x.shape != (model.state_size,):
        raise ValueError(f"cycle must be one unbatched cycle of {type(model).__name__} (state "
                         f"shape ({model.state_size},)), got state shape {x.shape}; index a "
                         "batch first, e.g. jax.tree.map(lambda a: a[i], cycle)")
    code = int(np.asarray(cycle.status))
    if code != Status.OK:
        raise ValueError(f"cycle must be a converged cycle; its status is "
                         f"{status_word(code)!r}")
    params = model.validate(params)
    if model.solved is not None:
        params = model.set_param(params, model.solved, jnp.asarray(cycle.solved, jnp.float64))
    xn, _, st, a, b = _jacobian_fn(hooks(model).for_iterations(), controls)(jnp.asarray(x), params)
    a = np.asarray(a)
    b = np.asarray(b)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("the stride's Jacobians at the cycle are not finite")
    m = _modes(model, jnp.asarray(a), jnp.asarray(cycle.dS_dsolved))
    return Linearisation(model=model, params=params, state=x,
                         controls=np.asarray(control_values(model, params, controls)),
                         control_names=controls, A=a, B=b,
                         modes=jax.tree.map(np.asarray, m),
                         residual=float(np.max(np.abs(np.asarray(xn) - x))),
                         status=int(np.asarray(st)))
