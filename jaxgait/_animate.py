"""Animations of a model's stick figure over N strides of a cycle or of a transient
(GIF through matplotlib's ``PillowWriter``, MP4 through ``FFMpegWriter`` where ffmpeg exists).

A model is drawn through its registry spec's ``drawing`` (:class:`jaxgait.models.Drawing`):
one stride from a start-of-stride state as a :class:`jaxgait.models.StickFigure`.  The
strides are joined where their hips meet, resampled uniformly in the model's own time, and
drawn on axes fixed over the whole animation: the ground line, the legs, the foot's contact
point and the hip's path so far.
"""
from __future__ import annotations

import dataclasses
import math
import os
import shutil

import numpy as np

from .models import StickFigure

LEG_A, LEG_B = StickFigure.LEG_A, StickFigure.LEG_B

#: the formats :func:`animate` writes, by suffix
FORMATS = {".gif": "GIF (Pillow)", ".mp4": "MP4 (ffmpeg)"}

#: colours of the segment classes: leg A, leg B, body (matplotlib's tab10)
COLOURS = ("tab:blue", "tab:orange", "0.3")


@dataclasses.dataclass(frozen=True)
class AnimationFrames:
    """The frames of an animation (NumPy; ``F`` frames, ``S`` segments), in the ground frame
    (first coordinate along the ground, second normal to it; the ground at 0).

    - ``t`` ``(F,)``: frame times, uniform from 0 to the last stride's end (the model's time
      unit, ``sqrt(l0/g)``); ``stride`` ``(F,)``: the stride each frame lies in (0-based);
    - ``segments`` ``(F, S, 2, 2)``, ``colours`` ``(F, S)`` (the segment classes, leg A/B
      swapped on the strides where the legs have changed roles, so that each physical leg
      keeps its colour), ``hip`` ``(F, 2)``, ``contact`` ``(F, 2)`` (NaN in flight): linear
      interpolation of the strides' samples at the frame times;
    - ``limits`` ``((x_min, x_max), (y_min, y_max))``: the axes, fixed over the animation,
      holding every point of every frame and the ground line;
    - ``strides``: how many strides are drawn; ``period``: the mean stride period.
    """

    t: np.ndarray
    stride: np.ndarray
    segments: np.ndarray
    colours: np.ndarray
    hip: np.ndarray
    contact: np.ndarray
    limits: tuple
    strides: int
    period: float

    def __len__(self) -> int:
        return int(self.t.shape[0])


# ------------------------------------------------------------------ inputs
def _spec(model):
    from .models import ModelSpec, get_model

    spec = model if isinstance(model, ModelSpec) else get_model(model)
    if spec.drawing is None:
        raise ValueError(f"model {spec.name!r} (the {spec.title}) has no drawing "
                         "(ModelSpec.drawing): it cannot be animated")
    return spec


def check_output(out) -> str:
    """The suffix of ``out`` (``".gif"`` or ``".mp4"``) after checking, before any work, that
    :func:`animate` can write it: a known suffix, ffmpeg on ``PATH`` for MP4, an existing
    directory that is writable (``ValueError`` naming ``out`` otherwise)."""
    path = os.fspath(out)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in FORMATS:
        raise ValueError(f"out must end in one of {', '.join(FORMATS)} "
                         f"({', '.join(FORMATS.values())}), got {path!r}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(f"out {path!r}: writing .mp4 needs ffmpeg, which is not on PATH; "
                         "write a .gif instead (Pillow, which matplotlib installs)")
    if os.path.isdir(path):
        raise ValueError(f"out {path!r} is a directory; give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"out {path!r}: the directory {folder!r} does not exist")
    if os.path.exists(path):
        if not os.access(path, os.W_OK):
            raise ValueError(f"out {path!r}: the file exists and is not writable")
        return suffix
    try:  # create it (and remove it again): the only sure test of a location (os.access
        # says yes to root on /proc)
        with open(path, "xb"):
            pass
        os.remove(path)
    except OSError as e:
        raise ValueError(f"out {path!r}: cannot write there ({e.strerror})") from None
    return suffix


def _positive_int(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _positive(name, value):
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _transient_inputs(spec, params, tr):
    """Start states and per-stride params of a :class:`jaxgait.control.Transient` (its
    controls applied), up to its last finite state."""
    states = np.asarray(tr.states, np.float64)
    if states.ndim != 2:
        raise ValueError("states: a Transient of one perturbation (its states (N+1, n)), got "
                         f"a batch of shape {states.shape}")
    model, _ = spec.make({})
    finite = np.all(np.isfinite(states), axis=1)
    n_ok = int(np.argmin(finite)) if not finite.all() else states.shape[0]
    strides = n_ok - 1
    if strides < 1:
        raise ValueError("states: the transient has no complete stride to draw")
    per_stride = []
    for k in range(strides):
        p = params
        for j, name in enumerate(tr.control_names):
            value = float(tr.control[j] + tr.controls[k, j])
            p = model.set_param(p, name, value)
        per_stride.append(p)
    return states[:strides], per_stride


def stride_figures(model, params, states, *, strides: int | None = None) -> list:
    """The :class:`~jaxgait.models.StickFigure` of each stride to animate (the model's drawing
    run stride by stride).

    - ``model``: a registered name or a :class:`~jaxgait.models.ModelSpec` with a drawing;
    - ``params``: the model's params pytree with the solved parameter set (e.g. γ of the
      cycle; for a :class:`~jaxgait.control.Transient`, ``lin.params``);
    - ``states``: a cycle's state ``(n,)`` (drawn once and repeated ``strides`` times:
      periodic), the start states ``(N, n)`` of N strides (each drawn; e.g. a transient's
      ``states[:-1]``), or a :class:`~jaxgait.control.Transient` of one perturbation (its
      strides up to a failure, each with the controls it applied).

    **Returns** a list of N :class:`~jaxgait.models.StickFigure`.
    """
    from .control import Transient

    spec = _spec(model)
    drawing = spec.drawing
    if drawing.refuse is not None:
        drawing.refuse(params)
    if isinstance(states, Transient):
        starts, per_stride = _transient_inputs(spec, params, states)
        if strides is not None:
            n = _positive_int("strides", strides)
            starts, per_stride = starts[:n], per_stride[:n]
        return [drawing.stride(p, x) for p, x in zip(per_stride, starts)]
    x = np.asarray(states, np.float64)
    if not np.all(np.isfinite(x)) or x.ndim not in (1, 2) or x.size == 0:
        raise ValueError(f"states must be a finite state (n,) or start states (N, n), got "
                         f"shape {x.shape}" + ("" if np.all(np.isfinite(x)) else
                                               " with non-finite entries"))
    if x.ndim == 1:
        n = 1 if strides is None else _positive_int("strides", strides)
        return [drawing.stride(params, x)] * n
    if strides is not None:
        x = x[:_positive_int("strides", strides)]
    return [drawing.stride(params, xk) for xk in x]


# ------------------------------------------------------------------ frames
def _lerp(t, values, tq):
    """``values`` ``(T, ...)`` sampled at non-decreasing ``t``, linearly interpolated at
    ``tq`` (a NaN sample gives NaN where it is used)."""
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    dt = t[i + 1] - t[i]
    w = np.where(dt > 0, (tq - t[i]) / np.where(dt > 0, dt, 1.0), 1.0)
    w = np.clip(w, 0.0, 1.0).reshape((-1,) + (1,) * (values.ndim - 1))
    a, b = values[i], values[i + 1]
    return np.where(w == 0, a, np.where(w == 1, b, a + w * (b - a)))


def animation_frames(figures, *, strides: int | None = None,
                     frames_per_stride: int = 24) -> AnimationFrames:
    """Join strides drawn as :class:`~jaxgait.models.StickFigure` into frames uniform in time.

    - ``figures``: a :class:`~jaxgait.models.StickFigure` (one stride of a cycle, repeated
      ``strides`` times) or a sequence of them (consecutive strides, e.g. from
      :func:`stride_figures`);
    - ``frames_per_stride``: frames per mean stride period; the frame step is
      ``Δt = period / frames_per_stride`` in the model's time, and the frames are at
      ``0, Δt, 2Δt, …`` up to the last stride's end (``strides · frames_per_stride + 1``
      frames for a cycle).

    Each stride is shifted along the ground so that its first hip sample meets the previous
    stride's last (the same instant).  **Returns** :class:`AnimationFrames`.
    """
    if isinstance(figures, StickFigure):
        figures = [figures] * (1 if strides is None else _positive_int("strides", strides))
    else:
        figures = list(figures)
        if strides is not None:
            figures = figures[:_positive_int("strides", strides)]
    if not figures or not all(isinstance(f, StickFigure) for f in figures):
        raise ValueError("figures must be a StickFigure or a non-empty sequence of them")
    frames_per_stride = _positive_int("frames_per_stride", frames_per_stride)
    shapes = {f.segments.shape[1:] for f in figures}
    if len(shapes) != 1:
        raise ValueError(f"figures must all have the same segments, got shapes {shapes}")
    durations = np.array([f.duration for f in figures])
    if np.any(durations <= 0):
        raise ValueError("every stride must last a positive time")
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    period = float(np.mean(durations))
    dt = period / frames_per_stride
    n_frames = int(math.floor(starts[-1] / dt + 1e-9)) + 1
    t = np.arange(n_frames) * dt
    # which stride: the last that has started (a frame at a boundary opens the next stride)
    k_of = np.clip(np.searchsorted(starts, t + 1e-12 * period, side="right") - 1, 0,
                   len(figures) - 1)
    offsets, swapped, shift, swap = [], [], 0.0, False
    for k, f in enumerate(figures):
        if k > 0:
            prev = figures[k - 1]
            shift += prev.hip[-1, 0] - f.hip[0, 0]
            swap = swap ^ prev.alternate
        offsets.append(shift)
        swapped.append(swap)
    n_seg = figures[0].segments.shape[1]
    seg = np.zeros((n_frames, n_seg, 2, 2))
    hip = np.zeros((n_frames, 2))
    contact = np.zeros((n_frames, 2))
    colours = np.zeros((n_frames, n_seg), int)
    for k, f in enumerate(figures):
        sel = k_of == k
        if not sel.any():
            continue
        tq = np.clip(t[sel] - starts[k], 0.0, f.duration)
        move = np.array([offsets[k], 0.0])
        seg[sel] = _lerp(f.t, f.segments, tq) + move
        hip[sel] = _lerp(f.t, f.hip, tq) + move
        contact[sel] = _lerp(f.t, f.contact, tq) + move
        c = np.asarray(f.colours)
        if swapped[k]:
            c = np.where(c == LEG_A, LEG_B, np.where(c == LEG_B, LEG_A, c))
        colours[sel] = c
    pts = np.concatenate([seg.reshape(-1, 2), hip, contact[np.all(np.isfinite(contact), 1)],
                          [[hip[:, 0].min(), 0.0], [hip[:, 0].max(), 0.0]]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * max(hi[1] - lo[1], 0.25)
    limits = ((float(lo[0] - pad), float(hi[0] + pad)),
              (float(min(lo[1], 0.0) - pad), float(hi[1] + pad)))
    return AnimationFrames(t=t, stride=k_of, segments=seg, colours=colours, hip=hip,
                           contact=contact, limits=limits, strides=len(figures),
                           period=period)


# ------------------------------------------------------------------ the animation
def _figure(frames: AnimationFrames, title, figsize, dpi):
    from matplotlib.collections import LineCollection

    from ._plotting import _mpl

    plt = _mpl()
    (x0, x1), (y0, y1) = frames.limits
    if figsize is None:
        width = min(12.0, max(4.0, 1.6 * (x1 - x0)))
        figsize = (width, max(1.6, width * (y1 - y0) / (x1 - x0)) + 0.9)
    fig, ax = plt.subplots(figsize=figsize, dpi=dpi)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="k", lw=1.2)
    ax.set_xlabel("along the ground [l₀]")
    ax.set_yticks([])
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    legs = LineCollection([], linewidths=2.0, capstyle="round")
    ax.add_collection(legs)
    (trace,) = ax.plot([], [], color="0.55", lw=0.8)
    (hip,) = ax.plot([], [], "o", color="k", ms=5)
    (contact,) = ax.plot([], [], "v", color="tab:red", ms=6)
    label = ax.set_title("")
    head = f"{title} — " if title else ""
    colours = np.array(COLOURS, dtype=object)

    def draw(i):
        legs.set_segments(frames.segments[i])
        legs.set_color(list(colours[frames.colours[i]]))
        trace.set_data(frames.hip[: i + 1, 0], frames.hip[: i + 1, 1])
        hip.set_data(frames.hip[i : i + 1, 0], frames.hip[i : i + 1, 1])
        c = frames.contact[i]
        contact.set_data(*(([c[0]], [c[1]]) if np.all(np.isfinite(c)) else ([], [])))
        label.set_text(f"{head}t = {frames.t[i]:.2f}, stride {frames.stride[i] + 1} of "
                       f"{frames.strides}")
        return legs, trace, hip, contact, label

    fig.tight_layout()
    return fig, draw


def animate(model=None, params=None, states=None, *, figures=None, strides: int | None = None,
            frames_per_stride: int = 24, fps: float = 20.0, out=None, dpi: int = 80,
            figsize=None, title: str | None = None):
    """Animate a model's stick figure over N strides of a cycle or of a transient.

    The strides are drawn by the model's registry ``drawing``
    (:class:`jaxgait.models.Drawing`; the running biped of McGeer 1989 and the exact walker
    of McGeer 1988 have one), joined where the hips meet, resampled uniformly in time
    (:func:`animation_frames`) and drawn on fixed axes: the ground line, the legs (each
    physical leg one colour), the contact point (▼) and the hip's path so far.

    **Arguments:**

    - ``model``: a registered name or :class:`~jaxgait.models.ModelSpec`; ``ValueError``
      naming it if it has no drawing;
    - ``params``, ``states``, ``strides``: as :func:`stride_figures` — a cycle's state and
      ``strides`` (default 1), start states ``(N, n)``, or a
      :class:`~jaxgait.control.Transient` with ``lin.params``;
    - ``figures``: instead of ``model``/``params``/``states``, strides already drawn (a
      :class:`~jaxgait.models.StickFigure`, repeated ``strides`` times, or a sequence), e.g.
      :func:`jaxgait.models.running_stick_figure` of a stored trajectory: nothing compiles;
    - ``frames_per_stride``: frames per mean stride period (the frame step in model time);
      ``fps``: frames per second of the animation;
    - ``out``: a ``.gif`` (Pillow) or ``.mp4`` (ffmpeg, where ``shutil.which("ffmpeg")``
      finds it) file to write, checked before any work (:func:`check_output`); ``None``:
      nothing written;
    - ``dpi``, ``figsize``, ``title``: of the figure (default size from the axis limits;
      ``dpi`` also sets the frames of ``anim.to_jshtml()``).

    **Returns** the ``matplotlib.animation.FuncAnimation`` (its figure closed, so that a
    notebook shows it once: ``IPython.display.HTML(anim.to_jshtml())``); its frames are
    ``anim.frames_data`` (:class:`AnimationFrames`).
    """
    from matplotlib import animation

    from ._plotting import _mpl

    suffix = check_output(out) if out is not None else None
    fps = _positive("fps", fps)
    dpi = _positive_int("dpi", dpi)
    if figures is None:
        if model is None or params is None or states is None:
            raise ValueError("give model, params and states (or figures: strides already "
                             "drawn)")
        figures = stride_figures(model, params, states, strides=strides)
        strides = None
    elif model is not None:
        _spec(model)
    frames = animation_frames(figures, strides=strides, frames_per_stride=frames_per_stride)
    fig, draw = _figure(frames, title, figsize, dpi)
    anim = animation.FuncAnimation(fig, draw, frames=len(frames), interval=1000.0 / fps,
                                   blit=False, repeat=True)
    anim.frames_data = frames
    if suffix is not None:
        writer = (animation.PillowWriter(fps=fps) if suffix == ".gif"
                  else animation.FFMpegWriter(fps=fps))
        anim.save(os.fspath(out), writer=writer, dpi=dpi)
    _mpl().close(fig)
    return anim
