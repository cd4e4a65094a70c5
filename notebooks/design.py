# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Design by gradient through the steady cycle
#
# A thin layer over `jaxgait.design`: the worked designs of `benchmarks/design_studies.py`
# (their saved histories, `benchmarks/results/design_*.npz`), plotted — objective, the true
# stability margin max |z| and the constraints per step for every start — and the best
# design's root locus (eigenvalues of ∇S along a parameter, McGeer's figure-7 style) with its
# cycle.  Then one small optimisation run live, to show the API: the exact walker's step angle
# for a given slope, from three starts.

# %%
import pathlib

import jax
import matplotlib.pyplot as plt
import numpy as np
import optax

jax.config.update("jax_enable_x64", True)
import jaxgait  # noqa: E402
from jaxgait import design, gait, walking  # noqa: E402
from jaxgait.plotting import plot_root_locus  # noqa: E402

# (no persistent compilation cache: jax 0.10.2 can crash reloading second-order executables)
RESULTS = pathlib.Path("..") / "benchmarks" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("benchmarks") / "results"

# %% [markdown]
# ## Saved studies: histories

# %%
studies = {}
for name in ("stable-walker", "stable-runner", "efficient-runner"):
    path = RESULTS / f"design_{name}.npz"
    if path.exists():
        studies[name] = design.DesignResult.load(str(path))
print("studies found:", list(studies) or "none (run benchmarks/design_studies.py)")

for name, res in studies.items():
    fig, axes = plt.subplots(1, 3, figsize=(12, 3), constrained_layout=True)
    axes[0].plot(res.objective, ".-", ms=2)
    axes[0].set(title=f"{name}: objective", xlabel="step")
    axes[1].plot(res.max_abs_z, ".-", ms=2)
    axes[1].axhline(1.0, color="k", lw=0.5)
    axes[1].set(title="true max |z| (non-speed modes)", xlabel="step")
    if res.constraints.shape[-1]:
        for j, cname in enumerate(res.constraint_names):
            axes[2].plot(np.abs(res.constraints[:, :, j]) + 1e-16, ".-", ms=2)
        axes[2].set(yscale="log", title="|constraint − target| (" +
                    ", ".join(res.constraint_names) + ")", xlabel="step")
    else:
        axes[2].plot(res.accepted.mean(axis=1), ".-")
        axes[2].set(title="fraction of steps accepted", xlabel="step")
    plt.show()
    try:
        b = res.best()
        print(f"{name}: best start {b}, objective {res.objective[-1, b]:.5f}, true max|z| "
              f"{res.max_abs_z[-1, b]:.5f}")
        print("  design:", {k: round(v, 4) for k, v in res.design(b).items()})
    except ValueError as e:
        print(f"{name}: {e}")

# %% [markdown]
# ## The most stable walker found: root locus in the step angle
#
# Eigenvalues of ∇S of the best design's cycles as α0 varies around the design point (0.3).

# %%
if "stable-walker" in studies:
    res = studies["stable-walker"]
    d = res.design(res.best())
    model = walking.ExactWalker()
    params = walking.ExactWalkerParams(walker=walking.WalkerParams().replace(**d))
    fam = gait.trace_family(model, "alpha0", 0.3, 0.4, params, max_steps=12)
    fig, ax = plt.subplots(figsize=(5, 5))
    plot_root_locus(fam.p, fam.eigenvalues, fam.labels, param_name="α0", ax=ax,
                    mode_names=model.mode_names)
    plt.show()

# %% [markdown]
# ## A small optimisation, live
#
# Find the step angle whose passive cycle needs the slope γ = 0.1, from three starts (one of
# which falls from the default guess and is dropped): plain gradient steps on the augmented
# Lagrangian; each accepted step's cycle is the previous one's Newton solution moved.

# %%
space = design.DesignSpace(walking.ExactWalker(),
                           walking.ExactWalkerParams(walker=walking.WalkerParams()),
                           {"alpha0": (0.05, 0.95)})
live = design.optimise(space, lambda s, p: 0.0 * s.solved,
                       constraints=[design.equal(lambda s, p: s.solved, 0.1, "gamma")],
                       starts=np.array([[0.3], [0.93], [0.45]]), steps=30,
                       optimizer=optax.sgd(0.1), rho=1e3, multiplier_every=5, order=1)
print("dropped:", live.meta["dropped_starts"])
fig, axes = plt.subplots(1, 2, figsize=(10, 3), constrained_layout=True)
axes[0].plot(live.theta[:, :, 0], ".-")
axes[0].set(xlabel="step", ylabel="α0")
axes[1].semilogy(np.abs(live.constraints[:, :, 0]) + 1e-16, ".-")
axes[1].set(xlabel="step", ylabel="|γ − 0.1|")
plt.show()
