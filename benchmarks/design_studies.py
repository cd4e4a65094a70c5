"""Worked designs of issue 14, by gradient through the steady cycle (``jaxgait.design``).

(a) ``stable-runner``: the most passively stable zero-slip runner at V = 2 with no damping,
    within K_leg 5–60, K_hip 0–2, m_T 0–0.95, r_gyr 0.1–0.6, c 0–1, w −0.2–0.2, R 0–0.5 and
    θ_CT 0.25–0.75 (the speed target V = 2 is an equality of the augmented Lagrangian, θ_CT a
    design variable).  Objective: the smooth upper bound ρ_32 of max |z| over the non-speed
    modes (``design.soft_spectral_radius``); the true max |z| is reported beside it.
(b) ``efficient-runner``: the least specific resistance (γ, eq 7) at V = 2 with ρ_32 ≤ 0.95,
    with d_leg, d_hip, T_T and l_θ free as well.
(c) ``stable-walker``: the most stable exact walker at step angle α0 = 0.3 (R, r_gyr, c, w,
    m_H free).

Usage: ``python benchmarks/design_studies.py [stable-runner|efficient-runner|stable-walker]
[--starts 8] [--steps 60] [--seed 0]``.  Writes ``benchmarks/results/design_<study>.npz`` /
``.json`` (the :class:`jaxgait.design.DesignResult`, readable with ``DesignResult.load``) and
prints a table of the starts' final designs.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np
import optax


from jaxgait import design, running, status_word, walking

RESULTS = pathlib.Path(__file__).parent / "results"

RUNNER_BOX = {"K_leg": (5.0, 60.0), "K_hip": (0.0, 2.0), "m_T": (0.0, 0.95),
              "r_gyr": (0.1, 0.6), "c": (0.0, 1.0), "w": (-0.2, 0.2), "R": (0.0, 0.5),
              "theta_ct": (0.25, 0.75)}
ACTIVE_BOX = dict(RUNNER_BOX, d_leg=(0.0, 1.0), d_hip=(0.0, 1.0), T_T=(-0.2, 0.2),
                  l_theta=(-0.3, 0.3))
WALKER_BOX = {"R": (0.0, 0.8), "r_gyr": (0.05, 0.5), "c": (0.1, 0.9), "w": (-0.1, 0.1),
              "m_H": (0.1, 0.9)}


def speed(sol, p):
    return sol.stride.speed


def study(name: str):
    if name == "stable-runner":
        space = design.DesignSpace(running.running_model(), running.RunningParams.create(),
                                   RUNNER_BOX)
        return space, (lambda s, p: design.soft_spectral_radius(s)), \
            [design.equal(speed, 2.0, "V")]
    if name == "efficient-runner":
        space = design.DesignSpace(running.running_model(), running.RunningParams.create(),
                                   ACTIVE_BOX)
        return space, (lambda s, p: s.solved), \
            [design.equal(speed, 2.0, "V"),
             design.at_most(lambda s, p: design.soft_spectral_radius(s), 0.95, "rho_32")]
    if name == "stable-walker":
        space = design.DesignSpace(walking.ExactWalker(),
                                   walking.ExactWalkerParams(walker=walking.WalkerParams()),
                                   WALKER_BOX, pinned_value=0.3)
        return space, (lambda s, p: design.soft_spectral_radius(s)), []
    raise SystemExit(f"unknown study {name!r}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=["stable-runner", "efficient-runner", "stable-walker"])
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--near-default", type=float, default=None, metavar="FRACTION",
                    help="start from the model's default design and Latin-hypercube samples "
                         "within ±FRACTION of the box width around it (random designs in the "
                         "whole box mostly have no cycle from the default guess)")
    a = ap.parse_args(argv)
    # no persistent compilation cache here: with jax 0.10.2 the second-order executables
    # segfault when reloaded from it (stack overflow in libjax_common; README, limitations)
    space, objective, constraints = study(a.study)
    RESULTS.mkdir(exist_ok=True)
    path = str(RESULTS / f"design_{a.study}")
    starts = a.starts
    if a.near_default is not None:
        m = space.model
        d0 = np.array([space.pinned_value if n == m.pinned_name and space.pinned_value is not None
                       else (m.default_pinned if n == m.pinned_name
                             else float(m.get_param(space.base, n))) for n in space.names])
        lo = np.array([b[0] for b in space.bounds.values()])
        hi = np.array([b[1] for b in space.bounds.values()])
        half = a.near_default * (hi - lo)
        d0 = np.clip(d0, lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo))
        near = design.DesignSpace(m, space.base, {n: (max(lo[j] + 1e-3 * (hi[j] - lo[j]),
                                                          d0[j] - half[j]),
                                                      min(hi[j] - 1e-3 * (hi[j] - lo[j]),
                                                          d0[j] + half[j]))
                                                  for j, n in enumerate(space.names)},
                                  pinned_value=space.pinned_value)
        starts = np.concatenate([d0[None], near.sample(a.starts - 1, a.seed)])
    t0 = time.perf_counter()
    res = design.optimise(space, objective, constraints=constraints, starts=starts,
                          seed=a.seed, steps=a.steps, optimizer=optax.adam(a.lr), rho=20.0,
                          multiplier_every=10, order=2, history=path)
    wall = time.perf_counter() - t0
    res.meta["wall_s"] = wall
    res.save(path)
    names = list(res.names)
    head = " ".join(f"{n:>8}" for n in names)
    print(f"{a.study}: {res.theta.shape[1]} starts with a cycle "
          f"({len(res.meta['dropped_starts'])} dropped), {res.meta['steps_done']} steps, "
          f"{wall:.0f} s (compilation included)")
    print(f"{'start':>5} {head} {'objective':>10} {'max|z|':>8} "
          + " ".join(f"{c:>8}" for c in res.constraint_names) + "  status")
    for i in range(res.theta.shape[1]):
        vals = " ".join(f"{v:8.4f}" for v in res.theta[-1, i])
        cons = " ".join(f"{v:8.1e}" for v in res.constraints[-1, i])
        print(f"{i:>5} {vals} {res.objective[-1, i]:10.5f} {res.max_abs_z[-1, i]:8.4f} "
              f"{cons}  {status_word(int(res.status[i]))}")
    try:
        b = res.best()
        print(f"best feasible start {b}: objective {res.objective[-1, b]:.5f}, true max|z| "
              f"{res.max_abs_z[-1, b]:.5f}; design {res.design(b)}")
    except ValueError as e:
        print(f"no feasible start: {e}")
    print(f"history: {path}.npz / .json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
