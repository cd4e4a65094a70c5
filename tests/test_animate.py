"""Animations (``jaxgait.plotting.animate``, issue 30 item 4) and the models' drawings.

The running biped's frames are checked on the stored figure-2 cycle
(``studies/results/identify_figure2_no_6.0_post.npz``: a recorded
:class:`jaxgait.running.CycleTrajectory`, so nothing compiles) against the trajectory itself
and the stance chart's geometry (McGeer 1989 eq 61: foot centre at ``(R, y_c)``, the hip
``l_C − R`` from it along ``(cos θ, sin θ)``), computed here independently.  The walker's
drawing is checked against the body positions of :mod:`jaxgait.walking` (``key_points``), and
one recorded exact step against the heel-strike geometry.
"""
from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pytest

from jaxgait import plotting, running
from jaxgait.models import StickFigure, get_model, running_stick_figure, walker_stick_figure

RESULTS = pathlib.Path(__file__).resolve().parents[1] / "studies" / "results"
POST = "identify_figure2_no_6.0_post"


@pytest.fixture(scope="module")
def fig2():
    """The figure-2 cycle's stored trajectory (one stride, flight then stance)."""
    post = dict(np.load(RESULTS / f"{POST}.npz"))
    info = json.loads((RESULTS / f"{POST}.json").read_text())
    return running.CycleTrajectory(
        **{k[5:]: v for k, v in post.items() if k.startswith("traj_")},
        tau_b=info["traj_tau_b"], tau0=info["traj_tau0"],
        params=running.RunningParams.create(**info["trajectory_params"]))


def _chart(traj, tq):
    """Independent of the drawing: the hip (along, up) and, in stance, the contact point's
    position along the ground (eq 61) at times ``tq`` of one stride, by ``np.interp``."""
    R = float(traj.params.R)
    t = np.asarray(traj.t)
    hip = np.stack([np.interp(tq, t, traj.hip[:, 1]), np.interp(tq, t, traj.hip[:, 0])], 1)
    stance = np.asarray(traj.phase) == "stance"
    th, l = np.asarray(traj.stance_theta), np.asarray(traj.l_c)
    y_c = traj.hip[stance, 1] - (l[stance] - R) * np.sin(th[stance])
    contact = np.interp(tq, t[stance], y_c)
    return hip, contact, tq > traj.tau_b


def _centre(axis, R):
    """The foot centre of leg axes ``(…, 2, 2)`` (hip → the sole's middle): R back from the
    end."""
    u = axis[..., 1, :] - axis[..., 0, :]
    return axis[..., 1, :] - R * u / np.linalg.norm(u, axis=-1, keepdims=True)


def test_running_frames_follow_the_trajectory_and_the_stance_chart(fig2):
    fig = running_stick_figure(fig2)
    fr = plotting.animation_frames(fig, strides=2, frames_per_stride=10)
    assert len(fr) == 21 and fr.strides == 2
    np.testing.assert_allclose(fr.t[-1], 2 * fig2.tau0, rtol=1e-12)
    R = float(fig2.params.R)
    assert R > 0  # the identified biped has round feet: the foot's arc is drawn
    stride_length = fig2.hip[-1, 1] - fig2.hip[0, 1]
    for k in (0, 1):
        sel = (fr.stride == k) & (fr.t > k * fig2.tau0 + 1e-9) & \
              (fr.t < (k + 1) * fig2.tau0 - 1e-9)
        tq = fr.t[sel] - k * fig2.tau0
        hip, y_c, stance = _chart(fig2, tq)
        shift = np.array([k * stride_length, 0.0])
        np.testing.assert_allclose(fr.hip[sel], hip + shift, atol=1e-12)
        contact = fr.contact[sel]
        assert stance.any() and (~stance).any()
        assert np.all(np.isnan(contact[~stance]))
        np.testing.assert_allclose(contact[stance, 0], y_c[stance] + k * stride_length,
                                   atol=1e-9)
        np.testing.assert_array_equal(contact[stance, 1], 0.0)
        # the landed leg's foot centre, R back from its axis' end, is R above the contact
        legs = fr.colours[sel]
        lands = StickFigure.LEG_B if k == 0 else StickFigure.LEG_A
        first = np.argmax(legs[0] == lands)
        assert np.all(legs[:, first] == lands)
        # (frames interpolate the axis' end linearly between samples 0.0125 apart, the
        # centre derived from it is second order: 1e-4 ≫ that error ≈ 6e-6, ≪ R ≈ 0.1)
        centre = _centre(fr.segments[sel][stance, first], R)
        np.testing.assert_allclose(centre[:, 0], contact[stance, 0], atol=1e-4)
        np.testing.assert_allclose(centre[:, 1], R, atol=1e-4)
    # each physical leg keeps its colour: the roles swap from one stride to the next
    c0, c1 = fr.colours[fr.stride == 0][0], fr.colours[fr.stride == 1][0]
    np.testing.assert_array_equal(c0, 1 - c1)


def test_axis_limits_hold_every_point(fig2):
    fr = plotting.animation_frames(running_stick_figure(fig2), strides=3,
                                   frames_per_stride=8)
    (x0, x1), (y0, y1) = fr.limits
    pts = np.concatenate([fr.segments.reshape(-1, 2), fr.hip,
                          fr.contact[np.isfinite(fr.contact[:, 0])]])
    assert np.all((pts[:, 0] > x0) & (pts[:, 0] < x1) & (pts[:, 1] > y0) & (pts[:, 1] < y1))
    assert y0 < 0 < y1  # the ground line is inside


def test_gif_has_one_image_per_frame(fig2, tmp_path):
    from PIL import Image

    out = tmp_path / "cycle.gif"
    anim = plotting.animate(figures=running_stick_figure(fig2), strides=1,
                            frames_per_stride=6, fps=10, out=out, dpi=20)
    assert len(anim.frames_data) == 7
    with Image.open(out) as im:
        assert im.n_frames == 7
        assert im.info["duration"] == 100  # 1000 / fps ms


def test_a_model_without_drawing_and_bad_outputs_are_refused(fig2, tmp_path, monkeypatch):
    import jaxgait._animate as A

    slip = get_model("slip")
    assert slip.drawing is None
    with pytest.raises(ValueError, match="'slip'.*no drawing"):
        plotting.animate(slip, slip.make({})[1], np.ones(1), out=tmp_path / "a.gif")
    with pytest.raises(ValueError, match="out must end in one of .gif, .mp4"):
        plotting.animate(figures=running_stick_figure(fig2), out=tmp_path / "a.png")
    monkeypatch.setattr(A.shutil, "which", lambda name: None)
    with pytest.raises(ValueError, match="needs ffmpeg.*write a .gif"):
        plotting.check_animation_output(tmp_path / "a.mp4")
    monkeypatch.setattr(A.shutil, "which", lambda name: "/usr/bin/" + name)
    assert plotting.check_animation_output(tmp_path / "a.mp4") == ".mp4"
    with pytest.raises(ValueError, match="does not exist"):
        plotting.check_animation_output(tmp_path / "no" / "a.gif")
    with pytest.raises(ValueError, match="finite mu is not drawn"):
        plotting.stride_figures("running", running.RunningParams.create(mu=0.6), np.zeros(6))
    with pytest.raises(ValueError, match="frames_per_stride"):
        plotting.animation_frames(running_stick_figure(fig2), frames_per_stride=0)


def test_walker_drawing_is_the_bodies_geometry():
    import jax.numpy as jnp

    from jaxgait.walking import WalkerParams
    from jaxgait.walking._bodies import key_points

    p = WalkerParams(R=0.3, m_T=0.2, c_T=0.4, theta_T=0.1)
    x = np.array([[-0.3, math.pi + 0.3, 0.4, -0.2], [0.05, math.pi - 0.6, 0.3, 1.0],
                  [0.3, math.pi - 0.3, 0.3, 0.1]])
    fig = walker_stick_figure(p, np.array([0.0, 1.0, 2.0]), x)
    for k, xk in enumerate(x):
        fc, hip, swing = (np.asarray(a) for a in key_points(
            p, jnp.asarray([xk[0], xk[1], 0.1])))
        np.testing.assert_allclose(fig.hip[k], hip, atol=1e-14)
        np.testing.assert_allclose(_centre(fig.segments[k, 0], 0.3), fc, atol=1e-14)
        np.testing.assert_allclose(fig.contact[k], [fc[0], 0.0], atol=1e-14)
        swing_centre = _centre(fig.segments[k, fig.colours.index(StickFigure.LEG_B)], 0.3)
        if swing[1] >= 0.3:  # clear of the ground: drawn at full length
            np.testing.assert_allclose(swing_centre, swing, atol=1e-14)
        else:  # scuffing (mid-stance): shortened to touch the ground
            np.testing.assert_allclose(swing_centre[1], 0.3, atol=1e-14)
    assert fig.colours[-1] == StickFigure.BODY
    np.testing.assert_allclose(fig.segments[:, -1, 1] - fig.hip,
                               np.tile(0.4 * np.array([math.sin(0.1), math.cos(0.1)]), (3, 1)))


def test_a_recorded_walker_step_ends_at_heel_strike():
    """One exact step recorded (the walker's drawing): it starts at the given state and ends
    with both feet on the ground (the swing foot's centre R above it: heel strike)."""
    from jaxgait.walking import ExactWalker, ExactWalkerParams, WalkerParams

    model = ExactWalker()
    params = ExactWalkerParams(walker=WalkerParams(), gamma=0.0)
    x0, gamma = model.default_guess(params, 0.3)  # the linearised cycle at α0 = 0.3
    params = ExactWalkerParams(walker=WalkerParams(), gamma=float(gamma))
    figs = plotting.stride_figures("walking", params, np.asarray(x0), strides=2)
    assert len(figs) == 2 and figs[0] is figs[1]  # a cycle: drawn once, repeated
    f = figs[0]
    R = float(params.walker.R)
    alpha = float(x0[0])
    np.testing.assert_allclose(f.contact[0, 0], -R * alpha, atol=1e-14)
    swing_centre = _centre(f.segments[-1, f.colours.index(StickFigure.LEG_B)], R)
    np.testing.assert_allclose(swing_centre[1], R, atol=1e-9)
    assert 1.0 < f.duration < 10.0


def test_a_model_of_ones_own_with_a_drawing_is_animated():
    """A spec with a :class:`~jaxgait.models.Drawing` (here a toy: the hip moves at unit speed
    over a stride of unit period, one leg to a contact point at the stride's middle, no role
    swap): strides joined where the hips meet, so the hip is at ``t`` and the contact at
    ``floor(t) + 0.5`` along the ground."""
    from jaxgait.models import Drawing, ModelSpec

    def stride(params, state):
        t = np.linspace(0.0, 1.0, 5)
        hip = np.stack([t + 3.0, np.ones_like(t)], 1)  # its own frame: starts at 3
        foot = np.stack([np.full_like(t, 3.5), np.zeros_like(t)], 1)
        return StickFigure(t=t, segments=np.stack([hip, foot], 1)[:, None], colours=(0,),
                           hip=hip, contact=foot, alternate=False)

    spec = ModelSpec(name="toy_drawn", title="toy", citation="", parameters=(),
                     make=lambda values: (None, None), drawing=Drawing(stride=stride))
    fr = plotting.stride_figures(spec, None, np.zeros((3, 1)))
    frames = plotting.animation_frames(fr, frames_per_stride=4)
    assert len(frames) == 13 and frames.strides == 3
    np.testing.assert_allclose(frames.hip[:, 0] - frames.hip[0, 0], frames.t, atol=1e-12)
    expect = np.minimum(np.floor(frames.t + 1e-9), 2) + 0.5 + frames.hip[0, 0]
    np.testing.assert_allclose(frames.contact[:, 0], expect, atol=1e-12)
    assert np.all(frames.colours == 0)  # no role swap: one colour throughout
