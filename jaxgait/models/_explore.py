"""Live exploration of a registered model: re-solve its cycle warm as parameters change.

:class:`Explorer` holds a model of the registry (:func:`~jaxgait.models.get_model`), the
current parameter values and the last converged cycle.  :meth:`Explorer.update` applies a few
changes and re-solves the steady cycle (``S(x; p) − x = 0``; McGeer 1989 eq 5) by Newton from
the last converged cycle, with :func:`jaxgait.gait.solve_cycle` compiled once per model
structure (the parameters and the guess are arguments of the compiled program, never static,
so moving a slider never recompiles).  The result (:class:`ExploreResult`) carries the cycle,
its stride-to-stride eigenvalues (eq 6) and the status in words; a failed solve keeps the last
good cycle as the next warm start and reports no numbers of its own.

:class:`ExplorerView` draws what an explorer shows — the eigenvalues on the unit circle (the
point of a root locus, with the trail of the earlier updates) and the cycle (the running
biped's stick figures at take-off, landing and the next take-off; the cycle's state for other
models) — and moves it on each update by changing the artists' data only.
"""
from __future__ import annotations

import dataclasses
import math
import time

import jax
import numpy as np

from .._compile import compiler_options
from .._exported import compile_program, model_key
from .._status import status_kind, status_message, status_word
from ._registry import DEFAULT_MODEL, get_model
from ._spec import ModelSpec, Parameter

#: compiled warm-solve programs, one per (model structure, Newton options), shared by every
#: explorer of the process
_PROGRAMS: dict = {}
#: how many times each program's function was traced (a test of "no re-trace per update")
_TRACES: dict = {}


@dataclasses.dataclass(frozen=True)
class ExploreResult:
    """What one :meth:`Explorer.update` gave.

    - ``values``: the parameter values asked for (every parameter the model's spec has a
      default for, with the changes); ``pinned``: the pinned coordinate's value asked for
      (e.g. θ_CT; ``None`` where the model pins nothing);
    - ``status`` (int code), ``word`` (:func:`~jaxgait.status_word`: ``"converged"``, ``"max
      iterations"`` …), ``message`` (the sentence, with advice), ``kind`` (``"ok"``,
      ``"flag"``, ``"fatal"`` or ``"pending"``);
    - ``converged``: the numbers are a cycle's (kind ``"ok"`` or ``"flag"``);
    - ``cycle``: the :class:`~jaxgait.gait.CycleSolution` of these values (numpy leaves), or
      ``None`` after a failure — the explorer keeps its last good cycle
      (:attr:`Explorer.cycle`);
    - ``eigenvalues``: ∇S's eigenvalues of the cycle (McGeer 1989 eq 6; sorted by mode label,
      then phase), ``labels`` their mode names, ``max_magnitude`` the largest |z| of the modes
      that count (the speed mode of a conservative gait does not) — ``None`` after a failure;
    - ``solved``: the solved parameter's value, ``None`` after a failure or for a model that
      solves none; ``solved_name`` its name (e.g. ``"gamma"``; ``None`` if none);
    - ``iterations``: Newton trials; ``residual``: max|S(x) − x| of the last iterate;
      ``start``: where the Newton iteration of the result started, ``"warm"`` (the last
      converged cycle) or ``"default guess"`` (the model's, after a warm solve that failed
      or was flagged; and for the first solve); ``seconds``: wall time of the update (building the parameters, the solve, the copy to
      the host).
    """

    values: dict
    pinned: float | None
    status: int
    word: str
    message: str
    kind: str
    converged: bool
    cycle: object
    eigenvalues: np.ndarray | None
    labels: tuple | None
    max_magnitude: float | None
    solved: float | None
    solved_name: str | None
    iterations: int
    residual: float
    start: str
    seconds: float

    def summary(self) -> str:
        """One line: the status word, and the slope and largest |z| where converged."""
        if not self.converged:
            return f"{self.word} (no cycle; the last good cycle is kept)"
        parts = [self.word]
        if self.solved is not None:
            parts.append(f"{self.solved_name} = {self.solved:.6g}")
        if self.max_magnitude is not None:
            stable = "stable" if self.max_magnitude < 1 else "unstable"
            parts.append(f"max |z| = {self.max_magnitude:.4f} ({stable})")
        start = "the last cycle" if self.start == "warm" else f"the {self.start}"
        parts.append(f"{self.iterations} iterations from {start}, {1e3 * self.seconds:.0f} ms")
        return ", ".join(parts)


def _strong(tree):
    """Every leaf a numpy array, floats float64: one argument type for the compiled program
    whatever the values' Python types (on the host: a device copy per leaf would cost ~0.2 ms
    each, and the compiled program takes numpy arrays)."""
    def leaf(a):
        a = np.asarray(a)
        return a.astype(np.float64) if a.dtype.kind == "f" else a

    return jax.tree.map(leaf, tree)


def _program(model, newton, example):
    """The compiled warm solve of ``model`` (one per model structure and Newton options)."""
    from jaxgait.gait import solve_cycle

    key = (model, newton)
    if key not in _PROGRAMS:
        _TRACES.setdefault(key, 0)

        def explore_solve(x0, solved0, params):
            _TRACES[key] += 1  # runs only while tracing
            return solve_cycle(model, x0, solved0, params, newton)

        _PROGRAMS[key] = compile_program(
            explore_solve, example, compiler_options(None),
            key_parts=("models.explore", model_key(model), newton))
    return _PROGRAMS[key]


def slider_range(param: Parameter, default: float | None = None) -> tuple[float, float]:
    """A finite range for a slider of ``param`` around ``default`` (default: the
    parameter's own), inside its allowed range: a finite bound is kept (moved in by 1 % of
    the slider's width where it is exclusive); an infinite upper bound becomes ``4·default``
    (``default + 1`` for a default ≤ 0), an infinite lower one ``default − max(1,
    3|default|)``; with only the lower bound finite and a positive default the slider starts
    at ``max(lower, default/4)``.  **Returns** ``(lower, upper)``; ``ValueError`` for a
    parameter without a finite default."""
    d = param.default if default is None else default
    if d is None or not math.isfinite(d):
        raise ValueError(f"{param.name} has no finite default to centre a slider on")
    lo = param.lower if math.isfinite(param.lower) else d - max(1.0, 3 * abs(d))
    hi = param.upper if math.isfinite(param.upper) else (4 * d if d > 0 else d + 1.0)
    if math.isfinite(param.lower) and not math.isfinite(param.upper) and d > 0:
        lo = max(lo, d / 4)
    margin = 0.01 * (hi - lo)
    if lo == param.lower and not param.lower_inclusive:
        lo += margin
    if hi == param.upper and not param.upper_inclusive:
        hi -= margin
    return float(lo), float(hi)


class Explorer:
    """A registered model, its current parameters and its last converged cycle, re-solved
    warm on each :meth:`update` (for sliders in a notebook: ``notebooks/explore.ipynb``).

    **Arguments:**

    - ``model``: a registered model's name (:func:`~jaxgait.models.model_names`) or its
      :class:`~jaxgait.models.ModelSpec`; default :data:`~jaxgait.models.DEFAULT_MODEL` (the
      running biped of McGeer 1989).
    - ``values``: parameter values (``{name: value}``; the others at the spec's defaults);
      ``pinned``: the pinned coordinate's value for a model whose spec sets it by an option
      (the running biped's θ_CT), default the spec's.
    - ``newton``: :class:`~jaxgait.gait.NewtonOptions` of every solve.
    - ``fallback``: where a warm solve ends without a cycle, or on a flagged one (valid
      numbers of a cycle that is not physical: the runner's swing foot below the ground at
      take-off, the cycle with a landing impulse that a large move can jump to), solve again
      from the model's default guess and take that cycle if it is unflagged (or if it is
      flagged and the warm solve found none).  Costs a second solve on those updates only.

    The first cycle is solved cold, from the model's default guess (``ValueError`` if it does
    not converge: an explorer needs a cycle to start from).  The warm solve is compiled on
    first use (tens of seconds; from the lowered-program store in a later process when the
    compilation cache is on, :func:`jaxgait.enable_compile_cache`) and reused for every
    update whose values keep the model's structure; values that change it (the running
    biped's finite ``mu``: the friction model) compile a second program once.

    **Attributes:** ``spec``; ``values`` and ``pinned`` (the last asked for, whether they
    converged or not); ``good_values``, ``good_pinned`` and ``cycle`` (a
    :class:`~jaxgait.gait.CycleSolution` of numpy arrays: the last converged cycle, the
    warm start of the next update); ``history``: the :class:`ExploreResult` of every update,
    the first solve included; ``traces``: how many times the warm solve was traced.
    """

    def __init__(self, model: str | ModelSpec = DEFAULT_MODEL, values: dict | None = None,
                 pinned: float | None = None, *, newton=None, fallback: bool = True):
        from jaxgait.gait import NewtonOptions

        self.spec = model if isinstance(model, ModelSpec) else get_model(model)
        self.newton = NewtonOptions() if newton is None else newton
        self.fallback = bool(fallback)
        if not isinstance(self.newton, NewtonOptions):
            raise ValueError(f"newton must be a NewtonOptions, got {type(newton).__name__}")
        vals = {**self.spec.defaults(), **self._checked(dict(values or {}))}
        if pinned is not None:
            self._check_pinned_option()
        pv = self.spec.pinned_value(vals, pinned)
        built = self.spec.build(vals, pv)
        self.history: list[ExploreResult] = []
        self.values, self.pinned = vals, pv
        t0 = time.perf_counter()
        result = self._keep(_result(built.model, vals, pv, self._cold(built), "default guess",
                                    time.perf_counter() - t0))
        if not result.converged:
            raise ValueError(f"no {self.spec.title} cycle at these values from the default "
                             f"guess ({result.word}): {result.message}")

    # ------------------------------------------------------------------ checks
    def _check_pinned_option(self):
        if self.spec.pinned is None or self.spec.pinned_option is None:
            raise ValueError(f"the {self.spec.title} has no pinned option; give its pinned "
                             "coordinate (if any) among the values")

    def _checked(self, changes: dict) -> dict:
        """``changes`` with each name known and each value in its allowed range
        (``ValueError`` naming the parameter and the range)."""
        out = {}
        for name, value in changes.items():
            p = self.spec.parameter(name)  # ValueError listing the known names
            if name == self.spec.solved:
                raise ValueError(f"{name} is solved for by the cycle ({self.spec.solved_note});"
                                 " it cannot be set")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number in {p.allowed}, got "
                                 f"{value!r}") from None
            out[name] = p.check(v)
        return out

    # ------------------------------------------------------------------ what can be set
    @property
    def parameters(self) -> tuple[Parameter, ...]:
        """The parameters a slider can move: the spec's parameters with a finite default
        (not the solved one), then the pinned coordinate where an option sets it."""
        rows = tuple(p for p in self.spec.parameters if p.default is not None
                     and math.isfinite(p.default) and p.name != self.spec.solved)
        if self.spec.pinned is not None and self.spec.pinned_option is not None:
            rows += (self.spec.pinned,)
        return rows

    def slider_range(self, name: str) -> tuple[float, float]:
        """:func:`slider_range` of parameter ``name`` (``ValueError`` for an unknown one)."""
        return slider_range(self.spec.parameter(name))

    @property
    def traces(self) -> int:
        """How many times the warm solve of the current model was traced (1 after the first
        update, or 0 when it came from the lowered-program store; an update never adds
        one)."""
        model = self.spec.build(self.good_values, self.good_pinned).model
        return _TRACES.get((model, self.newton), 0)

    # ------------------------------------------------------------------ solving
    def update(self, **changes) -> ExploreResult:
        """Apply ``changes`` (``name=value``; the pinned coordinate's name too, e.g.
        ``theta_ct=0.5``) to the values asked for last and re-solve from the last converged
        cycle.

        **Returns** the :class:`ExploreResult`.  A converged cycle becomes the warm start of
        the next update; after a failure the last good cycle stays (:attr:`cycle`), the
        values asked for are kept in :attr:`values` (the next update changes them further).
        ``ValueError`` naming the parameter and its allowed range for an unknown name, a
        value outside the range or the solved parameter, before anything is solved.
        """
        t0 = time.perf_counter()
        pinned_name = None if self.spec.pinned is None else self.spec.pinned.name
        by_option = self.spec.pinned_option is not None
        pv = self.pinned
        if by_option and pinned_name in changes:
            pv = self.spec.pinned.check(_number(pinned_name, changes.pop(pinned_name),
                                                self.spec.pinned))
        vals = {**self.values, **self._checked(changes)}
        pv = self.spec.pinned_value(vals, pv if by_option else None)
        built = self.spec.build(vals, pv)
        x0 = np.array(self.cycle.state, np.float64)
        if built.model.pinned is not None:
            x0[built.model.pinned] = pv
        s0 = float(self.cycle.solved) if built.model.solved is not None else 0.0
        self.values, self.pinned = vals, pv
        sol, start = self._run(built, x0, s0), "warm"
        if status_kind(int(sol.status)) != "ok" and self.fallback:
            # no cycle, or a flagged one (e.g. the runner's swing foot below the ground:
            # another branch, reached by a large move): the model's default guess as well
            cold = self._cold(built)
            kinds = [status_kind(int(c.status)) for c in (sol, cold)]
            if kinds[1] == "ok" or (kinds[1] == "flag" and kinds[0] != "flag"):
                sol, start = cold, "default guess"
        return self._keep(_result(built.model, vals, pv, sol, start, time.perf_counter() - t0))

    def _run(self, built, x0, s0):
        """The compiled solve from ``(x0, s0)`` (a host copy of its :class:`CycleSolution`)."""
        args = _strong((np.asarray(x0, np.float64), np.float64(s0), built.params))
        return jax.device_get(_program(built.model, self.newton, args)(*args))

    def _cold(self, built):
        """The solve from the model's default guess (:func:`jaxgait.gait.default_guesses`)."""
        from jaxgait.gait import default_guesses

        x0, s0 = default_guesses(built.model, built.params, built.pinned)
        return self._run(built, x0[0], s0[0])

    def _keep(self, result: ExploreResult) -> ExploreResult:
        if result.converged:
            self.cycle, self.good_values, self.good_pinned = (result.cycle, dict(result.values),
                                                              result.pinned)
        self.history.append(result)
        return result

    def timings(self, updates: int = 20, *, name: str | None = None,
                step: float = 1e-3) -> np.ndarray:
        """Wall times (s) of ``updates`` warm updates, each moving parameter ``name``
        (default: the first slider parameter) by ``step`` × its slider range from the
        current good value, back and forth (an even number of updates ends at that value).
        For the measurement the notebook states; ``ValueError`` for fewer than one update."""
        if int(updates) < 1:
            raise ValueError(f"updates must be a positive integer, got {updates!r}")
        name = name or self.parameters[0].name
        lo, hi = self.slider_range(name)
        start = (self.good_pinned if name == getattr(self.spec.pinned, "name", None)
                 and self.spec.pinned_option is not None else self.good_values[name])
        times = []
        for k in range(updates):
            v = start + (step * (hi - lo) if k % 2 == 0 else 0.0)
            times.append(self.update(**{name: v}).seconds)
        return np.asarray(times)


def _number(name, value, param):
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in {param.allowed}, got {value!r}") from None


def _result(model, vals, pv, sol, start, seconds) -> ExploreResult:
    code = int(sol.status)
    kind = status_kind(code)
    converged = kind in ("ok", "flag") and bool(np.all(np.isfinite(sol.state)))
    names = tuple(model.mode_names)
    if converged:
        z = np.asarray(sol.modes.eigenvalues)
        labels = tuple(names[int(k)] if 0 <= int(k) < len(names) else str(int(k))
                       for k in np.asarray(sol.modes.labels))
        mag = np.where(np.asarray(sol.modes.neutral), 0.0, np.abs(z))
        solved = float(sol.solved) if model.solved is not None else None
        extras = (z, labels, float(np.max(mag)), solved)
    else:
        extras = (None, None, None, None)
    extras += (model.solved,)
    return ExploreResult(dict(vals), pv, code, status_word(code), status_message(code), kind,
                         converged, sol if converged else None, *extras,
                         int(sol.iterations), float(sol.residual), start, float(seconds))


# ---------------------------------------------------------------------- drawing
def running_poses(state, landing_state, s, tau_b):
    """The running biped's stick figures over one cycle, point feet (the foot radius ``R``
    is not drawn): ``(poses, hip_path)`` with ``poses`` three ``(stance leg, other leg)``
    pairs of ``(2, 2)`` arrays of ``(y along the ground, x up)`` points — at take-off (the
    stance foot C at y = 0, leg length 1), just before landing (the new stance foot at the
    stride length ``s``; ``landing_state``'s angles) and at the next take-off (the first,
    moved by ``s``) — and ``hip_path`` ``(k, 2)``: in flight a parabola of unit gravity
    through the take-off and landing hips over the flight time ``tau_b`` (the mass centre
    flies ballistically; the hip, moved by the swinging legs, only nearly: a sketch between
    exact ends; the slope's tilt neglected), then the stance straight to the next take-off.  Angles from the surface normal as McGeer 1989
    figure 1: the hip is at ``foot + (sin θ, cos θ)`` of the stance leg; the other leg points
    along ``(sin θ_F, cos θ_F)`` from the hip."""
    def pose(theta_c, theta_f, foot_y):
        hip = np.array([foot_y + np.sin(theta_c), np.cos(theta_c)])
        stance = np.stack([hip, [foot_y, 0.0]])
        other = np.stack([hip, hip + [np.sin(theta_f), np.cos(theta_f)]])
        return stance, other

    take = pose(state[0], state[1], 0.0)
    land = pose(landing_state[0], landing_state[1], s)
    again = pose(state[0], state[1], s)
    h0, h1, h2 = take[0][0], land[0][0], again[0][0]
    t = np.linspace(0.0, max(float(tau_b), 1e-9), 24)
    vx = (h1[1] - h0[1]) / t[-1] + t[-1] / 2
    flight = np.stack([h0[0] + (h1[0] - h0[0]) * t / t[-1], h0[1] + vx * t - t ** 2 / 2], 1)
    return (take, land, again), np.concatenate([flight, [h2]])


def _figure(size):
    """A figure on its own Agg canvas, outside pyplot (so that a notebook shows it only
    where it is displayed, and closing it is the garbage collector's business)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


class ExplorerView:
    """A figure of what an :class:`Explorer` shows, moved on each :meth:`show`: the
    eigenvalues on the unit circle (left: the current point of the root locus coloured by
    mode, the earlier updates' eigenvalues as a grey trail) and the cycle (right: the running
    biped's stick figures, :func:`running_poses`; for another model the cycle's state
    entries).  A failed update leaves the last good cycle drawn and says so in red in the
    title.  Only the artists' data change (no new axes), so a redraw costs one
    ``canvas.draw``.

    **Arguments:** ``explorer``; ``fig``: a matplotlib figure to draw in (default a new
    one, 10 × 4.5 in, on an Agg canvas outside pyplot: display it with
    ``IPython.display.display(view.figure)`` or save it); ``trail``: how many earlier updates the trail keeps.
    """

    def __init__(self, explorer: Explorer, fig=None, *, trail: int = 200):
        self.explorer, self.trail = explorer, int(trail)
        self.figure = fig if fig is not None else _figure((10, 4.5))
        self.locus_ax = self.figure.add_subplot(1, 2, 1)
        self.cycle_ax = self.figure.add_subplot(1, 2, 2)
        self._trail_points = []
        self._setup_locus()
        self._running = explorer.spec.name == "running"
        self._setup_cycle()
        self.show(explorer.history[-1], draw=False)

    def _setup_locus(self):
        ax = self.locus_ax
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
        ax.axhline(0, color="0.85", lw=0.5)
        ax.axvline(0, color="0.85", lw=0.5)
        self._trail = ax.scatter([], [], s=4, color="0.7")
        self._points = ax.scatter([], [], s=40, zorder=3)
        ax.set_aspect("equal")
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")

    def _setup_cycle(self):
        ax = self.cycle_ax
        if self._running:
            ax.axhline(0, color="k", lw=1)
            self._legs = [ax.plot([], [], color=c, lw=2)[0]
                          for _ in range(3) for c in ("tab:orange", "tab:blue")]
            (self._hip,) = ax.plot([], [], "k:", lw=1)
            ax.set_aspect("equal")
            ax.set_xlabel("along the ground [l₀]")
            ax.set_ylabel("up [l₀]")
        else:
            names = self.explorer.spec.build(self.explorer.good_values,
                                             self.explorer.good_pinned).model.state_names
            (self._state,) = ax.plot(range(len(names)), np.zeros(len(names)), "o-")
            ax.set_xticks(range(len(names)), names)
            ax.set_ylabel("cycle state")

    def _draw_cycle(self, cycle):
        if self._running:
            st = cycle.stride
            poses, hip = running_poses(np.asarray(cycle.state), np.asarray(st.landing_state),
                                       float(st.s), float(st.tau_b))
            for k, (stance, other) in enumerate(poses):
                self._legs[2 * k].set_data(stance[:, 0], stance[:, 1])
                self._legs[2 * k + 1].set_data(other[:, 0], other[:, 1])
            self._hip.set_data(hip[:, 0], hip[:, 1])
            ys = np.concatenate([a[:, 0] for p in poses for a in p])
            self.cycle_ax.set_xlim(ys.min() - 0.2, ys.max() + 0.2)
            self.cycle_ax.set_ylim(-0.1, 1.3)
        else:
            self._state.set_ydata(np.asarray(cycle.state))
            self.cycle_ax.relim()
            self.cycle_ax.autoscale_view()

    def show(self, result: ExploreResult, draw: bool = True):
        """Move the figure to ``result`` (of the explorer's last update); ``draw``: redraw
        the canvas now (``canvas.draw``; off for a caller that displays the figure itself).
        **Returns** the figure."""
        from .._plotting import MODE_COLOURS

        ex = self.explorer
        if result.converged:
            z = result.eigenvalues
            if self._trail_points:
                self._trail.set_offsets(np.concatenate(self._trail_points[-self.trail:]))
            self._trail_points.append(np.stack([z.real, z.imag], 1))
            self._points.set_offsets(np.stack([z.real, z.imag], 1))
            self._points.set_edgecolor([MODE_COLOURS.get(n, "k") for n in result.labels])
            self.locus_ax.set_title(f"∇S eigenvalues: max |z| = {result.max_magnitude:.4f}",
                                    color="k", fontsize=10)
            self._points.set_facecolor([MODE_COLOURS.get(n, "k") for n in result.labels])
        else:  # the last good cycle's eigenvalues stay, hollow: not this update's
            self._points.set_facecolor("none")
            self.locus_ax.set_title(f"no cycle: {result.word} (hollow: the last good "
                                    "cycle's)", color="tab:red", fontsize=10)
        self._draw_cycle(ex.cycle)
        asked = _values_text(ex, result)
        head = "cycle" if result.converged else f"{result.word}: last good cycle shown"
        self.cycle_ax.set_title(f"{head}\n{asked}", fontsize=8,
                                color="k" if result.converged else "tab:red")
        if draw:
            self.figure.canvas.draw()
        return self.figure


def _values_text(ex: Explorer, result: ExploreResult) -> str:
    moved = {k: v for k, v in result.values.items() if v != ex.spec.defaults().get(k)}
    if result.pinned is not None and ex.spec.pinned_option is not None:
        moved[ex.spec.pinned.name] = result.pinned
    return ", ".join(f"{k} = {v:.4g}" for k, v in moved.items()) or "the spec's defaults"


# ---------------------------------------------------------------------- widgets
@dataclasses.dataclass
class ExplorerWidgets:
    """The ipywidgets of :func:`explorer_widgets`: ``sliders`` (``{name: FloatSlider}``),
    ``status`` (an ``HTML`` line: the last update's :meth:`ExploreResult.summary`),
    ``output`` (an ``Output`` holding the figure), ``box`` (all of them, to display) and the
    ``view``; :meth:`on_change` is what each slider calls.  Setting a slider's ``value``
    (from code or by hand) runs the update."""

    explorer: Explorer
    view: ExplorerView | None
    sliders: dict
    status: object
    output: object
    box: object

    _busy: bool = dataclasses.field(default=False, init=False, repr=False)

    def on_change(self, name: str, value: float) -> ExploreResult:
        """What slider ``name`` calls when it moves to ``value``: :meth:`Explorer.update`,
        then the status line and the figure; called from code, it also moves the slider to
        ``value`` (clipped to the slider's range; no second update).  **Returns** the
        :class:`ExploreResult`."""
        result = self.explorer.update(**{name: float(value)})
        slider = self.sliders.get(name)
        if slider is not None and slider.value != float(value):
            self._busy = True
            try:
                slider.value = float(np.clip(value, slider.min, slider.max))
            finally:
                self._busy = False
        colour = "black" if result.converged else "crimson"
        self.status.value = f"<span style='color:{colour}'>{result.summary()}</span>"
        if self.view is not None:
            self.view.show(result, draw=False)
            from IPython.display import display

            with self.output:
                self.output.clear_output(wait=True)
                display(self.view.figure)
        return result


def explorer_widgets(explorer: Explorer, view: ExplorerView | None = None, *,
                     steps: int = 200) -> ExplorerWidgets:
    """Sliders for ``explorer``'s parameters (:attr:`Explorer.parameters`, each over its
    :func:`slider_range` in ``steps`` steps, at the current value), wired to
    :meth:`Explorer.update` (``continuous_update`` off: one solve per release), with a status
    line and the ``view``'s figure in an ``Output``.  Needs ``ipywidgets`` (the ``explore``
    extra).  **Returns** :class:`ExplorerWidgets`."""
    import ipywidgets as w

    sliders = {}
    for p in explorer.parameters:
        lo, hi = explorer.slider_range(p.name)
        value = (explorer.pinned if p is explorer.spec.pinned and
                 explorer.spec.pinned_option is not None else explorer.values[p.name])
        sliders[p.name] = w.FloatSlider(
            value=float(np.clip(value, lo, hi)), min=lo, max=hi, step=(hi - lo) / steps,
            description=p.symbol, tooltip=p.meaning or p.name, continuous_update=False,
            readout_format=".4g", style={"description_width": "60px"})
    status = w.HTML(explorer.history[-1].summary())
    output = w.Output()
    box = w.HBox([w.VBox(list(sliders.values()) + [status]), output])
    out = ExplorerWidgets(explorer, view, sliders, status, output, box)
    for name, s in sliders.items():
        s.observe(lambda change, name=name: None if out._busy else
                  out.on_change(name, change["new"]), names="value")
    return out
