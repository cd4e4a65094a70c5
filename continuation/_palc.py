"""Pseudo-arclength continuation: bordered Newton corrector, tangents and the driver loop."""
from __future__ import annotations

import dataclasses
import math
import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks
from ._branch import Branch
from ._events import as_test_functions, find_special_points, locate, test_value
from ._options import ContinuationOptions, resolve

#: tangent rotation limit per step: steps with ``t_new . t_old`` below this are retried at ds / 2
_COS_MIN = 0.8
#: Newton iterations at or below which the step length grows
_FAST = 4
_GROW = 1.5


class ContinuationError(RuntimeError):
    """Raised by :func:`trace` when the start point cannot be corrected onto ``F = 0``."""


@dataclasses.dataclass(frozen=True)
class Problem:
    """Hashable description of what the jitted corrector evaluates (static under ``jit``)."""

    f: Callable
    extras_fn: Callable | None
    tests: tuple
    max_newton: int


def newton_iteration(problem: Problem, x, c, b, prev_small, tol, args):
    """One bordered Newton iteration on ``[F(x) = 0; c . x = b]`` at ``x``: the Jacobian by
    ``jax.jacfwd`` (forward mode only), the solve and the convergence tests.

    **Returns** ``(x_new, jac, converged, bad, residual, small)``: converged when the residual
    at ``x`` is at most ``tol`` or the previous update was small (``prev_small``; then ``x_new
    = x`` and this evaluation only supplies the Jacobian at the returned point); ``bad`` when
    the residual, the Jacobian or ``x_new`` is not finite; ``small`` when ``max|dx| <= tol (1
    + max|x|)``.  The body of :func:`_correct_impl`'s loop, and of ``trace_batch``'s pool (one
    iteration per lane and round), so both compute the same iterates.
    """
    n1 = x.shape[0]

    def bordered(x):
        g = jnp.concatenate([problem.f(x[:-1], x[-1], *args),
                             jnp.reshape(jnp.dot(c, x) - b, (1,))])
        return g, g

    jac, g = jax.jacfwd(bordered, has_aux=True)(x)
    res = jnp.max(jnp.abs(g))
    finite = jnp.all(jnp.isfinite(g)) & jnp.all(jnp.isfinite(jac))
    # converged: the residual is small, or the previous update was small (then this
    # evaluation only supplies the Jacobian at the returned point)
    conv = finite & ((res <= tol) | prev_small)
    safe_jac = jnp.where(finite, jac, jnp.eye(n1, dtype=x.dtype))
    dx = jnp.linalg.solve(safe_jac, -jnp.where(finite, g, 0.0))
    dx = jnp.where(conv, jnp.zeros_like(dx), dx)
    x_new = x + dx
    finite = finite & jnp.all(jnp.isfinite(x_new))
    small = jnp.max(jnp.abs(dx)) <= tol * (1.0 + jnp.max(jnp.abs(x)))
    return x_new, jac, conv & finite, jnp.logical_not(finite), res, small


def finish_point(problem: Problem, x, jac, k, conv, res, t_ref, use_svd, args) -> dict:
    """The corrector's output at its last iterate ``x`` (``jac``: the last Jacobian of
    :func:`newton_iteration`, ``k`` iterations, ``conv``/``res`` its last tests): the tangent,
    the extras and the test values.

    The tangent is the bordered solution of ``[F_x; t_ref^T] tau = e_last`` (so
    ``tau . t_ref > 0``) or, where ``use_svd`` (a traced bool), the SVD null vector of ``F_x``
    oriented by ``t_ref``.  Both are computed (an (n+1)-square solve and SVD: cheap next to
    the Jacobian) and one is selected, so that the start and the steps of a branch run *one*
    compiled program.
    """
    n1 = x.shape[0]
    jf = jac[:-1]
    ok_jf = jnp.all(jnp.isfinite(jf))
    _, _, vt = jnp.linalg.svd(jnp.where(ok_jf, jf, 0.0), full_matrices=True)
    tau_svd = vt[-1]
    sgn = jnp.sign(jnp.dot(tau_svd, t_ref))
    tau_svd = tau_svd * jnp.where(sgn == 0, 1.0, sgn)
    m = jnp.concatenate([jf, t_ref[None, :]], axis=0)
    e = jnp.zeros((n1,), x.dtype).at[-1].set(1.0)
    tau = jnp.linalg.solve(m, e)
    tau = tau / jnp.linalg.norm(tau)
    tau = jnp.where(use_svd, jnp.where(ok_jf, tau_svd, jnp.nan), tau)
    u, p = x[:-1], x[-1]
    if problem.extras_fn is None:
        extras = None
    elif hasattr(problem.extras_fn, "from_jacobian"):
        extras = problem.extras_fn.from_jacobian(u, p, jf, *args)
    else:
        extras = problem.extras_fn(u, p, *args)
    tests = {
        name: jnp.reshape(jnp.real(jnp.asarray(tf.fn(u, p, extras, *args))), ()).astype(x.dtype)
        for name, tf in problem.tests
    }
    return {
        "x": x,
        "t": tau,
        "converged": conv & jnp.all(jnp.isfinite(tau)),
        "iterations": k,
        "residual": res,
        "extras": extras,
        "tests": tests,
    }


def _correct_impl(problem: Problem, x0, c, b, t_ref, tol, bargs, sargs, use_svd):
    """Newton on ``[F(x) = 0; c . x = b]`` from ``x0`` (:func:`newton_iteration` in a
    ``lax.while_loop``: at most ``max_newton`` iterations, until converged or not finite),
    then :func:`finish_point` (tangent, extras and test values)."""
    args = tuple(bargs) + tuple(sargs)
    n1 = x0.shape[0]

    def cond(carry):
        _, _, k, conv, bad, _, _ = carry
        return (k < problem.max_newton) & jnp.logical_not(conv) & jnp.logical_not(bad)

    def body(carry):
        x, _, k, _, _, _, prev_small = carry
        x_new, jac, conv, bad, res, small = newton_iteration(problem, x, c, b, prev_small,
                                                             tol, args)
        return x_new, jac, k + 1, conv, bad, res, small

    init = (
        x0,
        jnp.zeros((n1, n1), x0.dtype),
        jnp.asarray(0, jnp.int32),
        jnp.asarray(False),
        jnp.asarray(False),
        jnp.asarray(jnp.inf, x0.dtype),
        jnp.asarray(False),
    )
    x, jac, k, conv, _, res, _ = jax.lax.while_loop(cond, body, init)
    return finish_point(problem, x, jac, k, conv, res, t_ref, use_svd, args)


@functools.lru_cache(maxsize=128)
def _jitted_corrector(problem: Problem, batched: bool) -> Callable:
    impl = functools.partial(_correct_impl, problem)
    if batched:
        impl = jax.vmap(impl, in_axes=(0, 0, 0, 0, None, 0, None, None))
    return jit_program(problem, impl, "corrector", batched)


def jit_program(problem: Problem, fn: Callable, name: str, batched: bool) -> Callable:
    """``jax.jit(fn)`` for one of `problem`'s programs, compiled as its residual asks.

    A residual may say how the programs around it are compiled (the continuation layer knows
    nothing else of it):

    - ``f.jit_program(fn, name, problem, batched)``: returns the callable to use instead of
      ``jax.jit(fn)`` (same arguments, same results; e.g. jaxgait's, which keeps lowered
      programs on disk so that a warm process skips tracing them);
    - else ``f.compiler_options(batched)``: the ``compiler_options`` of ``jax.jit`` (or None;
      e.g. jaxgait's cheaper-to-compile options).

    ``name`` says which program (``"corrector"``): with ``problem`` and ``batched`` it
    determines ``fn``.
    """
    hook = getattr(problem.f, "jit_program", None)
    if callable(hook):
        return hook(fn, name, problem, batched)
    options = getattr(problem.f, "compiler_options", None)
    return jax.jit(fn, compiler_options=options(batched) if callable(options) else None)


def corrector(problem: Problem, use_svd: bool, batched: bool = False) -> Callable:
    """The jitted corrector for `problem` (cached: compiled once per problem and shapes; the
    start's SVD tangent and the steps' bordered tangent share it, ``use_svd`` is traced).

    **Returns:** ``fn(x0, c, b, t_ref, tol, bargs, sargs) -> dict`` (vmapped over the leading
    axis of ``x0, c, b, t_ref, bargs`` when `batched`).
    """
    fn = _jitted_corrector(problem, bool(batched))
    flag = np.bool_(use_svd)
    return functools.partial(_with_flag, fn, flag)


def _with_flag(fn, flag, x0, c, b, t_ref, tol, bargs, sargs):
    return fn(x0, c, b, t_ref, tol, bargs, sargs, flag)


def to_host(out: dict) -> dict:
    """Fetch a corrector output to numpy."""
    return jax.device_get(out)


def index_out(out: dict, i: int) -> dict:
    """Branch `i` of a batched (host) corrector output."""
    return jax.tree_util.tree_map(lambda a: a[i], out)


@dataclasses.dataclass(frozen=True)
class Settings:
    """Validated driver settings."""

    ds: float
    ds_min: float
    ds_max: float
    max_steps: int
    p_min: float
    p_max: float
    newton_tol: float
    locate_tol: float


def validate(f, u0, p0, args, *, options: ContinuationOptions, p_min, p_max, direction,
             status_fn, callback, u0_name="u0", p0_name="p0"):
    """Check the :func:`trace` inputs (``options`` checked at its construction);
    **returns** ``(u0, p0, Settings, direction)``."""
    if not callable(f):
        raise ValueError(f"f must be callable f(u, p) -> array of shape (n,), got {f!r}")
    u0 = _checks.vector(u0_name, u0)
    p0 = _checks.finite_float(p0_name, p0)
    ds = _checks.positive_float("ds", options.ds)
    max_steps = _checks.positive_int("max_steps", options.max_steps)
    lo, hi = _checks.bounds(p_min, p_max, p0, names=("p_min", "p_max", p0_name))
    direction = _checks.direction(direction)
    ds_min, ds_max = _checks.step_limits(ds, options.ds_min, options.ds_max)
    newton_tol = _checks.positive_float("newton_tol", options.newton_tol)
    locate_tol = _checks.positive_float("locate_tol", options.locate_tol)
    if status_fn is not None and not callable(status_fn):
        raise ValueError(
            f"status_fn must be callable status_fn(u, p, extras) -> bool, got {status_fn!r}"
        )
    if callback is not None and not callable(callback):
        raise ValueError(f"callback must be callable callback(branch), got {callback!r}")
    # a residual may state the shape of its value (``f.output_shape(u, p, *args)``, e.g. one
    # built by a library whose equations are square by construction): no trace of ``f`` for
    # the check, which otherwise costs a warm process, whose programs are stored, a stride's
    # tracing
    shape_fn = getattr(f, "output_shape", None)
    try:
        shape = (shape_fn(u0, p0, *args) if callable(shape_fn) else
                 jax.eval_shape(lambda u, p: f(u, p, *args), u0, jnp.asarray(p0)))
    except Exception as exc:  # noqa: BLE001 - report any tracing failure as bad input
        raise ValueError(f"f could not be evaluated at ({u0_name}, {p0_name}): {exc}") from exc
    if getattr(shape, "shape", None) != u0.shape:
        raise ValueError(
            f"f(u, p) must return an array of the same shape as {u0_name} {u0.shape}, got "
            f"{getattr(shape, 'shape', shape)}"
        )
    settings = Settings(ds, ds_min, ds_max, max_steps, lo, hi, newton_tol, locate_tol)
    return u0, p0, settings, direction


class _RangeBar:
    """A tqdm bar for one trace.  With a finite window bound ahead of the start (in the
    initial direction) it counts the share of the parameter range from ``p0`` to that bound
    reached so far (in %, the furthest point: a branch that folds back does not lose
    ground); otherwise it counts accepted steps out of ``max_steps``."""

    def __init__(self, settings: Settings, p0: float, direction: int):
        from tqdm.auto import tqdm

        bound = settings.p_max if direction > 0 else settings.p_min
        self.p0, self.span = p0, abs(bound - p0)
        self.by_range = math.isfinite(bound) and self.span > 0
        self.reached = 0.0
        if self.by_range:
            self.bar = tqdm(total=100.0, desc=f"continuation to p = {bound:.6g}", unit="%",
                            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} % [{elapsed}<"
                                       "{remaining}{postfix}]")
        else:
            self.bar = tqdm(total=settings.max_steps, desc="continuation", unit="step")
        self.direction = direction

    def update(self, p: float, ds: float, points: int):
        if self.by_range:
            share = min(100.0, 100.0 * max(0.0, self.direction * (p - self.p0)) / self.span)
            if share > self.reached:
                self.bar.update(share - self.reached)
                self.reached = share
            self.bar.set_postfix(p=f"{p:.6g}", ds=f"{ds:.3g}", points=points)
        else:
            self.bar.update(1)
            self.bar.set_postfix(p=f"{p:.6g}", ds=f"{ds:.3g}")

    def close(self):
        self.bar.close()


@dataclasses.dataclass
class _Point:
    out: dict  # host corrector output at this point
    ds: float


class Tracer:
    """One branch's continuation as an object on the ``init / step / terminate`` pattern:
    :meth:`init` corrects the start, each :meth:`step` is one predictor–corrector–accept or
    refuse–event step, :meth:`terminate` returns the :class:`Branch`.  :func:`trace` is the
    loop ``while not tracer.done: tracer.step()``.

    The step is split as :meth:`proposal` (the corrector's inputs) and :meth:`consume` (its
    output), so that ``trace_batch`` (many branches, their correctors on a work pool of Newton
    iterations) takes exactly the decisions :func:`trace` takes.
    """

    def __init__(self, first: dict, settings: Settings, tests: tuple, point_fn: Callable,
                 status_fn: Callable | None, regime_fn: Callable | None = None):
        self.regime_fn = regime_fn
        self.settings = settings
        self.tests = tests
        self.point_fn = point_fn  # (x0, c, b, t_ref) -> host output (unbatched corrector)
        self.status_fn = status_fn
        self.points = [_Point(first, 0.0)]
        self.specials: list = []
        self.ds = settings.ds
        self.steps = 0
        self.done = False
        self.stop_reason = ""
        self.message = ""

    @classmethod
    def init(cls, problem: Problem, u0: np.ndarray, p0: float, settings: Settings,
             direction: int, *, args: tuple = (), status_fn: Callable | None = None,
             regime_fn: Callable | None = None) -> "Tracer":
        """The tracer of one branch from checked inputs (:func:`validate`): `u0` corrected
        by Newton at fixed `p0` (the SVD tangent oriented by `direction`).

        Raises :class:`ContinuationError` if the start does not converge, ``ValueError`` if
        `regime_fn` is not callable or `status_fn` rejects the corrected start."""
        tol = np.float64(settings.newton_tol)
        start_fn = corrector(problem, True)
        point_fn = functools.partial(_point, corrector(problem, False), tol, tuple(args))
        first = to_host(start_fn(*start_inputs(u0, p0, direction), tol, (), tuple(args)))
        if not bool(first["converged"]):
            raise ContinuationError(
                f"could not correct u0 onto f(u, p0) = 0 at p0={p0!r}: Newton did not converge "
                f"in max_newton={problem.max_newton} iterations (last residual "
                f"{float(first['residual'])!r}); give a better u0 or raise max_newton/newton_tol"
            )
        if regime_fn is not None and not callable(regime_fn):
            raise ValueError(
                f"regime_fn must be callable regime_fn(u, p, extras), got {regime_fn!r}")
        tracer = cls(first, settings, problem.tests, point_fn, status_fn, regime_fn)
        if not tracer._ok(first):
            raise ValueError("status_fn rejects the corrected start point (u0, p0)")
        return tracer

    def step(self) -> bool:
        """One step: predictor, corrector (the unbatched one), accept or refuse (halving the
        step), special points and stop rules; **returns** True if the step was accepted."""
        return self.consume(self.point_fn(*self.proposal()))

    def terminate(self) -> Branch:
        """The :class:`Branch` so far (the stop reason that of :meth:`stop`, if any)."""
        return self.branch()

    # --- proposals -------------------------------------------------------------------------
    def proposal(self):
        """**Returns:** ``(x_pred, c, b, t_ref)`` for the next corrector call."""
        last = self.points[-1].out
        x, t = np.asarray(last["x"]), np.asarray(last["t"])
        x_pred = x + self.ds * t
        return x_pred, t, np.float64(np.dot(t, x_pred)), t

    def _along(self, s: float, guess: np.ndarray | None = None) -> dict:
        """Corrected point on the hyperplane ``t_k . (x - x_k) = s`` (from `guess` if given)."""
        last = self.points[-1].out
        x, t = np.asarray(last["x"]), np.asarray(last["t"])
        x_pred = x + s * t
        x0 = x_pred if guess is None else np.asarray(guess, dtype=np.float64)
        return self.point_fn(x0, t, np.float64(np.dot(t, x_pred)), t)

    def stop(self, reason: str, message: str = "") -> None:
        self.done = True
        self.stop_reason = reason
        self.message = message

    def _ok(self, out: dict) -> bool:
        if self.status_fn is None:
            return True
        x = np.asarray(out["x"])
        return bool(self.status_fn(x[:-1], x[-1], out["extras"]))

    def _regime(self, out: dict):
        x = np.asarray(out["x"])
        return self.regime_fn(x[:-1], x[-1], out["extras"])

    def _natural_restart(self) -> dict:
        """Corrector at fixed ``p`` (natural parameter) at the predicted point: across a kink
        of a piecewise-smooth branch the pseudo-arclength hyperplane of the old tangent can
        miss the new piece, a fixed-``p`` Newton from the prediction lands on it."""
        last = self.points[-1].out
        x, t = np.asarray(last["x"]), np.asarray(last["t"])
        x_pred = x + self.ds * t
        e = np.zeros_like(x_pred)
        e[-1] = 1.0
        return self.point_fn(x_pred, e, np.float64(x_pred[-1]), t)

    def _locate_regime_change(self, last: dict, out: dict, index: int):
        """Bisection between two points of different regimes on hyperplanes normal to their
        chord (the tangent's hyperplanes are not monotone across a sharp kink: one of them can
        cut both pieces).  **Returns** ``(SpecialPoint, o_hi)``: a point of kind
        ``"regime_change"`` at the last corrected point of the old regime, ``bracket`` (distance
        along the chord) from ``o_hi``, the nearest corrected point past the switch (``out`` if
        none converged closer)."""
        from ._branch import SpecialPoint

        st = self.settings
        x0, x1 = np.asarray(last["x"]), np.asarray(out["x"])
        chord = x1 - x0
        length = float(np.linalg.norm(chord))
        c = chord / length
        ra = self._regime(last)
        lo, hi = 0.0, length
        o_lo, o_hi = last, out
        for _ in range(60):
            if hi - lo <= st.locate_tol:
                break
            mid = 0.5 * (lo + hi)
            guess = x0 + mid * c
            o = self.point_fn(guess, c, np.float64(np.dot(c, guess)), np.asarray(last["t"]))
            if bool(o["converged"]) and self._regime(o) == ra:
                lo, o_lo = mid, o
            else:
                hi = mid
                if bool(o["converged"]):
                    o_hi = o
        x = np.asarray(o_lo["x"])
        extras = o_lo["extras"]
        if extras is None or isinstance(extras, dict):
            extras = dict(extras or {}, regime_from=ra, regime_to=self._regime(o_hi))
        sp = SpecialPoint(kind="regime_change", p=float(x[-1]), u=x[:-1].copy(), index=index,
                          test_value=0.0, extras=extras, tangent=np.asarray(o_lo["t"]),
                          bracket=hi - lo)
        return sp, o_hi

    def _locate_regime_changes(self, last: dict, out: dict, index: int) -> list:
        """Every regime change inside one step, in order (several can lie within one step:
        each located switch is followed by a search from the first point past it)."""
        found = []
        start = last
        for _ in range(8):
            sp, o_hi = self._locate_regime_change(start, out, index)
            found.append(sp)
            if o_hi is out or self._regime(o_hi) == self._regime(out):
                break
            start = o_hi
        return found

    # --- consume ---------------------------------------------------------------------------
    def consume(self, out: dict) -> bool:
        """Advance with the corrector output of :meth:`proposal`; **returns** True if accepted."""
        st = self.settings
        last = self.points[-1].out
        t_old = np.asarray(last["t"])
        converged = bool(out["converged"])
        if not converged and self.regime_fn is not None:
            restart = self._natural_restart()
            if bool(restart["converged"]) and self._regime(restart) != self._regime(last):
                out, converged = restart, True
        cos = float(np.dot(np.asarray(out["t"]), t_old)) if converged else -1.0
        # a kink where the regime changes turns the tangent by design: step across it
        kink = (converged and self.regime_fn is not None
                and self._regime(out) != self._regime(last))
        if not converged or (cos < _COS_MIN and self.ds * 0.5 >= st.ds_min and not kink):
            self.ds *= 0.5
            if self.ds < st.ds_min:
                why = "did not converge" if not converged else "turned too sharply"
                self.stop(
                    "corrector_failed",
                    f"corrector {why} at p={float(np.asarray(last['x'])[-1])!r} with ds below "
                    f"ds_min={st.ds_min!r} (last residual {float(out['residual'])!r})",
                )
            return False
        ds_used = self.ds
        x_new = np.asarray(out["x"])
        p_new = float(x_new[-1])
        crossed = p_new > st.p_max or p_new < st.p_min
        index = len(self.points) - 1
        if crossed:
            bound = st.p_max if p_new > st.p_max else st.p_min
            reason = "p_max" if p_new > st.p_max else "p_min"
            specials = [
                sp for sp in find_special_points(self._along, last, out, ds_used, index,
                                                 self.tests, st.locate_tol)
                if st.p_min <= sp.p <= st.p_max
            ]
            final, s_final = self._bound_point(bound, last, out, ds_used)
            if not self._ok(final):
                self.specials.extend(sp for sp in specials if self._ok_sp(sp))
                self.stop("left_domain", f"status_fn rejected the point at the bound p={bound!r}")
                return False
            self.points.append(_Point(final, s_final))
            self.specials.extend(specials)
            self.steps += 1
            self.stop(reason, f"reached {reason}={bound!r}")
            return True
        if not self._ok(out):
            self.stop("left_domain", f"status_fn rejected the point at p={p_new!r}")
            return False
        specials = find_special_points(self._along, last, out, ds_used, index, self.tests,
                                       st.locate_tol)
        if kink:
            changes = self._locate_regime_changes(last, out, index)
            specials.extend(changes)
            sp = changes[-1]
            # the tangent of the new piece was oriented by the old one; across a kink that can
            # point back: orient it away from the switch (the chord switch → new point)
            chord = np.asarray(out["x"]) - np.concatenate([sp.u, [sp.p]])
            if float(np.dot(np.asarray(out["t"]), chord)) < 0:
                out = dict(out, t=-np.asarray(out["t"]))
        self.points.append(_Point(out, ds_used))
        self.specials.extend(sp for sp in specials if self._ok_sp(sp))
        self.steps += 1
        if int(out["iterations"]) <= _FAST:
            self.ds = min(self.ds * _GROW, st.ds_max)
        if self.steps >= st.max_steps:
            self.stop("max_steps", f"max_steps={st.max_steps} steps taken")
        return True

    def _ok_sp(self, sp) -> bool:
        if self.status_fn is None:
            return True
        return bool(self.status_fn(sp.u, sp.p, sp.extras))

    def _bound_point(self, bound: float, last: dict, out: dict, ds_used: float):
        """The branch point at ``p = bound`` inside the last step (located along the branch,
        then polished at fixed ``p``)."""
        st = self.settings
        o, s, _ = locate(self._along, "bound", last, out, ds_used,
                         lambda o: float(np.asarray(o["x"])[-1]) - bound, st.locate_tol)
        x_g = np.asarray(o["x"]).copy()
        x_g[-1] = bound
        n1 = x_g.shape[0]
        e = np.zeros(n1)
        e[-1] = 1.0
        polished = self.point_fn(x_g, e, np.float64(bound), np.asarray(o["t"]))
        x_prev = np.asarray(o["x"])
        if bool(polished["converged"]) and np.linalg.norm(np.asarray(polished["x"]) - x_prev) <= (
            10.0 * st.locate_tol + 1e-6 * (1.0 + np.linalg.norm(x_prev))
        ):
            return polished, s
        return o, s

    # --- result ----------------------------------------------------------------------------
    def branch(self) -> Branch:
        """The :class:`Branch` of the points accepted so far."""
        pts = list(self.points)
        xs = np.stack([np.asarray(pt.out["x"]) for pt in pts])
        extras0 = pts[0].out["extras"]
        extras = None
        if extras0 is not None:
            extras = jax.tree_util.tree_map(
                lambda *leaves: np.stack([np.asarray(v) for v in leaves]),
                *[pt.out["extras"] for pt in pts],
            )
        names = ["fold"] + [name for name, _ in self.tests]
        tv = {name: np.array([test_value(pt.out, name) for pt in pts]) for name in names}
        return Branch(
            u=xs[:, :-1],
            p=xs[:, -1],
            tangents=np.stack([np.asarray(pt.out["t"]) for pt in pts]),
            ds=np.array([pt.ds for pt in pts], dtype=np.float64),
            newton_iterations=np.array([int(pt.out["iterations"]) for pt in pts], dtype=np.int64),
            extras=extras,
            test_values=tv,
            special_points=list(self.specials),
            stop_reason=self.stop_reason,
            message=self.message,
        )


def start_inputs(u0: np.ndarray, p0: float, direction: int):
    """Corrector inputs for the start: Newton at fixed ``p0``, tangent oriented by `direction`."""
    x0 = np.concatenate([u0, [p0]])
    e = np.zeros_like(x0)
    e[-1] = 1.0
    return x0, e, np.float64(p0), direction * e


def trace(
    f: Callable,
    u0,
    p0,
    *,
    p_min: float,
    p_max: float,
    direction: int = 1,
    options: ContinuationOptions | None = None,
    extras_fn: Callable | None = None,
    test_functions: dict | None = None,
    status_fn: Callable | None = None,
    callback: Callable | None = None,
    args: tuple = (),
    regime_fn: Callable | None = None,
    **deprecated,
) -> Branch:
    """Trace the solution branch of ``f(u, p) = 0`` by pseudo-arclength continuation.

    Tangent predictor, Newton corrector on ``[f(u, p) = 0; t . (x - x_pred) = 0]``, Jacobians by
    ``jax.jacfwd`` (so `f` may contain ``lax.while_loop``).  Tangents are oriented consistently
    along the branch, which therefore passes through folds.  The step grows by 1.5 when Newton
    converges in <= 4 Jacobian evaluations and halves on failure (non-convergence, non-finite
    residuals, or a tangent turning by more than ~37 degrees).  Every sign change of a test
    function between two points is located along the branch by regula falsi (Illinois) on the
    arclength, re-correcting each trial point: a :class:`SpecialPoint` is within its ``bracket``
    (<= `locate_tol` unless the corrector failed close to the point, e.g. at a singular branch
    point) in arclength of the sign change, and solves ``f = 0`` to the corrector tolerance.

    **Arguments:**

    - `f`: ``f(u, p, *args) -> (n,)`` JAX function, ``u`` of shape ``(n,)``, ``p`` a scalar.
    - `u0`, `p0`: start point; `u0` is first corrected by Newton at fixed ``p0``.
    - `p_min`, `p_max`: parameter window (``p_min < p_max``, ``inf`` allowed); on crossing one,
      the branch ends with a point exactly at the bound.
    - `direction`: ``+1``/``-1``, initial direction of ``p``.
    - `options`: a :class:`ContinuationOptions` — the initial step ``ds`` and its bounds
      ``ds_min``/``ds_max``, ``max_steps``, the corrector's ``newton_tol`` and ``max_newton``
      (the Jacobian, tangent and extras are always evaluated at the returned point),
      ``locate_tol``, ``progress``.  Its fields given as keywords (``ds=0.1,
      max_steps=50``, the signature before :class:`ContinuationOptions`) still work for one
      release, with a ``DeprecationWarning``; a field given both ways is a ``ValueError``.
    - `extras_fn`: ``extras_fn(u, p, *args) -> pytree`` stored per point (e.g. multipliers).
    - `test_functions`: ``{name: fn(u, p, extras, *args) -> scalar}`` or
      :class:`TestFunction`; sign changes give special points of kind ``name``.  The fold test
      (``p``-component of the tangent, kind ``"fold"``) is always monitored.
    - `status_fn`: host-side ``status_fn(u, p, extras) -> bool``; ``False`` stops the branch
      with ``"left_domain"`` (the rejected point is not stored).
    - `callback`: ``callback(branch_so_far)`` after every accepted step (e.g. checkpointing).
    - `args`: extra positional arguments passed to `f`, `extras_fn` and test functions.
    - `regime_fn`: for piecewise-smooth problems (e.g. a hybrid system whose sequence of
      phases changes along the branch): host-side ``regime_fn(u, p, extras) -> label`` (any
      value comparable with ``==``).  Where the label changes between two points the
      branch may have a kink: the step is taken across it even if the tangent turns sharply,
      a corrector failure is retried once at fixed ``p`` from the prediction (which lands on
      the new piece), and the switch is located by bisection on the arclength and reported
      as a special point of kind ``"regime_change"`` (its ``extras``: those of the point,
      with ``regime_from`` and ``regime_to`` added when they are a dict or ``None``).

    **Returns:** a :class:`Branch`; ``stop_reason`` is ``"p_max"``, ``"p_min"``, ``"max_steps"``,
    ``"corrector_failed"``, ``"left_domain"`` or ``"interrupted"`` (Ctrl-C returns the branch so
    far).  Raises ``ValueError`` on bad input and :class:`ContinuationError` if `u0` cannot be
    corrected at `p0`.
    """
    options = resolve(options, deprecated, "trace")
    u0, p0, settings, direction = validate(
        f, u0, p0, tuple(args), options=options, p_min=p_min, p_max=p_max, direction=direction,
        status_fn=status_fn, callback=callback,
    )
    problem = Problem(f, extras_fn, as_test_functions(test_functions), int(options.max_newton))
    tracer = Tracer.init(problem, u0, p0, settings, direction, args=tuple(args),
                         status_fn=status_fn, regime_fn=regime_fn)
    return drive(tracer, callback, options.progress, direction)


def _point(step_fn: Callable, tol, args: tuple, x0, c, b, t_ref) -> dict:
    """The unbatched corrector from ``(x0, c, b, t_ref)``, on the host."""
    return to_host(step_fn(x0, c, b, t_ref, tol, (), args))


def drive(tracer: Tracer, callback: Callable | None, progress: bool, direction: int) -> Branch:
    """:meth:`Tracer.step` until the tracer is done, with a progress bar (`progress`) and
    ``callback(branch_so_far)`` after every accepted step; Ctrl-C stops the branch with
    ``"interrupted"``.  **Returns** :meth:`Tracer.terminate`."""
    bar = None
    if progress:
        bar = _RangeBar(tracer.settings, float(tracer.points[0].out["x"][-1]), direction)
    try:
        while not tracer.done:
            if tracer.step():
                if bar is not None:
                    bar.update(float(tracer.points[-1].out["x"][-1]), tracer.ds,
                               len(tracer.points))
                if callback is not None:
                    callback(tracer.branch())
    except KeyboardInterrupt:
        tracer.stop("interrupted", "interrupted by KeyboardInterrupt")
    finally:
        if bar is not None:
            bar.close()
    return tracer.terminate()
