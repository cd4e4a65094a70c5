"""Random-start surveys of a model's steady cycles (McGeer 1989 §4, Table 1).

"Another approach is simply to generate initial conditions at random.  This is perhaps naive,
but it is also unbiased, and so can reveal behaviour which might otherwise go unnoticed"
(§4).  Table 1 draws 40 initial estimates of the take-off state uniformly in boxes, runs
Newton's method (eq 5) from each, and lists the distinct solutions: the vertical bounce on a
steep hill, normal ("half-scissor", ω_sc τ0 ≈ π) running, and two long-jump cycles with
ω_sc τ0 ≈ 3π and 5π.  :func:`survey` does that for any :class:`GaitModel`:

1. ``M`` guesses ``(x, p_solved)`` drawn from ``numpy.random.default_rng(seed)`` uniformly in
   ``ranges`` (the model's :meth:`~SurveyKeys.survey_ranges`, e.g. Table 1's for the runner;
   the pinned coordinate is held at ``pinned_value``).  The draw is one ``(M, d)`` array
   filled row by row, so start ``i`` is the same for every ``M > i``: a larger survey extends
   a smaller one.
2. Newton on all of them at once through the layer's batched driver (:func:`find_cycle` with
   explicit guesses), chunk by chunk (progress bar; Ctrl-C keeps the chunks finished; with
   ``path`` every chunk is saved and a survey run again with the same definition resumes).
3. Every converged cycle (status ok, or a model's flag: a cycle that is not physical, e.g.
   the runner's negative landing impulse or swing-foot clearance) is re-strided once with the
   model's own stride map, and counts only if ``max|S(x) − x| ≤ periodicity_tol``.
4. Distinct solutions are clustered: the same gait (:meth:`~GaitKinds.classify`) and
   ``max|k_i − k_j| ≤ tol`` on the model's :meth:`~SurveyKeys.survey_key` (by default the
   state and the solved parameter; the runner drops the hop height of hopping in place, a
   continuum of fixed points), each start joining the first family (in order of increasing
   residual) whose representative is within ``tol``.

**Returns** :class:`Survey`: per start the guess, the Newton outcome, the periodicity check
and the family; per family (:class:`SurveyFamily`) the count, the representative cycle, its
gait and status in words, and the model's :meth:`~SurveyKeys.survey_outputs` (for the runner
s, τ0, ω_sc τ0/π, the landing impulse, SR).  ``save``/``load``: npz + JSON (as
:class:`jaxgait.design.DesignResult`).
"""
from __future__ import annotations

import dataclasses
import json
import math
import numbers
import os
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate
from .._compile import jit
from .._progress import progress_bar
from .._status import Status, is_fatal, is_flag, status_word
from .._validate import broadcast_params as _broadcast_params
from ._api import find_cycle
from ._model import GaitModel, hooks
from ._newton import NewtonOptions

#: default clustering tolerance on max|Δkey|: Newton stops at max|S(x) − x| < 1e-10, and the
#: same isolated cycle reached from different starts agrees to ~1e-9 or better (measured in
#: benchmarks/bench_survey.py: the largest spread inside a family), while distinct families
#: of the runner are ≥ 1e-2 apart
CLUSTER_TOL = 1e-6
#: default bound on max|S(x) − x| of a converged cycle re-strided by the model's own map
PERIODICITY_TOL = 1e-8
#: re-strides per call (a fixed lane count: one compilation)
_RESTRIDE_LANES = 8


@dataclasses.dataclass
class SurveyFamily:
    """One distinct solution of a survey.

    ``count`` starts converged to it (``members``, indices into the survey's starts);
    ``state``, ``solved``: the representative cycle (the member with the smallest residual);
    ``gait`` (index into the model's ``gait_names``) and ``gait_name``; ``status`` (code of
    the representative) and ``status_word``; ``statuses``: ``{word: count}`` over the
    members; ``outputs``: the model's survey outputs at the representative; ``spread``: the
    largest max|Δkey| of a member from the representative; ``state_min``/``state_max``: the
    range of the members' states (e.g. the hop heights of hopping in place); ``periodicity``:
    the representative's max|S(x) − x|.
    """

    count: int
    members: np.ndarray
    state: np.ndarray
    solved: float
    gait: int
    gait_name: str
    status: int
    status_word: str
    statuses: dict
    outputs: dict
    spread: float
    state_min: np.ndarray
    state_max: np.ndarray
    periodicity: float

    def as_dict(self, state_names=None) -> dict:
        names = state_names or [f"x{i}" for i in range(len(self.state))]
        return {"count": self.count, "members": self.members.tolist(),
                "state": dict(zip(names, self.state.tolist())), "solved": self.solved,
                "gait": self.gait_name, "status": self.status_word, "statuses": self.statuses,
                "outputs": self.outputs, "spread": self.spread,
                "state_min": dict(zip(names, self.state_min.tolist())),
                "state_max": dict(zip(names, self.state_max.tolist())),
                "periodicity": self.periodicity}


_ARRAYS = ("guesses", "solved_guesses", "state", "solved", "status", "gait", "residual",
           "iterations", "periodicity", "restride_status", "done")


@dataclasses.dataclass
class Survey:
    """A random-start survey (NumPy arrays; ``M`` starts, ``n`` state entries).

    Definition: ``model`` (its class name), ``state_names``, ``solved_name``,
    ``pinned_name``/``pinned_value``, ``params`` (``{name: value}``), ``seed``, ``ranges``,
    ``tol`` (clustering), ``periodicity_tol``, ``newton`` (the options, as a dict).
    Per start: ``guesses`` (M, n), ``solved_guesses`` (M,), the Newton outcome ``state``,
    ``solved`` (NaN, as the outputs, where it did not converge: only converged starts carry
    results, as :class:`~jaxgait.gait.CycleSolution`), ``status``, ``gait`` (−1: not
    converged), ``residual``, ``iterations``;
    ``periodicity`` (max|S(x) − x| re-strided; NaN if not converged), ``restride_status``;
    ``done`` (computed; false after an interruption); ``outputs`` ``{name: (M,)}`` (the
    model's survey outputs) and ``family`` (M,) (−1: in none).  ``families``: list of
    :class:`SurveyFamily`, largest first.  ``gait_names`` of the model.
    """

    model: str
    state_names: tuple
    solved_name: str | None
    pinned_name: str | None
    pinned_value: float | None
    params: dict
    seed: int
    ranges: dict
    tol: float
    periodicity_tol: float
    newton: dict
    gait_names: tuple
    guesses: np.ndarray
    solved_guesses: np.ndarray
    state: np.ndarray
    solved: np.ndarray
    status: np.ndarray
    gait: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    periodicity: np.ndarray
    restride_status: np.ndarray
    done: np.ndarray
    outputs: dict
    family: np.ndarray = None
    families: list = dataclasses.field(default_factory=list)
    keys: np.ndarray = None

    @property
    def starts(self) -> int:
        return int(self.guesses.shape[0])

    @property
    def converged(self) -> np.ndarray:
        """(M,) Newton converged (status ok or a model's flag) and the cycle re-strided
        periodic within ``periodicity_tol``."""
        st = self.status
        conv = (st == Status.OK) | np.asarray(is_flag(st))
        return conv & self.done & (self.periodicity <= self.periodicity_tol)

    def definition(self) -> dict:
        """What makes two surveys the same (for resuming)."""
        return {"model": self.model, "state_names": list(self.state_names),
                "solved_name": self.solved_name, "pinned_name": self.pinned_name,
                "pinned_value": self.pinned_value, "params": self.params, "seed": self.seed,
                "ranges": {k: list(v) for k, v in self.ranges.items()},
                "starts": self.starts, "newton": self.newton}

    def summary(self) -> dict:
        """JSON-ready: the definition, counts by status, and the families."""
        st = self.status[self.done]
        words = {}
        for c in np.unique(st):
            words[status_word(int(c))] = int(np.sum(st == c))
        return {**self.definition(), "tol": self.tol, "periodicity_tol": self.periodicity_tol,
                "done": int(self.done.sum()), "converged": int(self.converged.sum()),
                "not_periodic": int(np.sum(self.done & np.isfinite(self.periodicity)
                                           & (self.periodicity > self.periodicity_tol))),
                "statuses": words,
                "families": [f.as_dict(list(self.state_names)) for f in self.families]}

    def save(self, path: str) -> str:
        """Write ``path`` (``.npz``: the per-start arrays) and ``path`` with ``.json`` (the
        definition and the families).  **Returns** the ``.npz`` path."""
        base = path[:-4] if path.endswith(".npz") else path
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        arrays.update({f"out_{k}": v for k, v in self.outputs.items()})
        tmp = base + ".tmp.npz"
        np.savez(tmp, **arrays)
        os.replace(tmp, base + ".npz")
        meta = _jsonable(dict(self.summary(), tol=self.tol, gait_names=list(self.gait_names),
                              output_names=list(self.outputs)))
        with open(base + ".json.tmp", "w") as fh:
            json.dump(meta, fh, indent=2)
        os.replace(base + ".json.tmp", base + ".json")
        return base + ".npz"

    @classmethod
    def load(cls, path: str, model: GaitModel | None = None) -> "Survey":
        """Read a saved survey; the families are clustered again from the per-start arrays
        (with ``model``'s :meth:`~SurveyKeys.survey_key`; without it, on state and solved
        parameter)."""
        base = path[:-4] if path.endswith(".npz") else path
        with open(base + ".json") as fh:
            meta = json.load(fh)
        with np.load(base + ".npz", allow_pickle=False) as d:
            arrays = {k: d[k] for k in _ARRAYS}
            outputs = {k: d[f"out_{k}"] for k in meta["output_names"]}
        s = cls(model=meta["model"], state_names=tuple(meta["state_names"]),
                solved_name=meta["solved_name"], pinned_name=meta["pinned_name"],
                pinned_value=meta["pinned_value"], params=meta["params"], seed=meta["seed"],
                ranges={k: tuple(v) for k, v in meta["ranges"].items()}, tol=meta["tol"],
                periodicity_tol=meta["periodicity_tol"], newton=meta["newton"],
                gait_names=tuple(meta["gait_names"]), outputs=outputs, **arrays)
        return cluster(s, model)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return obj


def default_ranges(model: GaitModel, params, pinned_value=None) -> dict:
    """The survey's ranges for ``model``: its :meth:`~SurveyKeys.survey_ranges`, and for each
    unknown without one a box around the default guess, ``g ± max(|g|/2, 0.1)``."""
    names = unknown_names(model)
    given = dict(hooks(model).survey_ranges())
    missing = [n for n in names if n not in given]
    if missing:
        pv = model.default_pinned if pinned_value is None else pinned_value
        x0, s0 = model.default_guess(params, pv) if pv is not None else \
            model.default_guess(params)
        g = dict(zip(model.state_names, np.asarray(x0, np.float64).tolist()))
        if model.solved is not None:
            g[model.solved] = float(np.asarray(s0))
        for n in missing:
            w = max(abs(g[n]) / 2, 0.1)
            given[n] = (g[n] - w, g[n] + w)
    return {n: (float(given[n][0]), float(given[n][1])) for n in names}


def unknown_names(model: GaitModel) -> tuple:
    """Names of the unknowns a survey draws: the free state entries, then the solved
    parameter."""
    free = tuple(model.state_names[i] for i in model.free)
    return free + ((model.solved,) if model.solved is not None else ())


def draw_guesses(model: GaitModel, ranges: dict, starts: int, seed: int, pinned_value):
    """``(guesses (M, n), solved_guesses (M,))``: uniform in ``ranges`` from
    ``numpy.random.default_rng(seed)``, one ``(M, d)`` draw filled row by row (start ``i``
    does not depend on ``M``); the pinned entry set to ``pinned_value``."""
    names = unknown_names(model)
    lo = np.array([ranges[n][0] for n in names])
    hi = np.array([ranges[n][1] for n in names])
    u = np.random.default_rng(seed).random((starts, len(names)))
    z = lo + (hi - lo) * u
    g = np.zeros((starts, model.state_size))
    for j, i in enumerate(model.free):
        g[:, i] = z[:, j]
    if model.pinned is not None:
        g[:, model.pinned] = pinned_value
    s = z[:, -1] if model.solved is not None else np.zeros(starts)
    return g, s


def _check_ranges(model, ranges):
    names = unknown_names(model)
    unknown = [k for k in ranges if k not in names]
    if unknown:
        pinned = ([model.state_names[model.pinned]] if model.pinned is not None else [])
        extra = (f" ({pinned[0]} is pinned: set it with pinned_value)"
                 if any(k in pinned for k in unknown) else "")
        raise ValueError(f"ranges: {unknown} are not unknowns of {type(model).__name__}; "
                         f"allowed: {', '.join(names)}{extra}")
    for k, v in ranges.items():
        try:
            lo, hi = (float(a) for a in v)
        except (TypeError, ValueError):
            raise ValueError(f"ranges[{k!r}] must be a pair (low, high), got {v!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"ranges[{k!r}] must be finite with low <= high, got "
                             f"({lo:g}, {hi:g})")


def _params_dict(model, params):
    out = {}
    for n in model.param_names:
        try:
            v = np.asarray(model.get_param(params, n), np.float64)
        except (AttributeError, ValueError, TypeError):
            continue
        out[n] = v.tolist()
    return out


_RESTRIDE = {}


def _restride_fn(model):
    if model not in _RESTRIDE:
        it = hooks(model).for_iterations()

        def one(x, solved, params):
            if model.solved is not None:
                params = model.set_param(params, model.solved, solved)
            return it.stride(x, params)

        def f(xs, solved, params):
            xn, _, st = jax.vmap(one, in_axes=(0, 0, None))(xs, solved, params)
            return jnp.max(jnp.abs(xn - xs), axis=1), st

        _RESTRIDE[model] = jit(f)
    return _RESTRIDE[model]


def restride(model: GaitModel, states, solved, params):
    """``(max|S(x) − x| (K,), status (K,))`` for cycle states ``(K, n)`` with their solved
    parameter ``(K,)`` (e.g. γ) and the other parameters ``params`` (one set), by the model's
    stride map (:meth:`~LighterIterations.for_iterations`: the same next state),
    :data:`_RESTRIDE_LANES` at a time.  A fatal stride status gives NaN."""
    states = np.asarray(states, np.float64)
    solved = np.broadcast_to(np.asarray(solved, np.float64), states.shape[:1])
    k = states.shape[0]
    err, st = np.full(k, np.nan), np.zeros(k, np.int32)
    fn = _restride_fn(model)
    p = jax.tree.map(jnp.asarray, params)
    for a in range(0, k, _RESTRIDE_LANES):
        idx = np.arange(a, min(k, a + _RESTRIDE_LANES))
        pad = np.concatenate([idx, np.full(_RESTRIDE_LANES - len(idx), idx[0])])
        e, s = fn(jnp.asarray(states[pad]), jnp.asarray(solved[pad]), p)
        err[idx], st[idx] = np.asarray(e)[: len(idx)], np.asarray(s)[: len(idx)]
    err[np.asarray(is_fatal(st))] = np.nan
    return err, st


def cluster(s: Survey, model: GaitModel | None = None, tol: float | None = None) -> Survey:
    """Cluster the converged, periodic starts of ``s`` into families (in place; returns
    ``s``): module docstring, step 4.  ``tol`` defaults to ``s.tol``."""
    tol = s.tol if tol is None else float(tol)
    s.tol = tol
    conv = s.converged
    keys = np.full((s.starts, s.state.shape[1] + (s.solved_name is not None)), np.nan)
    for i in np.where(conv)[0]:
        keys[i] = (hooks(model).survey_key(s.state[i], s.solved[i], s.gait[i]) if model is not None
                   else (np.append(s.state[i], s.solved[i]) if s.solved_name is not None
                         else s.state[i]))
    order = [i for i in np.argsort(s.residual, kind="stable") if conv[i]]
    reps, members = [], []
    for i in order:
        for f, r in enumerate(reps):
            if s.gait[r] == s.gait[i] and np.nanmax(np.abs(keys[i] - keys[r])) <= tol:
                members[f].append(i)
                break
        else:
            reps.append(i)
            members.append([i])
    fam = np.full(s.starts, -1, np.int64)
    families = []
    for r, m in sorted(zip(reps, members), key=lambda t: (-len(t[1]), min(t[1]))):
        m = np.array(sorted(m))
        words = {}
        for c in s.status[m]:
            w = status_word(int(c))
            words[w] = words.get(w, 0) + 1
        g = int(s.gait[r])
        families.append(SurveyFamily(
            count=len(m), members=m, state=s.state[r].copy(), solved=float(s.solved[r]),
            gait=g, gait_name=s.gait_names[g] if 0 <= g < len(s.gait_names) else str(g),
            status=int(s.status[r]), status_word=status_word(int(s.status[r])),
            statuses=words, outputs={k: float(v[r]) for k, v in s.outputs.items()},
            spread=float(np.nanmax(np.abs(keys[m] - keys[r]))),
            state_min=s.state[m].min(axis=0), state_max=s.state[m].max(axis=0),
            periodicity=float(s.periodicity[r])))
        fam[m] = len(families) - 1
    s.family, s.families, s.keys = fam, families, keys
    return s


def _empty(model, params, pinned_value, seed, ranges, tol, periodicity_tol, newton, g, sg,
           output_names):
    m, n = g.shape
    return Survey(
        model=type(model).__name__, state_names=tuple(model.state_names),
        solved_name=model.solved, pinned_name=model.pinned_name,
        pinned_value=None if pinned_value is None else float(pinned_value),
        params=_params_dict(model, params), seed=int(seed), ranges=dict(ranges), tol=tol,
        periodicity_tol=periodicity_tol, newton=_jsonable(dataclasses.asdict(newton)),
        gait_names=tuple(hooks(model).gait_names), guesses=g, solved_guesses=sg,
        state=np.full((m, n), np.nan), solved=np.full(m, np.nan),
        status=np.full(m, int(Status.INTERRUPTED), np.int32), gait=np.full(m, -1, np.int32),
        residual=np.full(m, np.nan), iterations=np.zeros(m, np.int32),
        periodicity=np.full(m, np.nan), restride_status=np.zeros(m, np.int32),
        done=np.zeros(m, bool), outputs={k: np.full(m, np.nan) for k in output_names})


def _output_names(model, params):
    """The survey outputs' names, from an abstract evaluation of one stride."""
    x0, _ = model.default_guess(params, model.default_pinned) if model.pinned is not None \
        else model.default_guess(params)
    shape = jax.eval_shape(lambda x: model.stride(x, params)[1], jnp.asarray(x0, jnp.float64))
    zeros = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), shape)
    return tuple(hooks(model).survey_outputs(zeros, params))


def check_survey(model: GaitModel, params, pinned_value=None, *, starts: int = 40,
                 seed: int = 0, ranges: dict | None = None, tol: float = CLUSTER_TOL,
                 periodicity_tol: float = PERIODICITY_TOL,
                 newton: NewtonOptions = NewtonOptions(), batch: int = 256,
                 path: str | None = None):
    """Every refusal of :func:`survey` (same arguments), before anything is computed or
    written: the arguments, the ranges, ``path`` (its directory writable; a survey of another
    definition there).  **Returns** ``(params, pinned_value, ranges)`` as
    the survey uses them (the ranges given, as floats); raises ``TypeError``/``ValueError``
    naming the problem.  Computes nothing (not even the default guess some default ranges
    come from)."""
    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    for name, v in (("starts", starts), ("batch", batch)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or int(v) < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    for name, v in (("tol", tol), ("periodicity_tol", periodicity_tol)):
        if not (isinstance(v, numbers.Real) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    params = _validate.model_params(model, params)
    from ._api import batch_size

    if batch_size(params) is not None:
        raise ValueError("survey takes one parameter set (params must be unbatched)")
    if model.pinned is not None:
        pinned_value = float(_validate.pinned(model, model.default_pinned if pinned_value
                                              is None else pinned_value, batch=False))
    elif pinned_value is not None:
        raise ValueError(f"{type(model).__name__} has no pinned coordinate; pinned_value must "
                         "be None")
    ranges = dict(ranges or {})
    _check_ranges(model, ranges)
    ranges = {k: (float(v[0]), float(v[1])) for k, v in ranges.items()}
    if path is not None:
        base = _validate.npz_json(path, "path")
        if os.path.exists(base + ".npz") and os.path.exists(base + ".json"):
            _check_saved(model, params, pinned_value, starts, seed, ranges, tol,
                         periodicity_tol, newton, base)
    return params, pinned_value, ranges


def _check_saved(model, params, pinned_value, starts, seed, ranges, tol, periodicity_tol,
                 newton, base):
    """Refuse a saved survey of another definition at ``base``, without computing anything:
    an unknown whose range neither ``ranges`` nor the model gives (a box around the default
    guess, a computation) is compared as the saved one (``survey`` itself compares it)."""
    old = Survey.load(base)
    given = {**hooks(model).survey_ranges(), **ranges}
    full = {n: given.get(n, old.ranges.get(n, (np.nan, np.nan))) for n in unknown_names(model)}
    n = model.state_size
    new = _empty(model, params, pinned_value, seed, full, float(tol), float(periodicity_tol),
                 newton, np.zeros((int(starts), n)), np.zeros(int(starts)), ()).definition()
    if _jsonable(old.definition()) != _jsonable(new):
        raise ValueError(f"{base} holds a survey of another definition; remove it or choose "
                         "another path")


def _resume(s: Survey, path: str | None) -> None:
    """Copy into ``s`` the starts of the survey saved at ``path`` (if one is there; it must
    have ``s``'s definition, else ``ValueError``)."""
    if path is None or not os.path.exists(path if path.endswith(".npz") else path + ".npz"):
        return
    old = Survey.load(path)
    if _jsonable(old.definition()) != _jsonable(s.definition()):
        raise ValueError(f"{path} holds a survey of another definition; remove it or "
                         "choose another path")
    for k in _ARRAYS[2:]:
        getattr(s, k)[:] = getattr(old, k)
    for k in s.outputs:
        s.outputs[k][:] = old.outputs[k]


def _solve_starts(model, s: Survey, idx, params, pinned_value, *, driver, newton, chunk_size,
                  workers) -> np.ndarray:
    """Solve the starts ``idx`` of ``s`` (one :func:`find_cycle` call) and record them in
    ``s``, re-striding the converged ones; returns which of them were computed (the rest were
    interrupted)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="interrupted:")
        # one problem per guess: the parameter set given as a batch of len(idx)
        sol = find_cycle(model, _broadcast_params(params, len(idx)), pinned_value,
                         guess=s.guesses[idx],
                         solved_guess=s.solved_guesses[idx] if model.solved is not None
                         else None,
                         driver=driver, newton=newton, chunk_size=chunk_size,
                         workers=workers, progress=False)
    st = np.asarray(sol.status)
    got = st != Status.INTERRUPTED
    idx_got = idx[got]
    s.state[idx_got] = np.asarray(sol.state)[got]
    s.solved[idx_got] = np.asarray(sol.solved)[got]
    s.status[idx_got] = st[got]
    s.gait[idx_got] = np.asarray(sol.gait)[got]
    s.residual[idx_got] = np.asarray(sol.residual)[got]
    s.iterations[idx_got] = np.asarray(sol.iterations)[got]
    outs = hooks(model).survey_outputs(sol.stride, params)
    for k, v in outs.items():
        s.outputs[k][idx_got] = np.broadcast_to(np.asarray(v, np.float64), st.shape)[got]
    conv = got & ((st == Status.OK) | np.asarray(is_flag(st)))
    if conv.any():
        err, rst = restride(model, np.asarray(sol.state)[conv], np.asarray(sol.solved)[conv],
                            params)
        s.periodicity[idx[conv]] = err
        s.restride_status[idx[conv]] = rst
    s.done[idx_got] = True
    return got


def survey(model: GaitModel, params, pinned_value=None, *, starts: int = 40, seed: int = 0,
           ranges: dict | None = None, tol: float = CLUSTER_TOL,
           periodicity_tol: float = PERIODICITY_TOL, newton: NewtonOptions = NewtonOptions(),
           driver: str = "queue", chunk_size: int = 64, workers: int | None = None,
           batch: int = 256, path: str | None = None, progress: bool | None = None) -> Survey:
    """Random-start survey of ``model``'s steady cycles at one parameter set (module
    docstring; McGeer 1989 Table 1).

    **Arguments:**

    - ``model``, ``params`` (one parameter set, unbatched), ``pinned_value`` (default
      ``model.default_pinned``; e.g. θ_CT = 0.45 for Table 1).
    - ``starts``: ``M``, the number of random initial guesses; ``seed`` of the draw.
    - ``ranges``: ``{name: (low, high)}`` for some unknowns (free state entries by name, the
      solved parameter by its name); the rest from :func:`default_ranges`.
    - ``tol``: clustering tolerance on max|Δkey| (:data:`CLUSTER_TOL`);
      ``periodicity_tol``: on the re-strided max|S(x) − x| (:data:`PERIODICITY_TOL`).
    - ``newton``, ``driver``, ``chunk_size``, ``workers``: as :func:`find_cycle`.
    - ``batch``: starts per :func:`find_cycle` call (one unit of progress, saving and
      resumption).
    - ``path``: save the survey there (npz + JSON) after every batch; if a survey with the
      same definition is already there, its finished starts are kept and the rest computed
      (a survey of another definition there raises ``ValueError``).
    - ``progress``: a progress bar over the starts (default: on).

    **Returns** :class:`Survey`.  Ctrl-C stops after the call in progress; every start
    finished is kept (and saved with ``path``), the rest marked not done (status
    ``interrupted``), with a warning.
    """
    params, pinned_value, ranges = check_survey(
        model, params, pinned_value, starts=starts, seed=seed, ranges=ranges, tol=tol,
        periodicity_tol=periodicity_tol, newton=newton, batch=batch, path=path)
    full = default_ranges(model, params, pinned_value)
    full.update(ranges)
    g, sg = draw_guesses(model, full, int(starts), int(seed), pinned_value)
    s = _empty(model, params, pinned_value, seed, full, float(tol), float(periodicity_tol),
               newton, g, sg, _output_names(model, params))
    _resume(s, path)
    todo = np.where(~s.done)[0]
    show = True if progress is None else bool(progress)
    bar = progress_bar(None, desc="survey", unit="start", disable=not show, total=s.starts)
    bar.update(int(s.done.sum()))
    interrupted = False
    try:
        for a in range(0, len(todo), batch):
            got = _solve_starts(model, s, todo[a:a + batch], params, pinned_value,
                                driver=driver, newton=newton, chunk_size=chunk_size,
                                workers=workers)
            bar.update(int(got.sum()))
            if path is not None:
                cluster(s, model).save(path)
            if not got.all():
                interrupted = True
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    cluster(s, model)
    if path is not None:
        s.save(path)
    if interrupted:
        warnings.warn(f"survey interrupted: {int(s.done.sum())} of {s.starts} starts computed"
                      + (f" (saved in {path}; run it again to resume)" if path else ""),
                      stacklevel=2)
    return s
