"""The core GaitModel and the capabilities a model opts into (issue 29 item 2).

A model with none (``PinnedAffine``: x⁺ = diag(a, q)·x + (b0, b1), x0 pinned, b0 solved; its
cycle in closed form b0 = (1 − a)·x0, x1 = b1/(1 − q)) solves, continues and surveys with the
defaults; a model that declares a capability and misses one of its abstract members is refused
at construction; the old optional members of GaitModel warn and give the defaults; a model
written before the capabilities keeps its hooks (``Affine.family_outputs`` in test_layer's
family test, ``TwoGaits.classify`` in its gait filter test).
"""
from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, gait, running, slip, walking
from jaxgait.gait import (CAPABILITIES, FamilyOutputs, GaitKinds, GaitModel, LandingMap,
                          LighterIterations, ResumableStride, SurveyKeys, hooks, supports)
from toy_models import Affine, P, PinnedAffine

BASE = P(a=0.3, q=0.5, b0=0.0, b1=-2.0)


def closed_form(p, x0):
    return np.array([x0, p.b1 / (1 - p.q)]), (1 - p.a) * x0


def test_a_model_without_capabilities_solves_continues_and_surveys():
    m = PinnedAffine()
    assert not any(supports(m, c) for c in CAPABILITIES)
    sol = gait.find_cycle(m, BASE, 0.5, driver="queue", progress=False)
    x, b0 = closed_form(BASE, 0.5)
    assert int(sol.status) == Status.OK and int(sol.gait) == 0
    np.testing.assert_allclose(np.asarray(sol.state), x, atol=1e-12)
    np.testing.assert_allclose(float(sol.solved), b0, atol=1e-12)
    # a family in the pinned coordinate: no outputs recorded, ends at the range's end
    fam = gait.trace_family(m, "x0", 0.2, 0.8, BASE, ds=0.2, max_steps=20)
    assert fam.outputs == {} and "end of the range" in fam.end
    np.testing.assert_allclose(fam.solved, (1 - BASE.a) * fam.p, atol=1e-12)
    np.testing.assert_allclose(fam.states[:, 1], BASE.b1 / (1 - BASE.q), atol=1e-12)
    # a survey with the default ranges (boxes around the default guess) and key (the state
    # and the solved parameter): one family, the closed-form cycle, of the one default gait
    s = gait.survey(m, BASE, 0.5, starts=6, seed=1, driver="while", chunk_size=8,
                    progress=False)
    g0, s0 = m.default_guess(BASE, 0.5)
    assert s.ranges == {"x1": (float(g0[1]) - 0.1, float(g0[1]) + 0.1),
                        "b0": (float(s0) - 0.1, float(s0) + 0.1)}
    assert s.converged.all() and len(s.families) == 1
    f = s.families[0]
    assert f.count == 6 and f.gait_name == "periodic gait" and f.outputs == {}
    np.testing.assert_allclose(f.state, x, atol=1e-12)
    np.testing.assert_allclose(f.solved, b0, atol=1e-12)


def _affine(*bases, **members):
    """A class on ``bases`` with Affine's map and ``members``."""
    body = {"state_names": ("x0", "x1"), "param_names": ("a", "q", "b0", "b1"),
            "__annotations__": {"state_names": ClassVar[tuple], "param_names": ClassVar[tuple]},
            "stride": Affine.stride, "default_guess": Affine.default_guess, **members}
    return type("Declared", bases, body)


@pytest.mark.parametrize("capability, missing", [
    (ResumableStride, "stride_start"), (LighterIterations, "for_iterations"),
    (GaitKinds, "classify"), (FamilyOutputs, "family_outputs"),
    (SurveyKeys, "survey_ranges"), (LandingMap, "landing_stride")])
def test_a_declared_capability_missing_a_method_is_refused_at_construction(capability,
                                                                            missing):
    with pytest.raises(TypeError, match=f"abstract.*{missing}"):
        _affine(capability)()
    # a plain GaitModel needs only its own two
    with pytest.raises(TypeError, match="abstract.*stride"):
        type("Bare", (GaitModel,), {})()


def test_a_declared_capability_checks_its_names():
    resumable = {"stride_start": lambda self: None,
                 "advance": lambda self, x, p, prog, **kw: (prog, self.stride(x, p))}
    with pytest.raises(ValueError, match="phases must name at least one phase"):
        _affine(ResumableStride, **resumable)()
    assert _affine(ResumableStride, phases=("one",), **resumable)().phases == ("one",)
    with pytest.raises(ValueError, match="gait_names must name at least one gait"):
        _affine(GaitKinds, classify=lambda self, x, s, o: jnp.int32(0))()
    with pytest.raises(ValueError, match="landing_state_names must name"):
        _affine(LandingMap, landing_stride=lambda self, y, p, **kw: None,
                takeoff_to_landing=lambda self, x, p: None)()


def test_declared_and_undeclared_hooks_give_the_same_families():
    """The family output Affine defines without declaring FamilyOutputs, and the same method
    declared: one result (and the declared one's defaults are the capability-less ones)."""
    declared = _affine(FamilyOutputs, family_outputs=Affine.family_outputs)()
    assert supports(declared, FamilyOutputs) and supports(Affine(), FamilyOutputs)
    assert declared.family_stop({}) is None and declared.regime({}) is None
    a = gait.trace_family(Affine(), "a", 0.0, -0.4, P(0.3, 0.5, 1.0, -2.0), ds=0.2,
                          max_steps=10)
    b = gait.trace_family(declared, "a", 0.0, -0.4, P(0.3, 0.5, 1.0, -2.0), ds=0.2,
                          max_steps=10)
    np.testing.assert_array_equal(a.outputs["norm"], b.outputs["norm"])
    np.testing.assert_array_equal(a.states, b.states)


def test_the_old_members_warn_and_give_the_defaults():
    m = PinnedAffine()
    x = np.array([0.5, -4.0])
    for name, args, default in [("phases", None, ()), ("coarse_dt_scale", None, 1.0),
                                ("gait_names", None, ("periodic gait",)),
                                ("landing_state_names", None, ()),
                                ("has_landing_map", None, False),
                                ("survey_ranges", (), {}), ("family_outputs", ({}, BASE), {}),
                                ("family_stop", ({},), None), ("phase_durations", ({},), None),
                                ("survey_key", (x, 0.35, 0), np.append(x, 0.35))]:
        with pytest.warns(DeprecationWarning, match=f"jaxgait.gait.GaitModel.{name} is "
                                                    "deprecated"):
            old = getattr(m, name)
        new = getattr(hooks(m), name)
        if args is not None:
            old, new = old(*args), new(*args)
        np.testing.assert_equal(old, default)
        np.testing.assert_equal(new, default)
    with pytest.warns(DeprecationWarning, match="GaitModel.for_iterations"):
        assert m.for_iterations() is m
    assert hooks(m).for_iterations() is m
    # a whole stride in one advance, as the stride itself
    prog = hooks(m).stride_start()
    assert int(hooks(m).stage(prog)) == 0
    prog, (xn, _, st) = hooks(m).advance(jnp.asarray(x), BASE, prog)
    np.testing.assert_array_equal(np.asarray(xn), np.asarray(m.stride(jnp.asarray(x), BASE)[0]))
    assert int(hooks(m).stage(prog)) == 1


def test_the_built_in_models_declare_what_they_implement():
    runner = running.RunningModel()
    assert all(supports(runner, c) for c in CAPABILITIES)
    for m in (walking.ExactWalker(), walking.ExactWalkerAtSlope(), slip.SlipModel()):
        assert not any(supports(m, c) for c in CAPABILITIES), type(m).__name__
    # the runner's own members are what the drivers read
    assert hooks(runner).phases == ("flight", "stance") and hooks(runner).coarse_dt_scale == 2.0
    assert hooks(runner).for_iterations() == runner.for_iterations() != runner
    with pytest.raises(ValueError, match="capability must be one of ResumableStride"):
        supports(runner, GaitModel)
