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
# The worked designs of `studies/design_studies.py` (issue 14), plotted from their saved
# results — this notebook computes nothing, it only loads `studies/results/design_*`:
#
# - `design_<study>.npz/.json`: the optimiser's history (`jaxgait.design.DesignResult`):
#   objective, the true stability margin max |z| and the constraints per step for every start;
# - `design_<study>_verify.json/.npz` (`design_studies.py verify <study>`): every final design
#   re-solved from the model's default guess (not warm), the analysed start's root locus in the
#   pinned coordinate (θ_CT for the runner, α0 for the walker), its cycle (runner) and a
#   nonlinear simulation from a perturbed state.
#
# Studies: (a) `stable-runner` — the most passively stable zero-slip runner at V = 2, no
# damping, landing impulse ≥ 10⁻³; (b) `efficient-runner` — the least specific resistance at
# V = 2 with ρ_32 ≤ 0.95, dampers, T_T and l_θ free; (c1) `stable-walker` — the most stable
# exact walker at α0 = 0.3; (c2) `toe-off-walker` — the least toe-off energy per distance of
# the level walker powered by constant-energy toe-off pulses, at V = 0.25 with ρ_32 ≤ 0.95.

# %%
import json
import pathlib

import matplotlib.pyplot as plt
import numpy as np

from jaxgait import design
from jaxgait.plotting import plot_cycle, plot_root_locus
from jaxgait.running import CycleTrajectory
import jaxgait

jaxgait.enable_compile_cache()  # reuse compilations across processes

RESULTS = pathlib.Path("..") / "studies" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("studies") / "results"
STUDIES = ("stable-runner", "efficient-runner", "stable-walker", "toe-off-walker")
MODES = {"stable-runner": ("speed", "swing", "totter", "slip"),
         "efficient-runner": ("speed", "swing", "totter", "slip"),
         "stable-walker": ("speed", "swing"), "toe-off-walker": ("speed", "swing")}

# %% [markdown]
# ## Histories

# %%
studies, checks = {}, {}
for name in STUDIES:
    path = RESULTS / f"design_{name}.npz"
    if path.exists():
        studies[name] = design.DesignResult.load(str(path))
    vpath = RESULTS / f"design_{name}_verify.json"
    if vpath.exists():
        with open(vpath) as fh:
            checks[name] = (json.load(fh), dict(np.load(RESULTS / f"design_{name}_verify.npz")))
print("studies found:", list(studies) or "none (run studies/design_studies.py)")
print("verified:", list(checks))

for name, res in studies.items():
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.2), constrained_layout=True)
    axes[0].plot(res.objective, ".-", ms=2, lw=0.7)
    axes[0].set(title=f"{name}: objective", xlabel="step")
    axes[1].plot(res.max_abs_z, ".-", ms=2, lw=0.7)
    axes[1].axhline(1.0, color="k", lw=0.5)
    axes[1].set(title="true max |z| (non-speed modes)", xlabel="step",
                ylim=(0, min(3.0, np.nanmax(res.max_abs_z) * 1.05)))
    if res.constraints.shape[-1]:
        styles = ("-", "--", ":")
        for j, cname in enumerate(res.constraint_names):
            c = res.constraints[:, :, j]
            # violation: |h| for an equality, max(0, g) for an inequality
            v = np.abs(c) if res.constraint_kinds[j] == "eq" else np.maximum(c, 0.0)
            axes[2].plot(v + 1e-12, styles[j % 3], lw=0.7)
        axes[2].set(yscale="log", title="violation (" + ", ".join(
            f"{n} {s}" for n, s in zip(res.constraint_names, ("—", "- -", "··"))) + ")",
            xlabel="step")
    else:
        axes[2].plot(res.accepted.mean(axis=1), ".-")
        axes[2].set(title="fraction of steps accepted", xlabel="step")
    plt.show()
    print(f"{name}: {res.theta.shape[1]} starts with a cycle, "
          f"{len(res.meta.get('dropped_starts', []))} dropped, {res.meta['steps_done']} steps, "
          f"{res.meta.get('wall_s', float('nan')):.0f} s; steps accepted "
          f"{res.accepted[1:].mean():.0%}")
    try:
        b = res.best()
        print(f"  best feasible start {b}: objective {res.objective[-1, b]:.5g}, true max|z| "
              f"{res.max_abs_z[-1, b]:.4f}")
        print("  design:", {k: round(v, 4) for k, v in res.design(b).items()})
    except ValueError as e:
        i = int(np.nanargmin(res.max_abs_z[-1]))
        print(f"  {e}; lowest final max|z|: start {i}, {res.max_abs_z[-1, i]:.4f}, "
              f"constraints {dict(zip(res.constraint_names, res.constraints[-1, i].round(4)))}")

# %% [markdown]
# ## Verification: re-solved from the default guess
#
# For every start's final design: the status of the cold solve, the largest difference of its
# cycle state from the optimiser's warm one, and max |z| both ways (they agree when the cold
# solve finds the same cycle).  Below, the analysed start's root locus, its cycle, and the
# deviation of a nonlinear simulation from a perturbed state against the decay that max |z|
# over *all* modes predicts (the speed mode included: a dissipative cycle's speed mode is not
# neutral).  (`stable-runner`'s |Δx| of 10⁻²–10⁻¹ is not a different cycle: that run was
# stopped after a periodic save of the optimiser, which then wrote the next step's cycle beside
# the last recorded design — fixed since; V, impulse and |z| agree to the digits printed.)

# %%
for name, (v, arr) in checks.items():
    print(f"— {name}: analysed start {v['analysed_start']} "
          f"({'feasible' if v['analysed_is_feasible'] else 'not feasible'})")
    for d in v["lanes"]:
        print(f"  start {d['start']:>2}: cold {d['status']:>10}, |Δx| "
              f"{d['state_difference']:.1e}, max|z| {d['max_abs_z']:.4f} (warm "
              f"{d['max_abs_z_warm']:.4f}), |z_speed| "
              f"{max(d['speed_mode_abs_z'] or [np.nan]):.4f}, V {d['speed']:.4f}")
    if "simulation" in v:
        print("  simulation:", v["simulation"])

for name, (v, arr) in checks.items():
    panels = [k for k in ("locus_p", "cycle_t", "simulation_deviation") if k in arr]
    if not panels:
        continue
    if "locus_p" in arr:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        plot_root_locus(arr["locus_p"], arr["locus_eigenvalues"], arr["locus_labels"],
                        param_name=v["locus"]["param"], ax=ax, mode_names=MODES[name])
        ax.set_title(f"{name}, start {v['analysed_start']}: eigenvalues vs "
                     f"{v['locus']['param']}", fontsize=9)
        plt.show()
    if "cycle_t" in arr:
        tr = CycleTrajectory(
            t=arr["cycle_t"], theta_c=arr["cycle_theta_c"], theta_f=arr["cycle_theta_f"],
            l_c=arr["cycle_l_c"], hip=arr["cycle_hip"],
            phase=np.where(arr["cycle_phase"], "stance", "flight"),
            tau_b=float(arr["cycle_tau"][0]), tau0=float(arr["cycle_tau"][1]),
            params=type("P", (), {"R": float(arr["cycle_R"])}))
        plot_cycle(tr)
        plt.show()
    if "simulation_deviation" in arr:
        dev = arr["simulation_deviation"]
        k = np.arange(1, len(dev) + 1)
        zmax = v["simulation"]["max_abs_z_all_modes"]
        fig, ax = plt.subplots(figsize=(6, 3))
        ax.semilogy(k, dev, ".", ms=3, label="nonlinear simulation")
        ax.semilogy(k, dev[0] * zmax ** (k - 1), "k--", lw=0.8,
                    label=f"∝ max|z|ᵏ (all modes) = {zmax:.3f}ᵏ")
        ax.set(xlabel="stride", ylabel="|x_k − x*|", title=f"{name}: perturbed cycle")
        ax.legend(fontsize=8)
        plt.show()
