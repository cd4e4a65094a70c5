"""The batch axis of a chunk split over every local device with :mod:`jax.sharding`.

One ``jit(vmap(solve_cycle))`` (the ``"while"`` driver's kernel: one ``lax.while_loop`` of
Newton trials per lane) whose inputs and outputs are sharded along the batch over a 1-D mesh
of the local devices; the chunk is padded to a multiple of the device count.  Every lane's
numbers are those of the same kernel on one device (the lanes do not interact; the loop's
``any(not done)`` is the only reduction over the batch).  On CPU, ``XLA_FLAGS=
--xla_force_host_platform_device_count=N`` (set before JAX starts) gives N host devices; on
a GPU machine the devices are the GPUs.
"""
from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._compile import jit
from ..gait import CycleSolution, solve_cycle

_EXEC = {}


def device_lanes(chunk: int) -> int:
    """``chunk`` rounded up to a multiple of the local device count."""
    n = jax.local_device_count()
    return -(-chunk // n) * n


def solve_sharded(model, x0, solved0, params, newton) -> CycleSolution:
    """Solve ``x0.shape[0]`` problems (a multiple of the local device count) over all local
    devices; **returns** the :class:`~jaxgait.gait.CycleSolution` as NumPy arrays."""
    devices = jax.local_devices()
    lanes = x0.shape[0]
    key = (model, newton, lanes, tuple(d.id for d in devices))
    if key not in _EXEC:
        mesh = Mesh(np.array(devices), ("batch",))
        spec = NamedSharding(mesh, PartitionSpec("batch"))
        fn = jax.vmap(lambda x, s, p: solve_cycle(model, x, s, p, newton))
        _EXEC[key] = (jit(fn, in_shardings=spec, out_shardings=spec), spec)
    fn, spec = _EXEC[key]
    args = jax.device_put((np.asarray(x0, np.float64), np.asarray(solved0, np.float64),
                           jax.tree.map(lambda a: np.asarray(a, np.float64), params)), spec)
    return jax.tree.map(np.asarray, fn(*args))
