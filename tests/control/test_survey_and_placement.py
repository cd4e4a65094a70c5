"""Random-start surveys (McGeer 1989 Table 1, ``jaxgait.gait.survey``) and foot placement
(end of §9, ``jaxgait.control``).

One file on purpose: the runner's survey, the re-solves that verify its families and the
nominal cycle of the placement runs all go through ``gait.find_cycle`` at 2 lanes — the lane
count of the session fixture ``conservative_cycles`` (4 bipeds over 2 workers), so in a
suite run the compiled Newton driver comes from the persistent compilation cache — and the
family checks and the placement tests share one compiled linearisation of the
landing-to-landing map (pytest-xdist's ``--dist loadfile`` keeps a file in one process).
"""
import json
import os
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status, control, gait, running as R, status_kind
from jaxgait.gait import GaitModel

THETA_CT = 0.45
#: the runner's survey: 16 starts of seed 5.  Small for the time budget (the full study, 400
#: starts, is benchmarks/bench_survey.py); seed 5 was picked because its first 16 starts reach
#: all of Table 1's families (half-scissor, 3π, 5π, hill bounce), found by surveying seeds
#: 0–39 at 16 starts each (4 of the 40 did).  What is checked of each family is independent
#: of the survey: a re-solve from a perturbed state, periodicity by a second formulation of
#: the stride (cut at landing instead of take-off), and physics (γ = 0 for a conservative
#: cycle, γ = −θ_CT for the vertical hop).
SURVEY_STARTS, SURVEY_SEED = 16, 5
LANES = dict(chunk_size=2, workers=2)
#: the runner with its default options: the placement's default model for a RunningParams (the
#: same static argument, so the same compiled landing map, as the public calls without model=)
RUNNER = R.RunningModel()


def _batch(params, k):
    """One parameter set as a batch of ``k`` (find_cycle solves a batch of guesses only for a
    batch of problems)."""
    return jax.tree.map(lambda a: np.broadcast_to(np.asarray(a, np.float64), (k,)), params)


# ------------------------------------------------------------------ a toy model: any GaitModel
class SineP(NamedTuple):
    a: float


class Sine(GaitModel):
    """x⁺ = x + a sin x: fixed points x = kπ (nothing pinned, nothing solved)."""

    state_names: ClassVar[tuple] = ("x",)
    param_names: ClassVar[tuple] = ("a",)

    def stride(self, x, p):
        return x + p.a * jnp.sin(x), {"y": x[0]}, jnp.asarray(0, jnp.int32)

    def default_guess(self, p, pinned_value=None):
        return jnp.ones(1), jnp.zeros(())


def test_survey_any_model_finds_the_analytic_fixed_points(tmp_path):
    model, p = Sine(), SineP(a=0.5)
    s = gait.survey(model, p, starts=24, seed=3, ranges={"x": (-7.0, 7.0)}, driver="while",
                    chunk_size=8, progress=False, path=str(tmp_path / "toy"))
    assert s.converged.sum() >= 20
    # every family is a fixed point kπ (analytic), and the families are exactly the distinct
    # k over the converged starts (Newton stops at |sin x| < 1e-10, so |x − kπ| < 2e-10)
    ks = np.round(s.state[s.converged, 0] / np.pi)
    assert len(s.families) == len(np.unique(ks))
    for f in s.families:
        k = round(f.state[0] / np.pi)
        np.testing.assert_allclose(f.state[0], k * np.pi, atol=2e-10)
        assert f.count == int(np.sum(ks == k))
    # the draw is prefix-stable: a smaller survey's starts are the first of a larger one
    g, _ = gait._survey.draw_guesses(model, s.ranges, 10, 3, None)
    np.testing.assert_array_equal(g, s.guesses[:10])
    # saved and loaded: the same families
    t = gait.Survey.load(str(tmp_path / "toy"), model)
    assert [f.count for f in t.families] == [f.count for f in s.families]
    np.testing.assert_array_equal(t.state, s.state)
    # running it again with the same definition resumes (nothing left to compute)
    u = gait.survey(model, p, starts=24, seed=3, ranges={"x": (-7.0, 7.0)}, driver="while",
                    chunk_size=8, progress=False, path=str(tmp_path / "toy"))
    np.testing.assert_array_equal(u.state, s.state)
    with pytest.raises(ValueError, match="another definition"):
        gait.survey(model, p, starts=24, seed=4, ranges={"x": (-7.0, 7.0)}, driver="while",
                    progress=False, path=str(tmp_path / "toy"))
    with pytest.raises(ValueError, match="not unknowns"):
        gait.survey(model, p, starts=4, ranges={"y": (0.0, 1.0)}, progress=False)
    with pytest.raises(ValueError, match="low <= high"):
        gait.survey(model, p, starts=4, ranges={"x": (1.0, 0.0)}, progress=False)


# ------------------------------------------------------------------ the runner's Table 1
@pytest.fixture(scope="module")
def runner_survey():
    model, params = R.running_model(), R.default_params()
    s = gait.survey(model, params, THETA_CT, starts=SURVEY_STARTS, seed=SURVEY_SEED,
                    progress=False, **LANES)
    return model, params, s


def _family(s, lo, hi):
    return [f for f in s.families if f.gait == 0
            and lo < f.outputs["omega_sc_tau0_over_pi"] < hi]


def test_survey_finds_table1_families(runner_survey):
    model, _, s = runner_survey
    wsc = {f.gait_name for f in s.families}
    assert "forward running" in wsc and "hopping in place" in wsc
    # the half-scissor cycle (ω_sc τ0 ≈ π, §4) is the family most starts reach
    half = _family(s, 0.9, 1.2)
    assert half and s.families[0] is half[0] and half[0].status == Status.OK
    assert half[0].count >= 0.25 * s.converged.sum()
    # and the long-jump families, one and two full scissor cycles more in flight (3π, 5π)
    assert _family(s, 2.8, 3.3) and _family(s, 4.8, 5.3)
    # the hill bounce: legs on one line, no rotation, γ = −θ_CT (the stance leg vertical);
    # one family although its members hop at different heights l̇_C
    (hop,) = [f for f in s.families if f.gait_name == "hopping in place"]
    np.testing.assert_allclose(hop.solved, -THETA_CT, atol=1e-8)
    np.testing.assert_allclose(hop.state[[2, 3]], 0.0, atol=1e-8)
    np.testing.assert_allclose(hop.state[1], THETA_CT + np.pi, atol=1e-8)
    # conservative cycles (no flag: no impulse loss, no damping) need no slope (§4)
    for f in s.families:
        if f.status == Status.OK and f.gait == 0:
            assert abs(f.solved) < 1e-8, f.as_dict()
    # every converged start is in exactly one family
    assert sum(f.count for f in s.families) == s.converged.sum()


def test_survey_families_verified(runner_survey):
    from jaxgait.control._placement import _linearise, _takeoff_to_landing

    model, params, s = runner_survey
    reps = np.array([f.state for f in s.families])
    gam = np.array([f.solved for f in s.families])
    # periodicity, by a second formulation of the stride (not the survey's re-stride): cut
    # at landing instead of take-off, each cycle's landing state is a fixed point of the
    # landing-to-landing map, which passes through the cycle's take-off state
    for x, g in zip(reps, gam):
        pg = params.replace(gamma=float(g))
        y, _, _ = _takeoff_to_landing(RUNNER, jnp.asarray(x), pg)
        r = _linearise(RUNNER, y, jnp.zeros(1), pg, ("l_theta",), True)
        assert np.max(np.abs(np.asarray(r.state) - np.asarray(y))) < 1e-8
        assert np.max(np.abs(np.asarray(r.stride.takeoff_state) - x)) < 1e-8
    # re-solved from each family's state perturbed by 1e-4 (free entries; γ by 1e-5): Newton
    # returns to the same cycle (isolated fixed points), to the clustering key's tolerance
    rng = np.random.default_rng(0)
    k = len(reps)
    pad = np.arange(k)
    guess = reps[pad] + 1e-4 * rng.standard_normal((k, 5)) * (np.arange(5) > 0)
    sol = gait.find_cycle(model, _batch(params, k), THETA_CT, guess=guess,
                          solved_guess=gam[pad] + 1e-5 * rng.standard_normal(k),
                          progress=False, **LANES)
    for i in range(k):
        f = s.families[pad[i]]
        assert int(sol.status[i]) == f.status
        key = model.survey_key(np.asarray(sol.state[i]), float(sol.solved[i]), int(sol.gait[i]))
        rep = model.survey_key(f.state, f.solved, f.gait)
        assert np.max(np.abs(key - rep)) < 1e-6


def test_survey_reports_flags_in_words(runner_survey):
    _, _, s = runner_survey
    summ = s.summary()
    words = {f["status"] for f in summ["families"]}
    assert words <= {"converged", "negative impulse", "swing foot touches down before lift-off"}
    for f in s.families:
        if f.status == R.RunningStatus.NEGATIVE_IMPULSE:
            assert f.outputs["impulse"] < -1e-6  # the ground would have to pull
    # issue 28: a start that did not converge (kind fatal, from the registry) carries no
    # numbers; a converged or flagged one does
    kind = np.array([status_kind(int(c)) for c in s.status])
    failed = kind == "fatal"
    assert failed.any() and (~failed).any() and s.done.all()
    assert np.all(np.isfinite(s.state[~failed])) and np.all(np.isfinite(s.solved[~failed]))
    for name, a in [("state", s.state), ("solved", s.solved)] + list(s.outputs.items()):
        assert np.all(np.isnan(a[failed])), name
    # (an output of a cycle may be NaN by its definition: hopping in place has no specific
    # resistance, s = 0)
    assert np.all(np.isfinite(s.outputs["impulse"][~failed]))


# ------------------------------------------------------------------ foot placement
@pytest.fixture(scope="module")
def stable_cycle():
    """The K_hip = 0.35 biped (passively stable, README locus) at θ_CT = 0.45, solved at the
    survey's 2 lanes (2 copies of the default guess)."""
    p = R.default_params().replace(K_hip=0.35)
    model = R.running_model()
    x0, _ = model.default_guess(p, THETA_CT)
    sol = gait.find_cycle(model, _batch(p, 2), THETA_CT, guess=np.tile(np.asarray(x0), (2, 1)),
                          progress=False, **LANES)
    cyc = jax.tree.map(lambda a: a[0], sol)
    assert int(cyc.status) == Status.OK
    pg = p.replace(gamma=float(cyc.solved))
    from jaxgait.control._placement import _takeoff_to_landing  # jitted (shared with the runs)

    y0, d0, st = _takeoff_to_landing(RUNNER, cyc.state, pg)
    assert int(st) == Status.OK
    return p, pg, cyc, np.asarray(y0), float(d0)


def test_landing_map_fixed_point_and_linearisation(stable_cycle):
    _, pg, cyc, y0, d0 = stable_cycle
    lin = control.linearise_landing(y0, pg)
    # the cycle's landing state is a fixed point of the landing-to-landing map, its step the
    # stride s, and the map passes through the cycle's take-off state (integration ~1e-10)
    np.testing.assert_allclose(np.asarray(lin.state), y0, atol=1e-9)
    np.testing.assert_allclose(float(lin.step), float(cyc.stride.s), atol=1e-9)
    np.testing.assert_allclose(np.asarray(lin.stride.takeoff_state), np.asarray(cyc.state),
                               atol=1e-9)
    # A is similar to ∇S (same stride, cut elsewhere): the same eigenvalues
    z_a = np.sort_complex(np.linalg.eigvals(np.asarray(lin.A)))
    z_s = np.sort_complex(np.asarray(cyc.modes.eigenvalues))
    np.testing.assert_allclose(z_a, z_s, atol=1e-7)
    # central differences of the map (h = 1e-5: truncation ~h² f''' ≈ 1e-9, rounding
    # ~1e-12/h ≈ 1e-7 with the events' ~1e-12 accuracy): agree to 1e-5 relative
    from jaxgait.control._placement import _linearise

    u0 = jnp.zeros(2)
    h = 1e-5
    num = np.zeros((6, 7))
    for j in range(7):
        e = np.zeros(7)
        e[j] = h
        out = []
        for sgn in (1, -1):
            v = np.concatenate([y0, np.asarray(u0)]) + sgn * e
            r = _linearise(RUNNER, jnp.asarray(v[:5]), jnp.asarray(v[5:]), pg,
                           ("l_theta", "T_T"), True)
            out.append(np.concatenate([np.asarray(r.state), [float(r.step)]]))
        num[:, j] = (out[0] - out[1]) / (2 * h)
    exact = np.block([[np.asarray(lin.A), np.asarray(lin.B)],
                      [np.asarray(lin.C)[None], np.asarray(lin.E)[None]]])
    np.testing.assert_allclose(exact, num, atol=1e-5 * np.max(np.abs(exact)))


def test_place_foot_hits_target(stable_cycle):
    _, pg, _, y0, d0 = stable_cycle
    for target in (0.99 * d0, 1.01 * d0):
        pl = control.place_foot(y0, pg, target)
        assert pl.status in (Status.OK, R.RunningStatus.NEGATIVE_IMPULSE), pl.status_word
        # the landing map evaluated afresh at the control found (in stance; the flight with
        # the nominal parameters, as place_foot's default) lands on the target
        from jaxgait.control._placement import _linearise

        r = _linearise(RUNNER, jnp.asarray(y0), pl.u, pg, ("l_theta",), True)
        assert abs(float(r.step) - target) < 1e-9
        # the first Newton step is the linearised estimate: close to, not equal to, the answer
        assert abs(pl.linear_delta[0] - pl.delta[0]) < 0.2 * abs(pl.delta[0])
    with pytest.raises(ValueError, match="controls"):
        control.place_foot(y0, pg, d0, controls=("K_hip",))


def test_placement_on_the_gait_layer(stable_cycle):
    """The landing map is the model's (``RunningModel.landing_stride``): ``model=`` gives what
    the params' default model gives, the deprecated ``options=`` warns (at the caller) and
    gives the same bit for bit, both at once is refused, a model without a landing map too."""
    import warnings

    from jaxgait import SolveError

    _, pg, _, y0, d0 = stable_cycle
    ref = control.linearise_landing(y0, pg)
    new = control.linearise_landing(y0, pg, model=R.RunningModel())
    with pytest.warns(DeprecationWarning, match=r"model=RunningModel\(options\)") as rec:
        old = control.linearise_landing(y0, pg, options=R.StrideOptions())
    assert rec[0].filename == __file__
    for a, b, c in zip(jax.tree.leaves(ref), jax.tree.leaves(new), jax.tree.leaves(old)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        np.testing.assert_array_equal(np.asarray(a), np.asarray(c))
    # the public method and the control layer's jitted call are one map (eager vs jitted:
    # rounding)
    direct = R.RunningModel().landing_stride(jnp.asarray(y0), pg)
    np.testing.assert_allclose(np.asarray(direct.state), np.asarray(ref.state), atol=1e-12)
    with pytest.raises(ValueError, match="not both"):
        control.place_foot(y0, pg, d0, model=R.RunningModel(), options=R.StrideOptions())
    with pytest.raises(ValueError, match="landing-to-landing map"):
        control.place_foot(y0, pg, d0, model=Sine())
    assert gait.supports(R.RunningModel(), gait.LandingMap)
    assert not gait.supports(Sine(), gait.LandingMap)
    with pytest.raises(NotImplementedError, match="Sine has no landing-to-landing map"):
        gait.hooks(Sine()).landing_stride(jnp.zeros(1), SineP(a=0.5))
    # the old members of GaitModel: deprecated one release, the same answers
    with pytest.warns(DeprecationWarning, match="GaitModel.has_landing_map"):
        assert not Sine().has_landing_map
    assert gait.default_model(pg) == R.RunningModel()
    with pytest.raises(ValueError, match="SineP have no default model"):
        gait.default_model(SineP(a=0.5))
    # throw=: a placement cut off after its first stride (MAX_ITERATIONS) raises, naming the
    # status in words; the converged one does not
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = control.place_foot(y0, pg, 0.99 * d0, throw=True)
    assert ok.status == Status.OK
    cut = control.place_foot(y0, pg, 1.01 * d0, max_iterations=1)
    assert cut.status == Status.MAX_ITERATIONS
    with pytest.raises(SolveError, match="foot placement failed .*max iterations"):
        control.place_foot(y0, pg, 1.01 * d0, max_iterations=1, throw=True)


def test_stepping_stones_lands_on_every_stone(stable_cycle):
    p, _, cyc, _, d0 = stable_cycle
    # a random course of 6 stones, gaps within ±0.4 % of the stride (spread 0.2 %, clipped
    # at 2σ); Newton placement with l_θ, T_T stabilising the zero dynamics (LQR).  (Without
    # the stabilisation such runs fall within ~12 stones, with it they cross 30:
    # benchmarks/bench_survey.py.)
    stones = control.random_stones(d0, 6, spread=0.002, seed=0)
    run = control.stepping_stones(p, stones, cycle=cyc, progress=False)
    assert np.all(np.isfinite(run.placement_error)), run.status_counts()
    # every stone within 1e-9 (Newton's tol 1e-10 on the step; a footfall adds up 6 steps)
    assert run.max_error < 1e-9
    np.testing.assert_allclose(run.footfalls, stones, atol=1e-9)
    # without control the same course is missed by much more (the gaps are not the stride)
    free = control.stepping_stones(p, stones, cycle=cyc, method="open", progress=False)
    assert free.max_error > 1e-3


def test_cli_survey(runner_survey, tmp_path, capsys):
    from jaxgait.cli import main

    model, _, s = runner_survey
    out = str(tmp_path / "sv")
    # the fixture's survey saved where the command writes: the command resumes it (the
    # same definition: nothing left to compute) and reports it
    s.save(out)
    assert main(["survey", "--starts", str(SURVEY_STARTS), "--seed", str(SURVEY_SEED),
                 "--out", out, "--json"]) == 0
    summ = json.loads(capsys.readouterr().out)
    assert [f["count"] for f in summ["families"]] == [f.count for f in s.families]
    assert {f["gait"] for f in summ["families"]} == {f.gait_name for f in s.families}
    assert os.path.exists(out + ".npz") and os.path.exists(out + ".json")
    # in words
    assert main(["survey", "--starts", str(SURVEY_STARTS), "--seed", str(SURVEY_SEED),
                 "--out", out]) == 0
    text = capsys.readouterr().out
    assert "half-scissor running" in text and "vertical bouncing on a steep hill" in text
    assert "ω_sc τ0 ≈ 5π" in text
    # usage errors: exit 2, one line, before any computing
    assert main(["survey", "--range", "theta_c=0:1", "--out", out]) == 2
    assert "pinned" in capsys.readouterr().err
    assert main(["survey", "--seed", str(SURVEY_SEED + 1), "--starts", "16", "--out", out]) == 2
    assert "another definition" in capsys.readouterr().err
