"""Worker process of ``bench_running.py --compare``: times ``find_cycle`` of one checkout.

Run by ``bench_running.py`` (not by hand), once for this checkout and once for the one given to
``--compare``, each in its own process with that checkout first on ``sys.path``.  It uses only
what every version of the library has had: ``jaxgait.running.RunningParams.create`` and
``jaxgait.running.find_cycle(params, theta_ct, chunk_size=…, progress=False)`` (the library's
default stride and Newton options), on the random bipeds of :func:`random_bipeds` (the same
ones ``bench_running.py`` uses: drawn ``--population`` at a time, the first ``--cycles``).

Protocol (one JSON object per line; lines on stdout without the ``@@`` prefix are ignored):
after start-up (imports, parameters, one warm-up call that compiles) the worker prints
``@@{"ready": …}``; then for each line ``run`` (or ``run+result``, which also returns the
cycles' states and slopes) read from stdin it times one ``find_cycle`` call on the whole batch
and prints ``@@{"seconds": …, …}``; ``quit`` or end of input ends it.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

PREFIX = "@@"


def random_bipeds(n: int, seed: int = 0):
    """``(K_leg, K_hip)``: K_leg ~ U(10, 40), K_hip ~ U(0.1, 0.5), NumPy seed ``seed``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(10, 40, n), rng.uniform(0.1, 0.5, n)


def _send(obj) -> None:
    sys.stdout.write(PREFIX + json.dumps(obj) + "\n")
    sys.stdout.flush()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", required=True, help="checkout whose jaxgait is timed")
    ap.add_argument("--cycles", type=int, required=True)
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--theta-ct", type=float, default=0.45)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--population", type=int, default=None,
                    help="draw this many bipeds and use the first --cycles of them (as "
                         "bench_running.py slices its parameter batch); default --cycles")
    ap.add_argument("--warm-cycles", type=int, required=True,
                    help="batch of the warm-up call (compiles the Newton step and finish)")
    ap.add_argument("--use-compile-cache", action="store_true")
    a = ap.parse_args()

    root = os.path.abspath(a.root)
    sys.path.insert(0, root)
    t0 = time.perf_counter()
    import jax

    import jaxgait
    from jaxgait.running import RunningParams, find_cycle

    where = os.path.abspath(jaxgait.__file__)
    if not where.startswith(os.path.join(root, "")):
        raise SystemExit(f"imported {where}, not the checkout at {root}")
    if a.use_compile_cache and hasattr(jaxgait, "enable_compile_cache"):
        jaxgait.enable_compile_cache()  # older versions turn it on at import
    import_s = time.perf_counter() - t0

    k_leg, k_hip = random_bipeds(max(a.population or 0, a.cycles), a.seed)
    k_leg, k_hip = k_leg[:a.cycles], k_hip[:a.cycles]
    params = RunningParams.create(K_leg=k_leg, K_hip=k_hip)
    nw = max(1, min(a.warm_cycles, a.cycles))
    warm = RunningParams.create(K_leg=k_leg[:nw], K_hip=k_hip[:nw])

    def solve(p):
        sol = find_cycle(p, a.theta_ct, chunk_size=a.chunk_size, progress=False)
        jax.block_until_ready(sol.state)
        return sol

    t0 = time.perf_counter()
    solve(warm)
    first_s = time.perf_counter() - t0
    _send(dict(ready=True, jaxgait_file=where,
               jaxgait_version=getattr(jaxgait, "__version__", None), jax=jax.__version__, import_s=import_s, first_call_s=first_s, first_call_batch=nw,
               pid=os.getpid()))

    for line in sys.stdin:
        cmd = line.strip()
        if cmd in ("", "quit"):
            break
        if cmd not in ("run", "run+result"):
            _send(dict(error=f"unknown command {cmd!r}"))
            continue
        t0 = time.perf_counter()
        sol = solve(params)
        dt = time.perf_counter() - t0
        status = np.atleast_1d(np.asarray(sol.status))
        its = np.atleast_1d(np.asarray(sol.iterations))
        ok = status == 0
        out = dict(seconds=dt, converged=int(ok.sum()),
                   status_counts={int(k): int(v) for k, v in
                                  zip(*np.unique(status, return_counts=True))},
                   iterations_converged_mean=float(its[ok].mean()) if ok.any() else None)
        if cmd == "run+result":
            out.update(state=np.asarray(sol.state).tolist(),
                       gamma=np.atleast_1d(np.asarray(sol.gamma)).tolist(),
                       status=status.tolist())
        _send(out)


if __name__ == "__main__":
    main()
