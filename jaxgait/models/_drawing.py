"""How a model is drawn: one stride as a stick figure sampled in time (:class:`StickFigure`),
and the built-ins' drawings (the running biped of McGeer 1989, the exact walker of McGeer
1988) for :func:`jaxgait.plotting.animate`.

Coordinates are the ground frame of both papers' figure 1: the first coordinate along the
ground in the direction of travel, the second normal to it (up), the ground at 0; lengths in
leg lengths ``l0``.  A slope ``γ`` is not drawn (the frame turns with the ground).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

#: the colour classes of a segment: the leg that is leg C at the stride's start, the other
#: leg, and the body (torso)
LEG_A, LEG_B, BODY = 0, 1, 2

#: segments of each foot's sole (a half circle of radius R) when R > 0
FOOT_SEGMENTS = 6


@dataclasses.dataclass(frozen=True)
class StickFigure:
    """One stride drawn, sampled in time (NumPy arrays; the ground frame: first coordinate
    along the ground, second normal to it, the ground at 0).

    - ``t`` ``(T,)``: sample times from 0 (the stride's start) to the stride period,
      non-decreasing (a phase boundary may repeat a time: the same configuration twice);
    - ``segments`` ``(T, S, 2, 2)``: segment ``s`` runs from ``segments[k, s, 0]`` to
      ``segments[k, s, 1]``;
    - ``colours`` ``(S,)``: each segment's class, :data:`LEG_A` (the leg that starts the stride
      as leg C), :data:`LEG_B` (the other) or :data:`BODY`;
    - ``hip`` ``(T, 2)``: the hip; consecutive strides are joined where their hips meet
      (the last sample of one stride and the first of the next are the same instant);
    - ``contact`` ``(T, 2)``: the foot's contact point with the ground (NaN in flight);
    - ``alternate``: whether the legs change roles from one stride to the next (leg F of one
      stride is leg C of the next, as in both papers' stride maps), so that
      :func:`jaxgait.plotting.animate` keeps each physical leg's colour.
    """

    t: np.ndarray
    segments: np.ndarray
    colours: tuple
    hip: np.ndarray
    contact: np.ndarray
    alternate: bool = True

    #: the segment classes (``colours``' values)
    LEG_A: ClassVar[int] = LEG_A
    LEG_B: ClassVar[int] = LEG_B
    BODY: ClassVar[int] = BODY

    def __post_init__(self):
        t = np.asarray(self.t, np.float64)
        n = t.shape[0] if t.ndim == 1 else -1
        seg = np.asarray(self.segments, np.float64)
        if n < 2 or np.any(np.diff(t) < 0) or not np.all(np.isfinite(t)):
            raise ValueError("StickFigure.t must be a finite, non-decreasing 1-D array of at "
                             f"least 2 samples, got shape {np.shape(self.t)}")
        if seg.ndim != 4 or seg.shape[0] != n or seg.shape[2:] != (2, 2):
            raise ValueError(f"StickFigure.segments must have shape ({n}, S, 2, 2), got "
                             f"{seg.shape}")
        if len(self.colours) != seg.shape[1]:
            raise ValueError(f"StickFigure.colours must have {seg.shape[1]} entries (one per "
                             f"segment), got {len(self.colours)}")
        for name in ("hip", "contact"):
            if np.shape(getattr(self, name)) != (n, 2):
                raise ValueError(f"StickFigure.{name} must have shape ({n}, 2), got "
                                 f"{np.shape(getattr(self, name))}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "segments", seg)
        object.__setattr__(self, "colours", tuple(int(c) for c in self.colours))
        object.__setattr__(self, "hip", np.asarray(self.hip, np.float64))
        object.__setattr__(self, "contact", np.asarray(self.contact, np.float64))

    @property
    def duration(self) -> float:
        """The stride period (the last sample's time)."""
        return float(self.t[-1])


@dataclasses.dataclass(frozen=True)
class Drawing:
    """A model's drawing (``ModelSpec.drawing``).

    - ``stride(params, state) -> StickFigure``: one stride from the start-of-stride state
      ``state`` (the stride map's, e.g. the runner's take-off state) with the model's params
      pytree ``params`` (the solved parameter set: γ of the cycle);
    - ``refuse(params)``: ``ValueError`` for parameters the drawing cannot show (checked before
      any work), or ``None``.
    """

    stride: Callable[[Any, np.ndarray], StickFigure]
    refuse: Callable[[Any], None] | None = None


# ------------------------------------------------------------------ geometry helpers
def leg_segments(hip, direction, length, R, clear: bool = False):
    """A leg from ``hip`` (``(T, 2)``) along the unit ``direction`` (hip → foot, ``(T, 2)``) of
    axis length ``length`` ``(T,)`` with a round foot of radius ``R`` (the axis from the hip to
    the sole's middle; the foot's centre ``length − R`` from the hip, the sole an arc about it:
    a half circle, or ±max(0.5, 0.15/R) rad of a large foot): segments ``(T, 1 + k, 2, 2)`` (k =
    :data:`FOOT_SEGMENTS` if R > 0, else 0).  ``clear``: shorten the leg where its foot
    would pass below the ground (a swing leg, which both papers let pass: the foot retracts
    or scuffs), so that its sole just touches it."""
    hip = np.asarray(hip, np.float64)
    u = np.asarray(direction, np.float64)
    length = np.asarray(length, np.float64) * np.ones(hip.shape[0])
    R = float(R)
    if clear:
        # foot centre height: hip_y + (l − R) u_y ≥ R
        below = u[:, 1] < -1e-12
        reach = np.where(below, (hip[:, 1] - R) / np.where(below, -u[:, 1], 1.0), np.inf)
        length = np.where(below, np.minimum(length, R + np.maximum(reach, 0.0)), length)
    centre = hip + (length - R)[:, None] * u
    segs = [np.stack([hip, centre + R * u], axis=1)]  # the axis, to the sole's middle
    if R > 0:
        n = np.stack([u[:, 1], -u[:, 0]], axis=1)  # u turned a quarter
        half = min(math.pi / 2, max(0.5, 0.15 / R))  # a large foot: only its sole's middle
        psi = np.linspace(-half, half, FOOT_SEGMENTS + 1)
        pts = (centre[:, None, :] + R * (np.cos(psi)[None, :, None] * u[:, None, :]
                                         + np.sin(psi)[None, :, None] * n[:, None, :]))
        segs += [np.stack([pts[:, j], pts[:, j + 1]], axis=1) for j in range(FOOT_SEGMENTS)]
    return np.stack(segs, axis=1)


def _leg_colours(cls, R):
    return (cls,) * (1 + (FOOT_SEGMENTS if float(R) > 0 else 0))


# ------------------------------------------------------------------ the running biped
def running_stick_figure(traj) -> StickFigure:
    """The running biped's stride (McGeer 1989, figure 1's geometry) from a
    :class:`jaxgait.running.CycleTrajectory` (:func:`jaxgait.running.stride_trajectory`, or
    one stored and loaded).

    Flight: leg C (took off) points from the hip along ``−(cos θ_C, sin θ_C)``, leg F along
    ``(cos θ_F, sin θ_F)`` (in the chart's ``(x, y)`` = (normal, along)), each at its relaxed
    length ``1 + l_θ θ`` of eq 16 in the role it has next (leg F: θ_F − π).  Stance: the
    landed leg (old F) at the stance length ``l_C`` and angle θ of the stance chart (eq 61:
    foot centre at ``(R, y_c)``, the contact point below it), the other swinging at its
    relaxed length, shortened to clear the ground.  Leg A is the leg that took off at the
    stride's start.
    """
    p = traj.params
    R, l_theta = float(p.R), float(p.l_theta)
    hip_xy = np.asarray(traj.hip, np.float64)          # (normal, along)
    hip = hip_xy[:, ::-1]                               # (along, normal)
    stance = np.asarray(traj.phase) == "stance"
    th_c = np.asarray(traj.theta_c, np.float64)
    th_f = np.asarray(traj.theta_f, np.float64)
    th_s = np.where(stance, np.asarray(traj.stance_theta, np.float64), 0.0)
    l_c = np.where(stance, np.asarray(traj.l_c, np.float64), 1.0)

    def along_normal(x, y):  # chart (normal, along) components → (along, normal)
        return np.stack([y, x], axis=1)

    # leg A (took off): −(cos θ_C, sin θ_C), relaxed length, clear of the ground
    u_a = along_normal(-np.cos(th_c), -np.sin(th_c))
    leg_a = leg_segments(hip, u_a, 1.0 + l_theta * th_c, R, clear=True)
    # leg B (lands): flight (cos θ_F, sin θ_F) at 1 + l_θ(θ_F − π); stance −(cos θ, sin θ), l_C
    u_b = np.where(stance[:, None], along_normal(-np.cos(th_s), -np.sin(th_s)),
                   along_normal(np.cos(th_f), np.sin(th_f)))
    l_b = np.where(stance, l_c, 1.0 + l_theta * (th_f - math.pi))
    leg_b_fl = leg_segments(hip, u_b, l_b, R, clear=True)
    leg_b_st = leg_segments(hip, u_b, l_b, R, clear=False)
    leg_b = np.where(stance[:, None, None, None], leg_b_st, leg_b_fl)
    y_c = hip[:, 0] - (l_c - R) * np.sin(th_s)  # eq 61: foot centre (R, y_c)
    contact = np.where(stance[:, None], np.stack([y_c, np.zeros_like(y_c)], axis=1), np.nan)
    return StickFigure(t=np.asarray(traj.t, np.float64),
                       segments=np.concatenate([leg_a, leg_b], axis=1),
                       colours=_leg_colours(LEG_A, R) + _leg_colours(LEG_B, R), hip=hip,
                       contact=contact)


def _running_refuse(params):
    if math.isfinite(float(params.mu)):
        raise ValueError("the running biped is drawn from its zero-slip stride "
                         "(jaxgait.running.stride_trajectory); a finite mu is not drawn")


def _running_stride(params, state) -> StickFigure:
    from jaxgait.running import stride_trajectory

    _running_refuse(params)
    return running_stick_figure(stride_trajectory(np.asarray(state, np.float64)[:5], params))


RUNNING_DRAWING = Drawing(stride=_running_stride, refuse=_running_refuse)


# ------------------------------------------------------------------ the exact walker
def walker_stick_figure(walker, t, x) -> StickFigure:
    """The walker's step (McGeer 1988; the exact walker's stance, :mod:`jaxgait.walking`)
    from sampled stance states ``x`` ``(T, 4)`` = (θ_C, θ_F, Ω_C, Ω_F) at times ``t``.

    Angles from the surface normal, positive toward the walking direction (``e(θ) = (sin θ,
    cos θ)``): the stance foot's centre rolls to ``(R θ_C, R)``, the hip is ``1 − R`` above it
    along ``e(θ_C)``, the swing leg points along ``e(θ_F)`` (``θ_F = π`` straight down) and is
    shortened to clear the ground where it scuffs (as the paper ignores); the contact point
    is ``(R θ_C, 0)``.  With a torso (``m_T > 0``) a body segment of length ``c_T`` at
    ``θ_T``.  Leg A is the stance leg of the step's start."""
    R = float(walker.R)
    x = np.asarray(x, np.float64)
    th_c, th_f = x[:, 0], x[:, 1]
    e_c = np.stack([np.sin(th_c), np.cos(th_c)], axis=1)
    e_f = np.stack([np.sin(th_f), np.cos(th_f)], axis=1)
    centre = np.stack([R * th_c, np.full_like(th_c, R)], axis=1)
    hip = centre + (1.0 - R) * e_c
    legs = [leg_segments(hip, -e_c, np.ones_like(th_c), R),
            leg_segments(hip, e_f, np.ones_like(th_c), R, clear=True)]
    colours = _leg_colours(LEG_A, R) + _leg_colours(LEG_B, R)
    if float(walker.m_T) > 0:
        th_t = float(walker.theta_T)
        top = hip + float(walker.c_T) * np.array([math.sin(th_t), math.cos(th_t)])
        legs.append(np.stack([hip, top], axis=1)[:, None])
        colours += (BODY,)
    contact = np.stack([R * th_c, np.zeros_like(th_c)], axis=1)
    return StickFigure(t=np.asarray(t, np.float64), segments=np.concatenate(legs, axis=1),
                       colours=colours, hip=hip, contact=contact)


def _walker_stride(params, state) -> StickFigure:
    from jaxgait.walking import ExactWalker, exact_step_trajectory

    model = ExactWalker()
    params = model.validate(params)
    t, x, status = exact_step_trajectory(params.walker, np.asarray(state, np.float64),
                                         params.gamma, options=model.options)
    if status != 0 or t.shape[0] < 2:
        raise ValueError("the walker's step from this state ends without heel strike (it "
                         "falls or runs out of time): nothing to draw")
    return walker_stick_figure(params.walker, t, x)


WALKER_DRAWING = Drawing(stride=_walker_stride)
