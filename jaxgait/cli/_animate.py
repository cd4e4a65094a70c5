"""``jaxgait animate``: a registered model's stick figure over N strides of its steady cycle,
or of an open-loop transient from a perturbation along one of its stride-to-stride modes,
written to a GIF (Pillow) or an MP4 (ffmpeg, where it is on ``PATH``)
(:func:`jaxgait.plotting.animate`; the model's ``drawing`` in the registry).

The cycle is solved by :func:`jaxgait.gait.find_cycle`; with ``--perturb MODE:AMPLITUDE`` it
is linearised (:func:`jaxgait.control.linearise`) and N strides of the nonlinear map are run
from ``x* + AMPLITUDE · Re v`` (:func:`jaxgait.control.mode_direction`,
:func:`jaxgait.control.transient`), the controls held at the cycle's.  A transient that
fails is drawn up to the failure.
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from ._common import (UsageError, add_pinned_options, check_finite, check_params, check_pinned,
                      failure_text, no_solved_set, one_line, parse_sets,
                      pinned_given, print_lines, spec_of, stop_if_interrupted, working)

MAX_STRIDES = 200


def _drawn() -> str:
    from jaxgait.models import get_model, model_names

    return ", ".join(n for n in model_names() if get_model(n).drawing is not None) or "none"


def add_parser(sub, fmt):
    """Register the ``animate`` subcommand on ``sub``."""
    from jaxgait.models import DEFAULT_MODEL, model_names

    an = sub.add_parser("animate", help="animate a model's stick figure over N strides of its "
                        "cycle or of a perturbed transient (GIF, or MP4 with ffmpeg)",
                        description="Animate a model's stick figure over N strides of its "
                        "steady cycle, or of an open-loop transient from a perturbation along "
                        "one of its stride-to-stride modes (--perturb): the ground, the legs, "
                        "the foot's contact point and the hip's path, frames uniform in the "
                        f"model's time.  Models with a drawing: {_drawn()}.",
                        formatter_class=fmt, allow_abbrev=False)
    an.add_argument("--model", choices=model_names(), default=DEFAULT_MODEL,
                    help=f"which model (default: {DEFAULT_MODEL}; it must have a drawing)")
    an.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="change a parameter (repeatable; see jaxgait cycle --model NAME "
                         "--help)")
    add_pinned_options(an)
    an.add_argument("--strides", type=int, default=3, metavar="N",
                    help=f"strides drawn, in [1, {MAX_STRIDES}] (default 3)")
    an.add_argument("--perturb", default=None, metavar="MODE:AMPLITUDE",
                    help="draw the open-loop transient from a perturbation of AMPLITUDE along "
                         "the unit eigenvector of mode MODE (a mode name of the model, e.g. "
                         "its jaxgait cycle report's), instead of the cycle")
    an.add_argument("--out", required=True, metavar="FILE",
                    help="the animation: FILE.gif (Pillow) or FILE.mp4 (needs ffmpeg on PATH)")
    an.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    an.add_argument("--frames-per-stride", type=int, default=24, metavar="K",
                    help="frames per stride period (default 24): the frame step in the "
                         "model's time is the period / K")
    an.add_argument("--dpi", type=int, default=80, help="resolution (default 80)")
    an.add_argument("--json", action="store_true", help="print one JSON object")


def _perturbation(text, model):
    """``MODE:AMPLITUDE`` → ``(mode, amplitude)`` (a usage error otherwise)."""
    if text is None:
        return None
    if ":" not in text:
        raise UsageError(f"--perturb expects MODE:AMPLITUDE, got {text!r}")
    mode, raw = (s.strip() for s in text.rsplit(":", 1))
    if mode not in model.mode_names:
        raise UsageError(f"--perturb {text}: MODE must be one of "
                         f"{', '.join(model.mode_names)}, got {mode!r}")
    try:
        amplitude = float(raw)
    except ValueError:
        raise UsageError(f"--perturb {text}: AMPLITUDE must be a number, got {raw!r}") from None
    check_finite("--perturb AMPLITUDE", amplitude)
    if amplitude == 0:
        raise UsageError(f"--perturb {text}: AMPLITUDE must not be 0 (leave --perturb out to "
                         "draw the cycle)")
    return mode, amplitude


def check(args):
    """Every refusal that needs no computing (exit 2); **returns** ``(spec, built, sets,
    perturbation)``."""
    from jaxgait.plotting import check_animation_output

    spec = spec_of(args.model)
    if spec.drawing is None:
        raise UsageError(f"--model {spec.name}: the {spec.title} has no drawing (models with "
                         f"one: {_drawn()})")
    try:
        check_animation_output(args.out)
    except ValueError as e:
        raise UsageError("--" + one_line(e)) from None
    if not 1 <= args.strides <= MAX_STRIDES:
        raise UsageError(f"--strides must lie in [1, {MAX_STRIDES}], got {args.strides}")
    check_finite("--fps", args.fps)
    if args.fps <= 0:
        raise UsageError(f"--fps must be > 0, got {args.fps:g}")
    if not 1 <= args.frames_per_stride <= 1000:
        raise UsageError(f"--frames-per-stride must lie in [1, 1000], got "
                         f"{args.frames_per_stride}")
    if not 10 <= args.dpi <= 600:
        raise UsageError(f"--dpi must lie in [10, 600], got {args.dpi}")
    sets = parse_sets(args.set, spec)
    no_solved_set(spec, sets, "animate")
    pinned = check_pinned(spec, pinned_given(args, spec))
    built = check_params(spec, sets, pinned)
    if spec.drawing.refuse is not None:
        try:
            spec.drawing.refuse(built.params)
        except ValueError as e:
            raise UsageError(one_line(e)) from None
    return spec, built, sets, _perturbation(args.perturb, built.model)


def run(args) -> int:
    from jaxgait import gait, status_word
    from jaxgait.plotting import animate

    spec, built, sets, perturb = check(args)
    model, params, pinned = built.model, built.params, built.pinned
    what = "the cycle" if perturb is None else f"a {perturb[0]}-mode transient"
    working(args, f"solving the steady cycle and drawing {args.strides} strides of {what}")
    t0 = time.perf_counter()
    try:
        sol = gait.find_cycle(model, params, pinned, progress=False)
    except ValueError as e:
        raise UsageError(one_line(e)) from None
    stop_if_interrupted(args)
    code = int(sol.status)
    if code != 0:
        hints = spec.hints(sets, pinned) if spec.hints is not None else []
        print_lines(failure_text(code, hints) + ["nothing drawn"])
        return 1
    result = {"model": spec.name, "out": args.out, "strides_asked": args.strides,
              "perturbation": None}
    if perturb is None:
        if spec.solved is not None:
            params = model.set_param(params, spec.solved, sol.solved)
        states = np.asarray(sol.state)
        strides = args.strides
    else:
        from jaxgait.control import linearise, mode_direction, transient

        lin = linearise(model, sol, params)
        try:
            direction, z = mode_direction(lin, perturb[0])
        except ValueError as e:  # the cycle has no such mode: known only now
            print_lines([f"status: no such mode — {one_line(e)}"])
            return 1
        states = transient(lin, perturb[1] * direction, strides=args.strides)
        stop_if_interrupted(args)
        params, strides = lin.params, None
        result["perturbation"] = {"mode": perturb[0], "amplitude": perturb[1],
                                  "eigenvalue": [z.real, z.imag],
                                  "status": "ok" if int(states.status) == 0
                                  else status_word(int(states.status)),
                                  "failed_at_stride": (None if int(states.failed_at) < 0
                                                       else int(states.failed_at) + 1)}
    args.interrupts.kept = "the animation was not written"
    try:
        anim = animate(spec, params, states, strides=strides,
                       frames_per_stride=args.frames_per_stride, fps=args.fps, out=args.out,
                       dpi=args.dpi, title=f"{spec.title} ({spec.citation})")
    except ValueError as e:
        print_lines([f"status: not drawn — {one_line(e)}"])
        return 1
    frames = anim.frames_data
    result.update(strides=frames.strides, frames=len(frames), period=frames.period,
                  fps=args.fps, seconds=len(frames) / args.fps,
                  wall_s=round(time.perf_counter() - t0, 1))
    if args.json:
        print(json.dumps(result))
    else:
        lines = [f"{spec.title} ({spec.citation}): {frames.strides} strides of "
                 + ("the cycle" if perturb is None else
                    f"the open-loop transient from {perturb[1]:g} along the {perturb[0]} mode "
                    f"(|z| = {math.hypot(*result['perturbation']['eigenvalue']):.3f})")
                 + f", period {frames.period:.4f}"]
        p = result["perturbation"]
        if p is not None and p["failed_at_stride"] is not None:
            lines.append(f"the transient ended at stride {p['failed_at_stride']}: "
                         f"{p['status']} (drawn up to it)")
        lines.append(f"animation written to {args.out}: {len(frames)} frames at "
                     f"{args.fps:g} fps ({len(frames) / args.fps:.1f} s)")
        print_lines(lines)
    return 0
