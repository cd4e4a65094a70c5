"""A rimless wheel on the jaxgait hybrid layer — a user-defined model in a few dozen lines.

A point mass at the hub, spokes of unit length, angle 2α between neighbouring spokes, rolling
down a slope γ (units m = l = g = 1).  State ``(θ, θ̇)``: θ is the stance spoke's angle from
the slope normal, positive downhill.  In stance the wheel is an inverted pendulum about the
contact point: the hub's height is cos(θ + γ), so θ̈ = sin(θ + γ).  The next spoke strikes when
θ = +α; the impact conserves angular momentum about the new contact point, so θ → −α and
θ̇ → cos(2α) θ̇.  (Energy: θ̇₋² = θ̇₊² + 4 sin α sin γ over a stance; fixed point
θ̇*² = 4 sin α sin γ cos²2α / sin²2α, and the map's slope there is exactly cos²(2α).)
"""
import jax
import jax.numpy as jnp

from jaxgait.hybrid import Phase, PhaseOptions, integrate_phase


def vector_field(x, args):
    alpha, gamma = args
    theta, omega = x[0], x[1]
    return jnp.stack([omega, jnp.sin(theta + gamma)])


def guards(x, args):
    alpha, gamma = args
    return jnp.stack([x[0] - alpha])  # fires when θ rises through +α


STANCE = Phase(vector_field, guards, directions=(+1,), name="rimless stance")
OPTIONS = PhaseOptions(dt=0.05, max_time=20.0, tableau="dopri8")


def rimless_wheel_step(omega, alpha, gamma, options=OPTIONS):
    """One step from just after an impact: returns (θ̇ after the next impact, PhaseSolution)."""
    x0 = jnp.stack([-alpha, omega])
    sol = integrate_phase(STANCE, x0, (alpha, gamma), options)
    return jnp.cos(2 * alpha) * sol.x[1], sol  # impact: θ → −α, θ̇ → cos(2α) θ̇


def rimless_wheel_map(omega, alpha, gamma):
    """Step-to-step map θ̇ₙ → θ̇ₙ₊₁ (jit-, vmap- and jacfwd-able)."""
    return rimless_wheel_step(omega, alpha, gamma)[0]


@jax.jit
def _residual_and_slope(omega, alpha, gamma):
    return jax.jvp(lambda w: rimless_wheel_map(w, alpha, gamma) - w, (omega,), (1.0,))


def fixed_point(alpha, gamma, omega=1.0, iterations=8):
    """Steady rolling speed by Newton's method on the map, with its exact derivative."""
    for _ in range(iterations):
        f, df = _residual_and_slope(omega, alpha, gamma)
        omega = omega - f / df
    return omega


if __name__ == "__main__":
    alpha, gamma = jnp.pi / 8, 0.1
    w = fixed_point(alpha, gamma)
    slope = jax.jacfwd(rimless_wheel_map)(w, alpha, gamma)
    print(f"θ̇* = {w:.12f}, closed form "
          f"{jnp.sqrt(4 * jnp.sin(alpha) * jnp.sin(gamma)) / jnp.tan(2 * alpha):.12f}")
    print(f"eigenvalue = {slope:.12f}, closed form cos²(2α) = {jnp.cos(2 * alpha) ** 2:.12f}")
