"""Flip and fold curves through an atlas: seeded by one-parameter families, traced in two
parameters by :mod:`continuation`.

A steady cycle loses stability where a multiplier z of ∇S (McGeer 1989, eq 6; 1988 eq 30)
leaves the unit circle: through z = −1 (a *flip*, period doubling) or z = +1 (a *fold*: two
cycles meet and vanish, the edge of the region where the cycle exists).  In a plane of two
swept parameters (x, y) these are curves.  :func:`bifurcation_curves` finds them so:

1. **Seeds**: along ``rows`` lines of the atlas at fixed y, the family of cycles in x is
   traced (:func:`~jaxgait.gait.trace_family`, the gait layer's family code, from the
   atlas's converged cycle at the start of the longest converged run of the line); its
   special points (continuation's fixed-point test functions on the multipliers, the
   model's neutral modes excluded) are the seeds.
2. **Curves**: from each seed the curve is continued in (x, y) both ways with the
   minimally augmented system ``[F(u, x; y); ψ(u, x; y)] = 0`` (``F = S(x) − x`` in the
   family's unknowns ``u``, ``ψ`` the bordered test function of a matrix singular on the
   curve): a fold by :func:`continuation.trace_fold` (``M = ∂F/∂u``), a flip with
   ``M = ∇ₓS + I`` (∇S in the full state at fixed solved parameter — the matrix whose
   eigenvalues are the stored multipliers — bordered the same way and continued by
   :func:`continuation.trace`).  A curve stops where it leaves the atlas's box.  Seeds lying
   on a curve already traced are skipped.

Cost: ψ differentiates ∇S once more (second derivatives of the stride), so the first curve
of a model compiles for a while (minutes for the running biped on 2 cores); the CLI's
``--no-bifurcations`` skips it.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import continuation

from .._status import Status
from ..gait import FamilyProblem, GaitModel, find_cycle, trace_family

KINDS = ("flip", "fold")


class BifurcationCurve(NamedTuple):
    """A traced flip or fold curve: ``kind``; the parameters' names ``x_name``, ``y_name``
    and values ``x``, ``y`` (m,) along it; ``u`` (m, n): the family unknowns (the cycle's
    free state and solved parameter) at each point."""

    kind: str
    x_name: str
    y_name: str
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray


def _set(model, params, pinned, name, value):
    """``(params, pinned)`` with ``name`` (a parameter or the pinned coordinate) = value."""
    if name == model.pinned_name:
        return params, value
    return model.set_param(params, name, value), pinned


@dataclasses.dataclass(frozen=True)
class _TwoParam:
    """``F(u, p, q, params, pinned) = S(x) − x`` with ``x_name`` = p and ``y_name`` = q (the
    family residual of :class:`~jaxgait.gait._family.FamilyProblem` in p)."""

    model: GaitModel
    x_name: str
    y_name: str

    def unpack(self, u, p, q, params, pinned):
        prm, pv = _set(self.model, params, pinned, self.y_name, q)
        return FamilyProblem(self.model, self.x_name).unpack(u, p, prm, pv)

    def __call__(self, u, p, q, params, pinned):
        return FamilyProblem(self.model, self.x_name)(u, p, *_set(self.model, params, pinned,
                                                                  self.y_name, q))


@dataclasses.dataclass(frozen=True, eq=False)
class _FlipSystem:
    """``G(U, q) = [F(u, p, q); ψ]`` with ``U = (u, p)``: ψ the bordered test function of
    ``M = ∇ₓS + I`` (singular where ∇S has the multiplier −1), as
    :func:`continuation.trace_codim1` borders its matrices."""

    f: _TwoParam
    b: object
    c: object

    def matrix(self, u, p, q, params, pinned):
        x, prm = self.f.unpack(u, p, q, params, pinned)
        jac = jax.jacfwd(lambda xx: self.f.model.stride(xx, prm)[0])(x)
        return jac + jnp.eye(x.shape[0], dtype=jac.dtype)

    def psi(self, u, p, q, params, pinned):
        m = self.matrix(u, p, q, params, pinned)
        k = m.shape[0]
        bord = jnp.block([[m, self.b[:, None]],
                          [self.c[None, :], jnp.zeros((1, 1), m.dtype)]])
        return jnp.linalg.solve(bord, jnp.zeros(k + 1, m.dtype).at[-1].set(1.0))[-1]

    def __call__(self, big_u, q, params, pinned):
        u, p = big_u[:-1], big_u[-1]
        return jnp.concatenate([self.f(u, p, q, params, pinned),
                                jnp.reshape(self.psi(u, p, q, params, pinned), (1,))])


def _trace(kind, f, u, p, q, args, box, ds, max_steps):
    (x_lo, x_hi), (y_lo, y_hi) = box
    span = x_hi - x_lo

    def inside(big_u, q_, extras):
        return bool(x_lo - 1e-9 * span <= float(big_u[-1]) <= x_hi + 1e-9 * span)

    out = []
    if kind == "flip":
        x, prm = f.unpack(jnp.asarray(u), p, q, *args)
        jac = np.asarray(jax.jacfwd(lambda xx: f.model.stride(xx, prm)[0])(x))
        left, _, right_t = np.linalg.svd(jac + np.eye(jac.shape[0]))
        g = _FlipSystem(f, jnp.asarray(left[:, -1]), jnp.asarray(right_t[-1]))
    for direction in (1, -1):
        try:  # bad options (a ValueError) end the curve as a failed trace does
            kw = dict(options=continuation.ContinuationOptions(ds=ds, max_steps=max_steps,
                                                               ds_max=4 * ds),
                      direction=direction, status_fn=inside, args=args)
            if kind == "fold":
                br = continuation.trace_fold(f, (np.asarray(u), float(p)), float(q),
                                             q_min=y_lo, q_max=y_hi, **kw)
            else:
                br = continuation.trace(g, jnp.concatenate([jnp.asarray(u),
                                                            jnp.asarray([p])]),
                                        float(q), p_min=y_lo, p_max=y_hi, **kw)
        except (continuation.ContinuationError, ValueError):
            continue
        out.append((np.asarray(br.u), np.asarray(br.p)))
    if not out:
        return None
    (u1, q1), *rest = out
    if rest:
        (u2, q2), = rest
        u1, q1 = np.concatenate([u2[::-1], u1[1:]]), np.concatenate([q2[::-1], q1[1:]])
    return u1, q1


def bifurcation_curves(model: GaitModel, params, ds, x: str | None = None,
                       y: str | None = None, *, kinds=KINDS, rows: int = 3,
                       pinned_value=None, max_steps: int = 100) -> list:
    """Flip and fold curves of ``model`` through the atlas ``ds`` (a grid sweep's Dataset,
    :func:`~jaxgait.sweep.open_sweep`) in the plane of its swept parameters ``x`` × ``y``.

    **Arguments:** ``params``: the sweep's base parameters (``pinned_value``: its pinned
    coordinate where not swept); ``kinds``: some of ``("flip", "fold")``; ``rows``: lines
    of fixed ``y`` (evenly spaced over the grid) whose families give the seeds;
    ``max_steps``: continuation steps each way along a curve.

    **Returns:** a list of :class:`BifurcationCurve` (empty if no family crosses one), for
    :func:`~jaxgait.sweep.plot_atlas`'s ``curves``.  See the module docstring for the
    method.
    """
    from ._plot import _axes_of

    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise ValueError(f"kinds must be some of {KINDS}, got {kinds!r}")
    if isinstance(rows, bool) or not isinstance(rows, int) or rows < 1:
        raise ValueError(f"rows must be a positive integer, got {rows!r}")
    x, y, sample = _axes_of(ds, x, y)
    if sample:
        raise ValueError("bifurcation_curves needs a grid sweep (families along its lines)")
    ds = ds.transpose(y, x, ...)
    xs, ys = np.asarray(ds[x].values, np.float64), np.asarray(ds[y].values, np.float64)
    box = ((xs.min(), xs.max()), (ys.min(), ys.max()))
    params = model.validate(params)
    if model.pinned is not None:
        pinned = float(model.default_pinned if pinned_value is None else pinned_value)
    else:
        pinned = 0.0
    f = _TwoParam(model, x, y)
    status = np.asarray(ds.status.values)
    state = np.asarray(ds.state.values)
    solved = (np.asarray(ds[model.solved].values) if model.solved and model.solved in ds
              else np.zeros(status.shape))
    step = 0.02 * max(box[1][1] - box[1][0], 1e-12)
    curves = []
    for i in np.unique(np.linspace(0, len(ys) - 1, rows).round().astype(int)):
        for sp in _seeds(model, params, pinned, x, y, xs, float(ys[i]), status[i], state[i],
                         solved[i]):
            if sp.kind not in kinds:
                continue
            if any(c.kind == sp.kind and _near(c, float(sp.p), float(ys[i]), box)
                   for c in curves):
                continue
            got = _trace(sp.kind, f, np.asarray(sp.u), float(sp.p), float(ys[i]),
                         (params, jnp.asarray(pinned, jnp.float64)), box, step, max_steps)
            if got is None:
                continue
            big_u, q = got
            curves.append(BifurcationCurve(sp.kind, x, y, big_u[:, -1], q, big_u[:, :-1]))
    return curves


def _longest_run(ok) -> int:
    """The first index of the longest run of True in ``ok`` (one True at least)."""
    runs, start = [], None
    for j, o in enumerate(np.append(ok, False)):
        if o and start is None:
            start = j
        elif not o and start is not None:
            runs.append((start, j - 1))
            start = None
    return max(runs, key=lambda r: r[1] - r[0])[0]


def _seeds(model, params, pinned, x, y, xs, yi, status, state, solved) -> list:
    """The special points of the family in ``x`` along the atlas's line ``y = yi``
    (``status``, ``state``, ``solved``: the line's), traced from the first point of its
    longest converged run to both ends of the box (a fold bounds a run of converged points:
    the family turns back there); empty where the line has no converged point."""
    ok = status == int(Status.OK)
    if not ok.any():
        return []
    a = _longest_run(ok)
    prm, pv = _set(model, params, pinned, y, yi)
    prm, pv = _set(model, prm, pv, x, float(xs[a]))
    st = find_cycle(model, prm, pv if model.pinned is not None else None, guess=state[a],
                    solved_guess=solved[a] if model.solved else None, progress=False)
    if int(st.status) != Status.OK:
        return []
    base, pv0 = _set(model, params, pinned, y, yi)
    special = []
    for end in (xs[-1], xs[0]):
        if end == xs[a]:
            continue
        try:
            fam = trace_family(model, x, float(xs[a]), float(end), base,
                               pinned_value=pv0 if model.pinned is not None else None,
                               start=st, max_steps=4 * len(xs))
        except (continuation.ContinuationError, ValueError):
            continue
        special += list(fam.branch.special_points)
    return special


def _near(c, px, py, box):
    sx = box[0][1] - box[0][0] or 1.0
    sy = box[1][1] - box[1][0] or 1.0
    return bool(np.min(np.hypot((c.x - px) / sx, (c.y - py) / sy)) < 0.02)
