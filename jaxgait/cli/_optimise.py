"""``jaxgait optimise``: gradient-based design through the steady cycle (any registered
model: its quantities are its spec's, :func:`jaxgait.models.quantities`), on
:func:`jaxgait.design.optimise`, with the best design verified independently
(:func:`jaxgait.design.verify`: re-solved from the default guess, and a nonlinear simulation
whose decay rate is compared with the predicted max |z|).

The problem comes from flags or from a small TOML/JSON file (``--spec``; the same keys as the
flags, see :data:`SPEC_KEYS`), flags overriding the file::

    model = "walking"
    minimise = "soft_radius"          # or maximise = "..."
    starts = 8
    steps = 40
    seed = 0
    [bounds]
    alpha0 = [0.2, 0.4]
    r_gyr = [0.1, 0.4]
    [set]
    m_H = 0.5
    [equal]
    gamma = 0.05
    [at_most]
    soft_radius = 0.95
    [at_least]
    # impulse = 0.0                   (running)
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys

import numpy as np

from ._common import (UsageError, add_pinned_options, check_out_files, jsonable, one_line,
                      option_dest, pinned_options, print_lines, spec_of, working)

#: top-level keys of a ``--spec`` file (tables: bounds, set, equal, at_most, at_least), and
#: the registered models' pinned options (:func:`spec_keys`)
SPEC_KEYS = ("model", "minimise", "maximise", "bounds", "set", "equal", "at_most", "at_least",
             "starts", "steps", "seed", "learning_rate", "rho", "multiplier_every", "strides")
_DEFAULTS = dict(starts=16, steps=100, seed=0, learning_rate=0.05, rho=10.0,
                 multiplier_every=10, strides=200)


def spec_keys() -> tuple:
    """Every key a ``--spec`` file takes: :data:`SPEC_KEYS` and the pinned options' names."""
    return SPEC_KEYS + tuple(option_dest(o) for o in pinned_options())


def _model_quantities() -> str:
    from jaxgait.models import get_model, model_names

    return "; ".join(f"{n}: {', '.join(get_model(n).quantities)}" for n in model_names()
                     if get_model(n).quantities)
_SMOOTH_NOTE = ("soft_radius: the smooth upper bound ‖A^32‖_F^(1/32) of max |z| "
                "(jaxgait.design.soft_spectral_radius), for losses; max_abs_z: the true one "
                "(not smooth where the largest eigenvalue changes)")


def add_parser(sub, fmt):
    """Register ``jaxgait optimise`` on ``sub``."""
    op = sub.add_parser(
        "optimise", help="gradient-based design through the steady cycle, with the best "
        "design verified independently",
        description="Minimise (or maximise) a cycle quantity over a box of design variables "
        "(model parameters, its pinned coordinate) subject to equality and inequality "
        "constraints, "
        "by Adam steps on the augmented Lagrangian with exact implicit derivatives through "
        "the steady cycle (jaxgait.design.optimise), from many starts at once.  The best "
        "design is then verified: re-solved from the model's default guess, and a nonlinear "
        "simulation of --strides strides from perturbed take-off states whose decay (or "
        "growth) rate is compared with the predicted max |z|.  Quantities: the solved "
        "parameter (gamma, the slope: the specific resistance of a passive biped), max_abs_z, "
        "soft_radius, any model parameter, the pinned coordinate, and each model's own ("
        + _model_quantities() + ").  " + _SMOOTH_NOTE + ".  Exit codes: 0 the best "
        "design is feasible and passed its verification, 1 no feasible design or a failed "
        "verification, 2 a usage error, 130 interrupted (the history written so far is "
        "kept).", formatter_class=fmt, allow_abbrev=False)
    from jaxgait.models import DEFAULT_MODEL, model_names

    op.add_argument("--model", choices=model_names(), default=None,
                    help=f"which model (default: {DEFAULT_MODEL})")
    op.add_argument("--spec", metavar="FILE", default=None,
                    help="a TOML (.toml) or JSON (.json) file with the problem (keys: "
                         + ", ".join(spec_keys()) + "); flags override it")
    g = op.add_mutually_exclusive_group()
    g.add_argument("--minimise", metavar="Q", default=None, help="the quantity to minimise")
    g.add_argument("--maximise", metavar="Q", default=None, help="the quantity to maximise")
    op.add_argument("--bound", action="append", metavar="NAME=LOW:HIGH",
                    help="a design variable and its box (repeatable): a model parameter, or "
                         "its pinned coordinate")
    op.add_argument("--equal", action="append", metavar="Q=VALUE",
                    help="an equality target, e.g. speed=2 (repeatable)")
    op.add_argument("--at-most", action="append", metavar="Q=VALUE",
                    help="an upper limit, e.g. soft_radius=0.95 (repeatable)")
    op.add_argument("--at-least", action="append", metavar="Q=VALUE",
                    help="a lower limit, e.g. impulse=0 (repeatable)")
    op.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="a parameter that is not a design variable (repeatable)")
    add_pinned_options(op, " when it is not a design variable")
    op.add_argument("--starts", type=int, default=None,
                    help="starts (Latin hypercube of the box; default 16)")
    op.add_argument("--steps", type=int, default=None, help="optimiser steps (default 100)")
    op.add_argument("--seed", type=int, default=None, help="seed of the starts (default 0)")
    op.add_argument("--learning-rate", type=float, default=None,
                    help="Adam's learning rate on the unconstrained coordinates (default "
                         "0.05)")
    op.add_argument("--rho", type=float, default=None,
                    help="augmented-Lagrangian penalty (default 10)")
    op.add_argument("--multiplier-every", type=int, default=None,
                    help="steps between multiplier updates (default 10)")
    op.add_argument("--strides", type=int, default=None,
                    help="strides of the verification's simulation (default 200)")
    op.add_argument("--no-verify", action="store_true", help="skip the verification")
    op.add_argument("--out", metavar="FILE", default=None,
                    help="save the history (FILE.npz + FILE.json, jaxgait.design."
                         "DesignResult.load), during the run and at its end")
    op.add_argument("--json", action="store_true", help="print one JSON object")


# ------------------------------------------------------------------ the problem
def _read_spec(path):
    if not os.path.isfile(path):
        raise UsageError(f"--spec {path}: no such file")
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".toml":
            import tomllib

            with open(path, "rb") as fh:
                spec = tomllib.load(fh)
        elif ext == ".json":
            with open(path) as fh:
                spec = json.load(fh)
        else:
            raise UsageError(f"--spec {path}: give a .toml or .json file")
    except (ValueError, OSError) as e:  # tomllib.TOMLDecodeError, JSONDecodeError
        raise UsageError(f"--spec {path}: cannot read it ({' '.join(str(e).split())})") \
            from None
    if not isinstance(spec, dict):
        raise UsageError(f"--spec {path}: expected a table of keys {', '.join(spec_keys())}")
    bad = sorted(set(spec) - set(spec_keys()))
    if bad:
        raise UsageError(f"--spec {path}: unknown key(s) {', '.join(bad)}; known: "
                         f"{', '.join(spec_keys())}")
    for key in ("bounds", "set", "equal", "at_most", "at_least"):
        if key in spec and not isinstance(spec[key], dict):
            raise UsageError(f"--spec {path}: {key} must be a table (NAME = ...)")
    return spec


def _pairs(items, option, sep):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"{option} expects NAME={sep}, got {item!r}")
        name, raw = (s.strip() for s in item.split("=", 1))
        out[name] = raw  # a later one overrides (a --spec file's, or the options before it)
    return out


def _number(option, name, raw):
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise UsageError(f"{option} {name}={raw}: not a number") from None
    if not math.isfinite(v):
        raise UsageError(f"{option} {name}={raw}: must be a finite number")
    return v


def _bound(name, raw, option="--bound"):
    if isinstance(raw, (list, tuple)):
        if len(raw) != 2:
            raise UsageError(f"{option} {name}: expected [LOW, HIGH], got {raw!r}")
        lo, hi = raw
    else:
        if ":" not in str(raw):
            raise UsageError(f"{option} {name}={raw}: expected NAME=LOW:HIGH")
        lo, hi = str(raw).split(":", 1)
    lo, hi = _number(option, name, lo), _number(option, name, hi)
    if not lo < hi:
        raise UsageError(f"{option} {name}={lo:g}:{hi:g}: LOW must be < HIGH")
    return lo, hi


@dataclasses.dataclass(frozen=True)
class Problem:
    """A parsed ``jaxgait optimise`` problem (what flags and a ``--spec`` file both give)."""

    model: str
    sense: str  # "minimise" | "maximise"
    objective: str
    bounds: dict
    sets: dict
    equal: dict
    at_most: dict
    at_least: dict
    pinned: dict  # {pinned option: value} as given (flags or --spec)
    starts: int
    steps: int
    seed: int
    learning_rate: float
    rho: float
    multiplier_every: int
    strides: int

    @property
    def quantities(self) -> set:
        return {self.objective} | set(self.equal) | set(self.at_most) | set(self.at_least)

    @property
    def order(self) -> int:
        """2 if a quantity needs ∇S (eigenvalues), else 1 (cheaper)."""
        return 2 if self.quantities & {"soft_radius", "max_abs_z"} else 1


def problem(args) -> Problem:
    """Merge ``--spec`` and the flags into a :class:`Problem` (usage errors: exit 2)."""
    from jaxgait.models import DEFAULT_MODEL

    spec = _read_spec(args.spec) if args.spec else {}
    model = args.model or spec.get("model", DEFAULT_MODEL)
    spec_of(str(model))  # a registered model
    if args.minimise or args.maximise:
        sense, objective = ("minimise", args.minimise) if args.minimise else \
            ("maximise", args.maximise)
    else:
        given = [k for k in ("minimise", "maximise") if k in spec]
        if len(given) != 1:
            raise UsageError("give the objective: --minimise Q or --maximise Q (or one of "
                             "minimise / maximise in --spec)")
        sense, objective = given[0], str(spec[given[0]])
    bounds = {k: _bound(k, v, "bounds") for k, v in spec.get("bounds", {}).items()}
    bounds.update({k: _bound(k, v) for k, v in _pairs(args.bound, "--bound",
                                                      "LOW:HIGH").items()})
    sets = {k: _number("set", k, v) for k, v in spec.get("set", {}).items()}
    sets.update({k: _number("--set", k, v) for k, v in _pairs(args.set, "--set",
                                                             "VALUE").items()})
    cons = {}
    for key, flag in (("equal", "--equal"), ("at_most", "--at-most"),
                      ("at_least", "--at-least")):
        c = {k: _number(key, k, v) for k, v in spec.get(key, {}).items()}
        c.update({k: _number(flag, k, v) for k, v in _pairs(getattr(args, key), flag,
                                                            "VALUE").items()})
        cons[key] = c
    opts = {}
    for key in ("starts", "steps", "seed", "learning_rate", "rho", "multiplier_every",
                "strides"):
        v = getattr(args, key)
        opts[key] = v if v is not None else spec.get(key, _DEFAULTS.get(key))
    pinned = {}
    for option in pinned_options():
        key = option_dest(option)
        v = getattr(args, key, None)
        v = v if v is not None else spec.get(key)
        if v is not None:
            pinned[option] = _number(option, key, v)
    for key in ("starts", "steps", "seed", "multiplier_every", "strides"):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise UsageError(f"{key} must be an integer, got {v!r}")
    for key, lo in (("starts", 1), ("steps", 0), ("seed", 0), ("multiplier_every", 1),
                    ("strides", 4)):
        if opts[key] < lo:
            raise UsageError(f"--{key.replace('_', '-')} must be >= {lo}, got {opts[key]}")
    for key in ("learning_rate", "rho"):
        v = _number(f"--{key.replace('_', '-')}", key, opts[key])
        if not v > 0:
            raise UsageError(f"--{key.replace('_', '-')} must be > 0, got {v:g}")
        opts[key] = v
    if not bounds:
        raise UsageError("give at least one design variable: --bound NAME=LOW:HIGH")
    return Problem(model=model, sense=sense, objective=objective, bounds=bounds, sets=sets,
                   **cons, pinned=pinned, **opts)


def _pinned(pb, spec):
    """The pinned option's value (``None``: not given); a usage error for another model's."""
    value = None
    for option, v in pb.pinned.items():
        if option == spec.pinned_option:
            value = v
            continue
        owner = pinned_options()[option]
        instead = (f"its {spec.pinned.name} is set by --set {spec.pinned.name}=... or --bound "
                   f"{spec.pinned.name}=LOW:HIGH" if spec.pinned is not None
                   else "it pins nothing")
        raise UsageError(f"{option} sets the {owner.title}'s {owner.pinned.meaning}; the "
                         f"{spec.title} has no such option ({instead})")
    return value


def _variables(spec, model) -> list:
    """The design variables: the parameters the model's pytree holds (but those that choose
    its equations) and the pinned coordinate."""
    pinned = spec.pinned.name if spec.pinned is not None else None
    names = [p.name for p in spec.parameters
             if (p.name in model.param_names and p.name not in spec.not_variables)
             or p.name == pinned]
    if pinned is not None and pinned not in names:
        names.append(pinned)
    return names


def _check_box(spec, name, lo, hi):
    """Every value strictly inside the box must be allowed (the optimiser's iterates are)."""
    p = spec.parameter(name)
    eps = 1e-9 * (hi - lo)
    for v in (lo + eps, hi - eps):
        try:
            if spec.pinned is not None and name == spec.pinned.name:
                spec.pinned.check(v)
            else:
                spec.check_value(name, v)
        except ValueError:
            raise UsageError(f"--bound {name}={lo:g}:{hi:g}: the box must lie inside "
                             f"the allowed range of {name}, {p.allowed}") from None


def check(args):
    """Every refusal that needs no computing (exit 2): **returns** ``(Problem, DesignSpace,
    objective fn, constraints)``."""
    from jaxgait import design
    from jaxgait.models import quantities

    pb = problem(args)
    spec = spec_of(pb.model)
    if args.out is not None:
        check_out_files(args.out)
    given = _pinned(pb, spec)
    pinned_name = spec.pinned.name if spec.pinned is not None else None
    if spec.solved is not None and (spec.solved in pb.sets or spec.solved in pb.bounds):
        raise UsageError(f"{spec.solved} is solved for by the cycle: it cannot be set or "
                         f"bounded; use it as a quantity (--minimise {spec.solved})")
    if given is not None and pinned_name in pb.bounds:
        raise UsageError(f"{spec.pinned_option} fixes {spec.pinned.symbol}, which --bound "
                         f"{pinned_name} makes a design variable: give one of them")
    for name in pb.sets:
        if name in pb.bounds:
            raise UsageError(f"{name} is both set (--set) and a design variable (--bound)")
    model0 = spec.build({}).model
    variables = _variables(spec, model0)
    for name, (lo, hi) in pb.bounds.items():
        if name in spec.not_variables:
            raise UsageError(f"--bound {name}: {spec.not_variables[name]}; design variables: "
                             f"{', '.join(variables)}")
        if name not in variables:
            raise UsageError(f"--bound {name}: unknown {pb.model} design variable; known: "
                             f"{', '.join(variables)}")
        _check_box(spec, name, lo, hi)
    try:
        built = spec.build(dict(pb.sets), None if spec.pinned_option is None else given)
    except (TypeError, ValueError) as e:
        raise UsageError(f"--set: {one_line(e)}") from None
    model, params = built.model, built.params
    pinned = None if pinned_name in pb.bounds else built.pinned
    bounds = {(model.pinned_name if k == pinned_name else k): v for k, v in pb.bounds.items()}
    known = quantities(spec, model)
    for q in pb.quantities:
        if q not in known:
            raise UsageError(f"unknown quantity {q!r}; known ({pb.model}): {', '.join(known)}")
    try:
        space = design.DesignSpace(model, params, bounds, pinned_value=pinned)
    except ValueError as e:
        raise UsageError(one_line(e)) from None
    sign = 1.0 if pb.sense == "minimise" else -1.0

    def fn(name):
        q = known[name]
        return lambda s, p: q.function(model, s, p)

    f = fn(pb.objective)
    objective = (lambda s, p: f(s, p)) if sign > 0 else (lambda s, p: -f(s, p))
    cons = ([design.equal(fn(q), v, f"{q} = {v:g}") for q, v in pb.equal.items()]
            + [design.at_most(fn(q), v, f"{q} ≤ {v:g}") for q, v in pb.at_most.items()]
            + [design.at_least(fn(q), v, f"{q} ≥ {v:g}") for q, v in pb.at_least.items()])
    return pb, space, objective, cons


# ------------------------------------------------------------------ running it
def _best(res):
    """The best start: the feasible one with the lowest objective; else, of the starts with a
    clean cycle, the one with the smallest constraint violation.  ``(i, feasible)``."""
    from jaxgait import Status

    ok = res.feasible()
    if ok.any():
        return res.best(), True
    c = res.constraints[-1]
    viol = np.zeros(c.shape[0])
    for j, kind in enumerate(res.constraint_kinds):
        viol += np.abs(c[:, j]) if kind == "eq" else np.maximum(c[:, j], 0.0)
    viol = np.where(res.status == Status.OK, viol, np.inf)
    if not np.isfinite(viol).any():
        return int(np.argmin(np.where(np.isfinite(res.objective[-1]), res.objective[-1],
                                      np.inf))), False
    return int(np.argmin(viol + 1e-12 * np.nan_to_num(res.objective[-1]))), False


def run(args) -> int:
    from jaxgait import design, status_word

    pb, space, objective, cons = check(args)
    import optax

    working(args, f"optimising from {pb.starts} starts, {pb.steps} steps")
    sign = 1.0 if pb.sense == "minimise" else -1.0
    base = None if args.out is None else (args.out[:-4] if args.out.endswith(".npz")
                                          else args.out)
    try:
        res = design.optimise(space, objective, constraints=cons, starts=pb.starts,
                              seed=pb.seed, steps=pb.steps,
                              optimizer=optax.adam(pb.learning_rate), rho=pb.rho,
                              multiplier_every=pb.multiplier_every, order=pb.order,
                              progress=(not args.json) and sys.stderr.isatty(), history=base)
    except ValueError as e:
        # every bad argument was refused by check(), before the work: what the optimiser
        # refuses now is the outcome (no start with a cycle, a non-finite gradient)
        msg = one_line(e)
        result = {"model": pb.model, "status": "no design", "message": msg}
        print(json.dumps(result) if args.json else f"no design: {msg}")
        return 1
    if args.interrupts is not None and args.interrupts.requested:
        args.interrupts.acknowledge()
        done = res.meta.get("steps_done", 0)
        args.interrupts.kept = (f"{done} of {pb.steps} steps; the history is in {base}.npz"
                                if base else f"{done} of {pb.steps} steps were done; nothing "
                                "written (give --out to keep the history)")
        raise KeyboardInterrupt
    i, feasible = _best(res)
    model = space.model
    verification = None
    if not args.no_verify:
        try:
            verification = res.verify(i, strides=pb.strides)
        except ValueError as e:
            verification = {"passed": False, "error": " ".join(str(e).split())}
        if args.interrupts is not None and args.interrupts.requested:
            args.interrupts.acknowledge()
            args.interrupts.kept = ("the optimisation finished; its history is in "
                                    f"{base}.npz" if base else "nothing written (no --out)")
            raise KeyboardInterrupt
    summ = verification.summary() if isinstance(verification, design.Verification) \
        else verification
    c_last = res.constraints[-1, i]
    words = [status_word(int(s)) for s in res.status]
    result = {
        "model": pb.model,
        "objective": {"name": pb.objective, "sense": pb.sense,
                      "value": float(sign * res.objective[-1, i])},
        "constraints": [{"name": n, "kind": k, "residual": float(v),
                         "met": bool(abs(v) <= 1e-3 if k == "eq" else v <= 1e-3)}
                        for n, k, v in zip(res.constraint_names, res.constraint_kinds,
                                           c_last)],
        "best": {"start": int(i), "feasible": bool(feasible),
                 "design": res.design(i),
                 "status": words[i],
                 "state": dict(zip(model.state_names, map(float, res.state[i]))),
                 "solved": {model.solved: float(res.solved[i])} if model.solved else {},
                 "max_abs_z": float(res.max_abs_z[-1, i])},
        "verification": summ,
        "starts": int(res.theta.shape[1]), "steps_done": int(res.meta.get("steps_done", 0)),
        "statuses": {w: words.count(w) for w in sorted(set(words))},
        "dropped_starts": res.meta.get("dropped_starts", []),
        "order": pb.order, "seed": pb.seed,
        "history": [base + ".npz", base + ".json"] if base else None,
    }
    passed = bool(summ and summ.get("passed")) if not args.no_verify else True
    code = 0 if feasible and passed else 1
    if args.json:
        print(json.dumps(jsonable(result)))
        return code
    print_lines(_text(result, res, spec_of(pb.model).title))
    return code


def _text(r, res, title):
    b = r["best"]
    lines = [f"Design optimisation of the {title}: {r['objective']['sense']} "
             f"{r['objective']['name']} over " + ", ".join(
                 f"{k} ∈ [{lo:g}, {hi:g}]" for k, (lo, hi) in res.bounds.items()),
             f"{r['starts']} start(s) with a first cycle, {r['steps_done']} step(s); final "
             "statuses: " + ", ".join(f"{k} {v}" for k, v in r["statuses"].items())]
    for d in r["dropped_starts"]:
        lines.append(f"  dropped start {d['theta']}: {d['status']}")
    lines.append(f"best design (start {b['start']}, "
                 f"{'feasible' if b['feasible'] else 'NOT feasible'}): "
                 + ", ".join(f"{k} = {v:.6g}" for k, v in b["design"].items()))
    lines.append(f"  {r['objective']['name']} = {r['objective']['value']:.6g};  max |z| = "
                 f"{b['max_abs_z']:.4f};  cycle: {b['status']}")
    for c in r["constraints"]:
        lines.append(f"  constraint {c['name']}: residual {c['residual']:+.2e} "
                     f"({'met' if c['met'] else 'not met'})")
    v = r["verification"]
    if v is None:
        lines.append("verification: skipped (--no-verify)")
    elif "error" in v:
        lines.append(f"verification: FAILED — {v['error']}")
    else:
        lines.append(f"verification: {'passed' if v['passed'] else 'FAILED'} — re-solved from "
                     f"the default guess: {v['resolved_from_default_guess']}"
                     + (", the same cycle" if v["same_cycle"] else ", ANOTHER cycle"))
        lines.append(f"  {v['strides']}-stride simulation: the deviation {v['observed']} at "
                     f"{v['observed_rate']:.4f} per stride (strides {v['strides_fitted'][0]}–"
                     f"{v['strides_fitted'][1]} fitted); predicted max |z| = "
                     f"{v['predicted_max_abs_z']:.4f} ({v['claimed']})")
    if r["history"]:
        lines.append(f"history saved to {r['history'][0]} (jaxgait.design.DesignResult.load)")
    return lines
