"""The stored parameter-study families of ``studies/running_figures.py`` (the data of
``notebooks/running_parameters.ipynb``, McGeer 1989 figures 3, 4, 6–14, 19, 20–23).

Nothing compiles a stride here: the families are read back with ``GaitFamily.load`` and
checked against the study's own list (the stored results are those of the script as it is)
and against physics computed here independently — the scissor frequency of eq 64 from each
point's parameters, held at its start along the constant-scissor paths (§12.2–12.4); a
conservative family stays on level ground with a speed multiplier at 1 (§6); the
specific resistance is sin γ (eq 7); a branch that ended early says why.
"""
from __future__ import annotations

import importlib.util
import json
import math
import pathlib
import sys

import numpy as np
import pytest

from jaxgait.gait import GaitFamily

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "running_figures.py"
STORE = ROOT / "studies" / "results" / "running_figures"
TABLE1 = {"r_gyr": 1 / 3, "c": 0.7, "w": 0.0, "m_T": 0.8, "K_hip": 0.2}


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("running_figures", STUDY)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def manifest():
    return json.loads((STORE / "manifest.json").read_text())


def _omega_sc(K_hip, m_T, r_gyr, c, w):
    """Eq 64, written out here: ω_sc² = 2 K_hip / (m_leg (r_gyr² + (1 − c)² + w²))."""
    m_leg = 0.5 * (1.0 - np.asarray(m_T))
    return np.sqrt(2.0 * np.asarray(K_hip) / (m_leg * (np.asarray(r_gyr) ** 2
                                                       + (1.0 - np.asarray(c)) ** 2
                                                       + np.asarray(w) ** 2)))


def test_every_family_is_stored_as_the_script_specifies(study, manifest):
    assert not manifest.get("failed"), manifest.get("failed")
    names = [s.name for s in study.families()]
    assert sorted(names) == sorted(manifest["families"])
    for s in study.families():
        assert study._stored(manifest, s), f"{s.name}: stored with another specification"


def test_stored_families_read_back_with_their_manifest_entries(manifest):
    for name, e in manifest["families"].items():
        fam = GaitFamily.load(str(STORE / name))
        assert fam.param == e["param"] and len(fam.p) == e["points"], name
        assert [fam.p.min(), fam.p.max()] == pytest.approx(e["p_reached"]), name
        assert fam.end == e["end"], name
        # each branch either reaches the end of its range or says where and why it ended
        # (a physical end, not the step budget)
        if fam.stop_reason in ("p_max", "p_min"):
            assert abs(fam.p[-1] - e["p_to"]) < 1e-9, name
        else:
            assert fam.stop_reason != "max_steps", (name, fam.end)
            assert f"at {e['param']} = " in fam.end, (name, fam.end)


def test_scissor_frequency_and_specific_resistance_from_the_stored_cycles(manifest):
    """The stored ω_sc and SR against eq 64 and eq 7 computed here; on the constant-scissor
    paths ω_sc stays at its start value — Table 1's, 4.4598, for figs 21–23 — while K_hip
    moves."""
    table1 = _omega_sc(**TABLE1)
    assert 2 * math.pi / table1 == pytest.approx(1.41, abs=5e-3)  # §6: "1.41"
    for name, e in manifest["families"].items():
        fam = GaitFamily.load(str(STORE / name))
        pars = {k: np.full(len(fam.p), e["params"][k]) for k in ("m_T", "r_gyr", "c", "w")}
        if e["param"] in pars:
            pars[e["param"]] = fam.p
        ours = _omega_sc(fam.outputs["K_hip"], **pars)
        np.testing.assert_allclose(e["derived"]["omega_sc"], ours, rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(e["derived"]["specific_resistance"], np.sin(fam.gamma),
                                   rtol=1e-12, atol=1e-15, err_msg=name)
        if e["constant_scissor"]:
            assert np.ptp(fam.outputs["K_hip"]) > 0.05, name  # the path did move K_hip
            np.testing.assert_allclose(ours, ours[0], rtol=1e-12, err_msg=name)
            if name != "fig23_fast":
                assert ours[0] == pytest.approx(table1, rel=1e-12), name
    fast = manifest["families"]["fig23_fast"]["derived"]["omega_sc"][0]
    assert fast == pytest.approx(math.sqrt(2) * table1, rel=1e-12)  # K_hip 0.4 for 0.2


def test_conservative_families_stay_level_with_a_speed_multiplier_at_one(manifest):
    """No damping, thrust, torque: the cycle needs no slope and the speed mode is neutral
    (§6); stance damping (fig 9) moves it inside the unit circle and tilts the slope."""
    dissipative = ("d_leg", "d_hip", "l_theta", "T_T", "w")
    for name, e in manifest["families"].items():
        fam = GaitFamily.load(str(STORE / name))
        active = [k for k in dissipative if e["params"][k] != 0 or e["param"] == k]
        speed = fam.eigenvalues[fam.labels == 0]
        if not active:
            # with nothing dissipative in the model, a slope can only pay for a landing
            # impulse: level, neutral in speed wherever the landing is (numerically) free
            free = fam.outputs["impulse"] < 1e-6
            assert free.sum() >= 2, name
            assert np.abs(fam.gamma[free]).max() < 1e-8, name
            assert np.abs(speed[free] - 1).max() < 1e-6, name
            # the impulse dissipates: a slope pays for it.  (fig8 leaves the symmetric cycle
            # where its totter pair grazes the unit circle, past θ_CT ≈ 0.4765 and at its
            # last point towards low speed; the other conservative families stay on it)
            assert np.all(fam.gamma[~free] > 0), name
            assert free.all() or name.startswith("fig8"), name
    fig9 = GaitFamily.load(str(STORE / "fig9"))
    assert np.all(np.diff(fig9.gamma) > 0)
    assert np.all(np.abs(fig9.eigenvalues[-1][fig9.labels[-1] == 0]) < 1)


def test_figure14_two_slopes_stored_cycles_are_periodic_and_as_specified(study):
    """``studies/two_slopes.py``'s stored pair (figure 14): the slopes and the common speed
    are the script's, τ₀ = τ_b + τ_c, and each recorded stride (``stride_trajectory``, an
    integration of its own) closes on its take-off state relabelled — the stance leg's angle
    at the end is the next take-off's θ_CT — to 1e-8."""
    path = ROOT / "studies" / "two_slopes.py"
    spec = importlib.util.spec_from_file_location("two_slopes", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    stored = json.loads((ROOT / "studies" / "results" / "two_slopes.json").read_text())
    arrays = np.load(ROOT / "studies" / "results" / "two_slopes.npz")
    assert stored["ok"] and stored["w"] == mod.W and stored["speed"] == mod.SPEED
    pairs = (stored["pinned"]["designs"], stored["designs"])
    for designs in pairs:
        assert [d["gamma"] for d in designs] == pytest.approx(list(mod.TARGETS), abs=1e-9)
        for d in designs:
            assert d["tau0"] == pytest.approx(d["tau_b"] + d["tau_c"], rel=1e-12)
            assert d["params"]["w"] == mod.W and d["params"]["l_theta"] == d["l_theta"]
    assert abs(pairs[1][0]["gamma"] - pairs[1][1]["gamma"]) == pytest.approx(0.17, abs=1e-9)
    for k, d in enumerate(pairs[1]):
        assert d["speed"] == pytest.approx(mod.SPEED, abs=1e-9)
        t, th_c, th_f = (arrays[f"d{k}_{key}"] for key in ("t", "theta_c", "theta_f"))
        x0 = np.asarray(d["takeoff_state"])
        assert th_c[0] == pytest.approx(x0[0]) and th_f[0] == pytest.approx(x0[1])
        assert t[-1] == pytest.approx(d["tau0"], abs=1e-9)
        # after the stride the legs swap labels: the new C (old F) leaves at θ_CT again
        assert th_f[-1] - np.pi == pytest.approx(x0[0], abs=1e-8)
        assert th_c[-1] + np.pi == pytest.approx(x0[1], abs=1e-8)


def test_figure19_friction_family_sticks_with_an_impulse_or_slides_without(manifest):
    """Figure 19's stored family (μ, a biped with stance damping): where the stance starts
    sticking ("S …") the Coulomb cone holds the landing impulse and the cycle is the zero-slip
    one whatever μ while it sticks throughout (the same slope and speed at each such μ, no
    friction work); where the foot slides at touchdown ("B …") the impulse is precluded (§11)
    and sliding dissipates."""
    from jaxgait.running import slip_sequence_string

    fam = GaitFamily.load(str(STORE / "fig19"))
    assert manifest["families"]["fig19"]["params"]["d_leg"] > 0
    seqs = [slip_sequence_string(q) for q in fam.outputs["slip_sequence"]]
    sticks = np.array([s.startswith("S") for s in seqs])
    slides = np.array([s.startswith("B") for s in seqs])
    assert sticks.sum() >= 2 and slides.sum() >= 2 and np.all(sticks | slides)
    out = fam.outputs
    assert np.all(out["impulse"][sticks] > 1e-3) and np.all(out["impulse"][slides] == 0)
    # sticking throughout ("S"): the cone is never reached, μ plays no part
    only = np.array([s == "S" for s in seqs])
    assert only.sum() >= 2
    assert np.ptp(fam.gamma[only]) < 1e-10 and np.ptp(out["speed"][only]) < 1e-10
    assert np.all(out["friction_work"][only] == 0)
    assert np.all(out["friction_work"][slides] < 0)
    # a steady cycle on a slope needs the slope's work: every cycle descends (γ > 0)
    assert np.all(fam.gamma > 0)
