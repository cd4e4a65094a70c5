"""Scissor mode (item 6; McGeer 1989 eqs 64–65, §3).

Eq 64 linearises the free-flight equations about legs-parallel.  Independent checks: the
eigenvalues of the Jacobian (jax.jacfwd) of the library's flight vector field at legs-parallel
with zero velocities, and the half-period of a small-amplitude free-flight oscillation
integrated with the hybrid layer.  Eq 65 (ζ_sc = ω_sc d_hip / 2K_hip) is checked the same way.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait  # noqa: F401
from jaxgait import running as R
from jaxgait.hybrid import Phase, PhaseOptions, integrate_phase
from jaxgait.running import _dynamics as dyn

PARAMS = [
    {},
    {"w": 0.1, "c": 0.4, "r_gyr": 0.2},
    {"m_T": 0.5, "K_hip": 0.6, "gamma": 0.3},
    {"w": -0.2, "r_gyr": 0.0, "K_hip": 0.05, "R": 0.3, "gamma": -0.2},
]
THETAS = [0.0, 0.3, -0.6, 1.0]


@pytest.fixture(scope="module")
def flight_jac():
    return jax.jit(jax.jacfwd(dyn.flight_vector_field))


@pytest.mark.parametrize("k", range(len(PARAMS)))
def test_eq64_from_linearised_flight(flight_jac, k):
    p = R.RunningParams.create(**PARAMS[k])
    th = THETAS[k]
    x0 = jnp.array([1.0, 0.0, th, th + np.pi, 0.0, 0.0, 0.0, 0.0])
    z = np.linalg.eigvals(np.asarray(flight_jac(x0, p)))
    osc = z[np.abs(z) > 1e-4]  # the other six are (defective) zeros: free-fall translation
    # and rigid rotation, computed as ±O(√ε) by LAPACK
    assert osc.shape == (2,), z
    omega = float(R.scissor_frequency(p))
    # a simple eigenvalue of an 8×8 matrix with entries O(1): accurate to ~1e-14
    np.testing.assert_allclose(np.sort(osc.imag), [-omega, omega], rtol=1e-10)
    assert np.all(np.abs(osc.real) < 1e-10 * omega)


@pytest.mark.parametrize("k", [0, 1])
def test_eq65_damping_ratio(flight_jac, k):
    p = R.RunningParams.create(**PARAMS[k], d_hip=0.02)
    x0 = jnp.array([1.0, 0.0, 0.2, 0.2 + np.pi, 0.0, 0.0, 0.0, 0.0])
    z = np.linalg.eigvals(np.asarray(flight_jac(x0, p)))
    osc = z[np.abs(z) > 1e-4]
    assert osc.shape == (2,)
    omega_n = np.abs(osc[0])
    zeta = -osc[0].real / omega_n
    omega_sc = float(R.scissor_frequency(p))
    np.testing.assert_allclose(omega_n, omega_sc, rtol=1e-10)
    np.testing.assert_allclose(zeta, omega_sc * 0.02 / (2 * float(p.K_hip)), rtol=1e-10)


def test_small_amplitude_half_period():
    """Release the legs from a scissor angle δ0 = 1e-3 at rest in free fall; the scissor rate
    Ω_F − Ω_C starts at zero (the guard must not fire at t = 0), goes negative and returns to
    zero upward after half a period, π/ω_sc.  The nonlinear frequency shift is O(δ0²) ~ 1e-6
    relative, the integration error (dopri8, dt = 0.02) ~1e-12; tolerance 1e-5."""
    phase = Phase(dyn.flight_vector_field, lambda x, p: jnp.stack([x[7] - x[6]]), (+1,),
                  "scissor")
    opts = PhaseOptions(dt=0.02, max_time=20.0, tableau="dopri8")
    run = jax.jit(lambda x, p: integrate_phase(phase, x, p, opts))
    for kw in PARAMS[:2]:
        p = R.RunningParams.create(**kw)
        d0 = 1e-3
        x0 = jnp.array([1.0, 0.0, 0.1, 0.1 + np.pi + d0, 0.0, 0.0, 0.0, 0.0])
        sol = run(x0, p)
        assert int(sol.status) == 0 and int(sol.event) == 0
        omega = float(R.scissor_frequency(p))
        np.testing.assert_allclose(float(sol.t), np.pi / omega, rtol=1e-5)
        # at the half period the scissor angle is reversed: δ ≈ −δ0
        np.testing.assert_allclose(float(sol.x[3] - sol.x[2] - np.pi), -d0, rtol=1e-4)


def test_half_scissor_running(conservative_cycles):
    """ω_sc τ0 ≈ π (§3–4: "half-scissor" running).  The paper says only ≈ (its fig. 2 example:
    scissor period 2.57 vs two strides 2.52, i.e. ω_sc τ0 = 0.98π); we measure 1.043π for the
    Table 1 biped.  Tolerance ±15 %: far tighter than the gap to the long-jump cycles at 3π
    and 5π (Table 1), loose enough for the paper's "≈"."""
    params, _, sol = conservative_cycles
    ratios = np.asarray(R.scissor_frequency(params) * sol.stride.tau0) / np.pi
    print("ω_sc τ0 / π for the conservative cycles:", ratios)
    assert abs(ratios[0] - 1.043) < 2e-3  # the default biped: the measured value
    assert np.all(np.abs(ratios - 1.0) < 0.15), ratios
