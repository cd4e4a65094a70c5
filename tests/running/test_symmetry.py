"""Time-reversal symmetry of the conservative cycle (item 3; McGeer 1989 §3).

Derivation of the mirror relation.  Reflect the motion in the surface normal (y → −y) and run
time backwards (t → −t).  For a conservative biped with w = 0 and l_θ = 0 (nothing that
distinguishes forward from backward) the reflected, reversed motion is again a solution.
Under the reflection an angle from the normal changes sign, θ → −θ; under time reversal a rate
changes sign; so angular rates are unchanged (two sign flips), Ω → Ω, while the leg extension
rate, a length rate, flips once: l̇ → −l̇.  The reversed motion runs the stride backwards, so
its *landing* is the image of the original *take-off*: the leg that took off (C) is the leg
that lands, and the swing leg F stays the swing leg.  The swing angle is measured so that
legs-parallel is θ_F = θ_C + π; its reflection −θ_F is the same direction as 2π − θ_F.  Hence
a symmetric cycle lands in

    (θ_C, θ_F, Ω_C, Ω_F, l̇_C)_landing = (−θ_CT, 2π − θ_FT, Ω_CT, Ω_FT, −l̇_CT),

and since at take-off the foot is at rest, so is it at landing: no impulse (§3).
"""
from __future__ import annotations

import numpy as np

import jaxgait  # noqa: F401
from running_helpers import mirror_of_takeoff, pad_batch

#: the cycles are solved to max|S(x) − x| < 1e-10 with a map accurate to ~2e-10, so the mirror
#: relation holds to ~1e-9; 1e-7 leaves margin while a perturbation of the take-off state by
#: 1e-3 (below) breaks it by > 1e-4.
MIRROR_TOL = 1e-7


def test_landing_mirrors_takeoff(conservative_cycles):
    _, _, sol = conservative_cycles
    for i in range(sol.state.shape[0]):
        x = np.asarray(sol.state[i])
        land = np.asarray(sol.stride.landing_state[i])
        np.testing.assert_allclose(land, mirror_of_takeoff(x), atol=MIRROR_TOL, rtol=0,
                                   err_msg=f"cycle {i}")
        assert abs(float(sol.stride.impulse[i])) < MIRROR_TOL
        assert abs(float(sol.stride.impulse_loss[i])) < 1e-12 + MIRROR_TOL**2


def test_mirror_relation_is_not_vacuous(conservative_cycles, stride_batch):
    """Off the cycle the relation fails, so the test above can fail."""
    params, _, sol = conservative_cycles
    x = np.asarray(sol.state).copy()
    x[:, 3] += 1e-2  # perturb Ω_FT
    xb, pb = pad_batch(x, params)
    res = stride_batch(xb, pb)
    for i in range(x.shape[0]):
        dev = np.abs(np.asarray(res.landing_state[i]) - mirror_of_takeoff(x[i])).max()
        assert dev > 1e-4
        assert abs(float(res.impulse[i])) > 1e-6
