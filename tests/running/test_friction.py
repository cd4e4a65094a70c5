"""Finite friction (McGeer 1989 §11, appendices D–E): stick/slip stance, 6-state stride map.

One batched cycle solve (μ = 0.3, 0.6 and ∞ in the friction model) and one jitted
stride+Jacobian are compiled once per module and shared by the tests.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait import Status
from jaxgait.running import (FRICTION_OPTIONS, RunningParams, find_cycle, slip_sequence_string,
                             solve_cycle, stride, stride_and_jacobian)

MUS = np.array([0.3, 0.6, np.inf])


@pytest.fixture(scope="module")
def friction_cycles():
    params = RunningParams.create(mu=MUS)
    guess = np.array([0.45, 2.6359, 1.648, -1.2177, 0.8971, 0.0])
    sol = jax.jit(jax.vmap(lambda p: solve_cycle(guess, 0.0, p,
                                                 stride_options=FRICTION_OPTIONS)))(params)
    return params, sol


@pytest.fixture(scope="module")
def zero_slip_cycle():
    return find_cycle(RunningParams.create())


def test_cycles_converge_with_slip(friction_cycles):
    _, sol = friction_cycles
    assert np.all(np.asarray(sol.status) == Status.OK), np.asarray(sol.status)
    seqs = [slip_sequence_string(s) for s in np.asarray(sol.stride.slip_sequence)]
    # finite μ: the foot slides after landing (no impulse is possible), then sticks
    assert "S" in seqs[0] and ("F" in seqs[0] or "B" in seqs[0])
    assert seqs[2] == "S"  # μ = ∞ inside the friction model: impulsive landing, stick


def test_mu_to_infinity_recovers_zero_slip(friction_cycles, zero_slip_cycle):
    """As μ grows the finite-friction cycle approaches the zero-slip one; at μ = ∞ the
    friction model *is* the zero-slip model (to Newton tolerance, 1e-9)."""
    _, sol = friction_cycles
    ref = np.asarray(zero_slip_cycle.state)
    d = np.abs(np.asarray(sol.state)[:, :5] - ref).max(axis=1)
    assert d[0] > d[1] > d[2]
    assert d[2] < 1e-9
    assert abs(float(np.asarray(sol.state)[2, 5])) < 1e-12  # no slip at take-off


def test_energy_ledger_closes_with_friction(friction_cycles):
    """Σ ledger = ΔE to integration tolerance (1e-8: the slip phases are short and stiff,
    and the fixed 0.01 step with 12 event iterations gives ~1e-10 here); friction work ≤ 0
    and, on a cycle, balances the gravity work (γ > 0 sustains the frictional loss)."""
    _, sol = friction_cycles
    e = sol.stride.energy
    assert np.all(np.abs(np.asarray(e["closure"])) < 1e-8)
    fr = np.asarray(e["friction"])
    assert np.all(fr[:2] < 0) and fr[2] == 0
    np.testing.assert_allclose(np.asarray(e["gravity"])[:2], -fr[:2], rtol=1e-3, atol=1e-9)
    assert np.all(np.asarray(sol.gamma)[:2] > 0)


def test_slip_mode_labelled(friction_cycles):
    _, sol = friction_cycles
    labels = np.asarray(sol.modes.labels)
    assert np.all(np.sum(labels == 3, axis=1) == 1)  # exactly one slip mode
    assert np.all(np.sum(labels == 0, axis=1) == 1)  # and one speed mode


def test_jacobian_matches_finite_differences_with_switching():
    """∇S (6×6) through stick/slip switches vs central differences, away from grazing.

    The state is chosen so that the foot lands sliding forward clearly (v_foot ≈ 0.22 with hip
    damping d_hip = 0.02) and the sequence F S F is unchanged under ±1e-4 perturbations of
    every take-off variable (checked below), so S is smooth there.  (At a nearly
    conservative cycle the foot lands almost at rest — a grazing switch, where S has a kink.)
    h = 1e-6: truncation ~h² ≈ 1e-12, rounding ~1e-16/h ≈ 1e-10 × the stride's amplification.
    """
    p = RunningParams.create(mu=0.3, d_hip=0.02)
    x = jnp.array([0.45, 2.6359, 1.648, -1.2177, 0.8971, 0.0])
    full = jax.jit(lambda x, p: stride(x, p, FRICTION_OPTIONS))
    seq = slip_sequence_string(full(x, p).slip_sequence)
    assert seq == "F S F"
    for e in np.eye(6):
        for step in (1e-4, -1e-4):
            assert slip_sequence_string(full(x + step * e, p).slip_sequence) == seq
    _, jac = jax.jit(lambda x, p: stride_and_jacobian(x, p, FRICTION_OPTIONS))(x, p)
    h = 1e-6
    fd = np.stack([(np.asarray(full(x + h * e, p).state) - np.asarray(full(x - h * e, p).state))
                   / (2 * h) for e in np.eye(6)], axis=1)
    np.testing.assert_allclose(np.asarray(jac), fd, atol=2e-6, rtol=1e-5)


def test_bad_friction_input():
    with pytest.raises(ValueError, match="mu"):
        RunningParams.create(mu=0.0)
    with pytest.raises(ValueError, match="mu"):
        RunningParams.create(mu=-0.5)
    with pytest.raises(ValueError, match="m_f"):
        RunningParams.create(m_f=-0.1)
    with pytest.raises(ValueError, match="d_leg"):
        RunningParams.create(d_leg=-0.1)
    with pytest.raises(ValueError, match="6 entries"):
        stride(jnp.zeros(5), RunningParams.create(mu=0.5), FRICTION_OPTIONS)
