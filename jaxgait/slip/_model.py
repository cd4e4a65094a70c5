"""The spring-loaded inverted pendulum (SLIP) runner: a user's model on the public gait API.

A point mass on a massless spring leg (units: mass, gravity and rest length 1; parameters the
leg stiffness ``k``, the touchdown angle ``alpha0`` of the leg from the ground, and the
system energy ``E``, which is conserved).  Its state is the apex height ``y``: at fixed
energy the apex forward speed follows from it, so the apex-to-apex map ``y → y'`` is
one-dimensional (Seyfarth et al. 2002) and its one eigenvalue ``dy'/dy`` is the stability —
nothing is pinned, no parameter is solved.  The leg is held at ``alpha0`` in flight; both
flights are ballistic and done in closed form (down to touchdown at ``y = sin alpha0``, up
from take-off to the apex ``ẏ = 0``), the stance is a :class:`jaxgait.hybrid.Phase` in polar
coordinates about the foot whose events are take-off (the leg regains its rest length) and
falling (the hip reaches the ground).  Failures carry the hybrid layer's status or one of
the model's own codes (:class:`SlipStatus`, from 100 up).

This file uses only public jaxgait names: it is the example of writing one's own model.
"""
import enum
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxgait import Status, register_status
from jaxgait.gait import GaitModel
from jaxgait.hybrid import Phase, PhaseOptions, integrate_phase


class SlipParams(NamedTuple):  # units: body mass m, gravity g, rest leg length l0
    k: float       # leg stiffness k·l0/(m·g)
    alpha0: float  # leg angle from the ground at touchdown (rad)
    E: float       # energy / (m·g·l0), conserved: ½(ẋ² + ẏ²) + y + ½k(1 − r)²


SlipStatus = enum.IntEnum("SlipStatus", "NO_TOUCHDOWN FELL BACKWARDS NO_APEX", start=100)
register_status(SlipStatus, {100: "no touchdown: the apex is not above touchdown height",
                             101: "fell: the hip reached the ground in stance", 102:
                             "backwards: took off backwards", 103: "no apex: took off falling"})
# stance about the foot, u = (r, φ, ṙ, φ̇), φ = the leg's angle from the vertical (hip at
# r·(sin φ, cos φ)); it ends at take-off (r rises through 1) or when the hip reaches the ground
STANCE = Phase(lambda u, p: jnp.stack([u[2], u[3], u[0] * u[3] ** 2 - jnp.cos(u[1]) + p.k * (
    1 - u[0]), (jnp.sin(u[1]) - 2 * u[2] * u[3]) / u[0]]), directions=(+1, -1),
    guards=lambda u, p: jnp.stack([u[0] - 1, u[0] * jnp.cos(u[1])]))
OPTIONS = PhaseOptions(dt=0.02, max_time=10.0, tableau="dopri8")


class SlipModel(GaitModel):
    """Apex-to-apex map y → y' at energy E (Seyfarth et al. 2002): nothing pinned or solved."""
    state_names, param_names, mode_names = ("y_apex",), SlipParams._fields, ("height",)

    def stride(self, x, p):
        y, phi = x[0], p.alpha0 - jnp.pi / 2  # the foot lands ahead of the hip: φ < 0
        vx, vy = jnp.sqrt(2 * (p.E - y)), -jnp.sqrt(2 * (y - jnp.sin(p.alpha0)))  # flight down
        s, c = jnp.sin(phi), jnp.cos(phi)
        st = integrate_phase(STANCE, jnp.stack([jnp.ones_like(y), phi, vx * s + vy * c,
                                                vx * c - vy * s]), p, OPTIONS)
        r, phi, dr, dphi = st.x
        s, c = jnp.sin(phi), jnp.cos(phi)
        to = jnp.stack([r * c, dr * s + r * dphi * c, dr * c - r * dphi * s])  # take-off y ẋ ẏ
        status = jnp.asarray(Status.OK, jnp.int32)
        for bad, code in reversed([(y <= jnp.sin(p.alpha0), 100), (st.status != 0, st.status),
                                   (st.event == 1, 101), (to[1] < 0, 102), (to[2] <= 0, 103)]):
            status = jnp.where(bad, code, status)
        return to[:1] + to[2:] ** 2 / 2, dict(takeoff=to, t_stance=st.t), status  # flight up

    def default_guess(self, p, pinned_value=None):  # just above touchdown: the stable branch
        return jnp.stack([jnp.sin(p.alpha0) + 0.02]), jnp.zeros(())

    def validate(self, p):  # host side, at the front door (a no-op on traced values)
        if any(isinstance(v, jax.core.Tracer) for v in p):
            return p
        if not np.all((np.asarray(p.k) > 0) & (np.sin(p.alpha0) < np.asarray(p.E))
                      & (np.abs(np.asarray(p.alpha0) - np.pi / 4) < np.pi / 4)):
            raise ValueError(f"need k > 0, 0 < alpha0 < π/2 and E > sin(alpha0); got {p}")
        return p
