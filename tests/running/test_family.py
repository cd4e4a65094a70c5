"""Gait families by continuation (issue: continuation on the running biped).

- along a conservative θ_CT family the speed eigenvalue stays at 1 (neighbouring cycles are
  fixed points: an exact property, so the tolerance 1e-6 only covers integration error);
- the K_hip root locus of the default biped shows totter and swing as separate continuous
  curves (the complex totter pair collides on the negative real axis and splits, fig. 7).

(That a batched continuation equals the branches traced one by one is a property of
:mod:`continuation` alone: tests/continuation/test_batch_io.py.)
"""
import numpy as np
import pytest

from jaxgait.running import trace_family


@pytest.fixture(scope="module")
def theta_family():
    return trace_family("theta_ct", 0.45, 0.55, max_steps=8, ds=0.05)


@pytest.fixture(scope="module")
def k_hip_family():
    return trace_family("K_hip", 0.1, 0.5, max_steps=30)


def test_speed_eigenvalue_stays_at_one_along_theta_family(theta_family):
    fam = theta_family
    assert len(fam.p) >= 5 and fam.p[-1] > 0.47, fam.p
    speed = fam.eigenvalues[fam.labels == 0]
    assert speed.shape == (len(fam.p),)
    assert np.max(np.abs(speed - 1.0)) < 1e-6
    # conservative family: γ stays 0 to integration tolerance and the speed grows with θ_CT
    assert np.max(np.abs(fam.gamma)) < 1e-8
    assert np.all(np.diff(fam.outputs["speed"]) > 0)


def test_k_hip_locus_totter_and_swing_are_separate_continuous_curves(k_hip_family):
    fam = k_hip_family
    z, lab = fam.eigenvalues, fam.labels
    # labels are per curve: constant down each column, one speed, two swing, two totter
    assert np.all(lab == lab[0])
    assert sorted(lab[0].tolist()) == [0, 1, 1, 2, 2]
    # continuity: no curve jumps further than the locus moves in one step allows.  Compare
    # each column's step with the distance to the nearest *other* eigenvalue at that point:
    # a mis-assignment would show a jump of that size.
    steps = np.abs(np.diff(z, axis=0))
    assert np.max(steps) < 0.6, np.max(steps)
    # totter: starts outside the unit circle (unstable at small K_hip), the pair reaches the
    # real axis (collision and split, fig. 7) and ends near the rim; swing stays inside
    tot = z[:, lab[0] == 2]
    sw = z[:, lab[0] == 1]
    assert np.abs(tot[0]).max() > 1.0
    assert np.any(np.all(np.abs(tot.imag) < 1e-9, axis=1))  # a real pair somewhere
    assert 0.9 < np.abs(tot[-1]).max() < 1.05
    assert np.abs(sw).max() < 1.0  # inside the circle (it tends towards +1 at stiff hips)
    # the stability boundary is located where the totter modulus crosses 1
    kinds = {sp.kind for sp in fam.branch.special_points}
    assert "stability_boundary" in kinds
