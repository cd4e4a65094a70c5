# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Passive running with friction (McGeer 1989 §11, figures 18–19), across the whole range of μ
#
# With finite μ the foot slides after touchdown where no landing impulse can stop it, then
# sticks — or slips again — before take-off; the cycle gains a sixth take-off variable (the
# foot's sliding speed) and a "slip" mode.  The stride map is only piecewise smooth: where the
# sequence of stance boundary conditions changes, the branch has a kink.  `trace_family("mu")`
# steps across each change at ordinary step sizes and reports it as a `regime_change` special
# point (continuation's `regime_fn`, fed by the running model's slip sequence).  Above
# μ = cot θ_CT ≈ 2.07 the sticking force at take-off is inside the cone and the zero-slip cycle
# itself is a Coulomb cycle; the cycles at μ = 3 … 1000 show the distance to it.
#
# The family takes minutes to compile and trace on a 2-core CPU, so this notebook plots the one
# stored by `python studies/friction_family.py` (which traces it with
# `trace_family("mu", 0.25, 2.3, max_steps=80, ds=0.05)`, checks the located changes against
# cot θ_CT and saves it with `GaitFamily.save`).  Set `RECOMPUTE = True` to run that study
# again from here (minutes) before the stored results are loaded.

# %%
import json
import pathlib
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np

from jaxgait.gait import GaitFamily
from jaxgait.plotting import plot_root_locus
from jaxgait.running import slip_sequence_string

RECOMPUTE = False
RESULTS = pathlib.Path("..") / "studies" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("studies") / "results"

if RECOMPUTE:  # the study's own script traces, checks and stores the family again
    subprocess.run([sys.executable, str(RESULTS.parent / "friction_family.py")])
fam_mu = GaitFamily.load(str(RESULTS / "friction_family"))
study = json.loads((RESULTS / "friction_family.json").read_text())
high = study["high_mu"]
print("checks of the stored study:", {k: "ok" if v else "FAILED"
                                      for k, v in study["checks"].items()})
# the located changes of the slip sequence (special points of the branch, saved with it)
changes = [(float(sp.p), str(sp.extras["regime_from"]), str(sp.extras["regime_to"]),
            np.asarray(sp.extras["eigenvalues"]))
           for sp in fam_mu.branch.special_points if sp.kind == "regime_change"]

# %%
for mu, a, b, _ in changes:
    print(f"μ = {mu:.5f}: {a} → {b}")
print(f"{len(fam_mu.p)} cycles, the family ends: {fam_mu.end}; cot θ_CT = {1 / np.tan(0.45):.5f}")
print("μ ≥ 3:", dict(zip(high["mu"], high["status"])), "distance to the zero-slip cycle",
      np.asarray(high["distance_to_zero_slip"]))
fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
plot_root_locus(fam_mu.p, fam_mu.eigenvalues, fam_mu.labels, param_name="μ", ax=ax[0],
                mode_names=fam_mu.mode_names)
for _, _, _, z in changes:
    ax[0].plot(z.real, z.imag, "kx", ms=9)
ax[1].plot(fam_mu.p, fam_mu.max_magnitude, "-", label="largest non-speed |z|")
ax[1].plot(fam_mu.p, 1e4 * np.asarray(fam_mu.gamma), "--", label="slope γ × 10⁴")
for mu, _, b, _ in changes:
    ax[1].axvline(mu, color="k", lw=0.8, ls=":")
    ax[1].text(mu, ax[1].get_ylim()[1], f" {b}", rotation=90, va="top", fontsize=8)
ax[1].set_xlabel("μ"); ax[1].legend(loc="center left");

# %% [markdown]
# ## Figure 18a: the cycle features against the friction coefficient
#
# *Figure 18a: features of the passive cycle of an otherwise conservative biped on surfaces
# of various μ; effects begin to appear on surfaces a human runner would call slippery
# (μ < 0.25).*  The stored family's speed, stance and flight times (its outputs), the located
# changes of the slip sequence dotted.

# %%
fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
for a, key, name in zip(ax, ("speed", "tau_c", "tau_b"), ("V", "τ_c", "τ_b")):
    y = np.asarray(fam_mu.outputs[key])
    a.plot(fam_mu.p, y, ".-")
    for mu, *_ in changes:
        a.axvline(mu, color="k", lw=0.8, ls=":")
    a.set_xlabel("μ"); a.set_ylabel(name)
    print(f"{name}: {y[0]:.4f} at μ = {fam_mu.p[0]:.3g}, {y[-1]:.4f} at μ = {fam_mu.p[-1]:.3g} "
          f"({100 * (y[0] - y[-1]) / y[-1]:+.2f} %)")
ax[0].set_title("figure 18a (μ ≥ 0.25: the paper's effects start below)", fontsize=10);

# %% [markdown]
# ## Figure 19: friction on a biped with stance damping
#
# *Figure 19a: the effect of friction on a biped with stance damping, which therefore needs an
# appreciable slope; the steady speed increases dramatically as the slope becomes slippery.
# 19b: running down such a hill would be very unstable.*  §11: the same parameters as
# figure 18 with stance damping added; with finite friction the landing impulse is precluded,
# and the foot slides "backward–none" at high μ and "backward–forward–none–backward" at low μ.
# The damping ratio is not in the text: ours is figure 10's ζ = 0.06 (§7; d_leg = 0.537 at
# K_leg = 20), the Table 1 biped otherwise, traced from μ = 2.3 down by
# `python studies/running_figures.py --only 19` (`trace_family("mu", …)`, which uses
# `running.FRICTION_OPTIONS`; stored under `studies/results/running_figures/fig19`).

# %%
STUDY = RESULTS / "running_figures"
e19 = json.loads((STUDY / "manifest.json").read_text())["families"]["fig19"]
fam19 = GaitFamily.load(str(STUDY / "fig19"))
seq19 = [slip_sequence_string(q) for q in fam19.outputs["slip_sequence"]]
print(f"fig19: {e19['points']} cycles, μ in [{e19['p_reached'][0]:.3g}, "
      f"{e19['p_reached'][1]:.3g}]; the branch ends: {e19['end']}; chosen here: {e19['chosen']}")
for sp in fam19.branch.special_points:
    extra = (f": {sp.extras['regime_from']} → {sp.extras['regime_to']}"
             if sp.kind == "regime_change" else "")
    print(f"  {sp.kind} at μ = {float(sp.p):.4f}{extra}")
V19 = np.asarray(fam19.outputs["speed"])
hi, lo = int(np.argmax(fam19.p)), int(np.argmin(fam19.p))
print("  paper: 'backward–none' (B S) at high μ, 'backward–forward–none–backward' (B F S B) at "
      "low μ; here, by μ (S: sticking, with a landing impulse where it is inside the cone):")
runs = []  # (sequence, μ of its points) in the traced order
for mu, q in zip(fam19.p, seq19):
    if runs and runs[-1][0] == q:
        runs[-1][1].append(mu)
    else:
        runs.append((q, [mu]))
for q, mus in runs:
    print(f"    {q:14s} μ = {max(mus):.3g} … {min(mus):.3g}")
print(f"  paper: the speed 'increases dramatically' on a slippery slope; here V = "
      f"{V19[hi]:.3f} at μ = {fam19.p[hi]:.3g}, {V19[lo]:.3f} at μ = {fam19.p[lo]:.3g}; slope γ "
      f"{fam19.gamma[hi]:.4f} → {fam19.gamma[lo]:.4f}")
print(f"  paper: 'very unstable'; here largest non-speed |z| {fam19.max_magnitude[hi]:.3f} → "
      f"{fam19.max_magnitude[lo]:.3f}")
fig, ax = plt.subplots(1, 3, figsize=(15, 4.3))
ax[0].plot(fam19.p, V19, ".-"); ax[0].set_ylabel("speed V")
ax[1].plot(fam19.p, fam19.gamma, ".-"); ax[1].set_ylabel("slope γ (+ downhill)")
for a in ax[:2]:
    a.set_xlabel("μ")
    for sp in fam19.branch.special_points:
        if sp.kind == "regime_change":
            a.axvline(float(sp.p), color="k", lw=0.8, ls=":")
ax[0].set_title("figure 19a", fontsize=10)
plot_root_locus(fam19.p, fam19.eigenvalues, fam19.labels, param_name="μ", ax=ax[2],
                mode_names=fam19.mode_names)
ax[2].set_title("figure 19b: root locus against μ", fontsize=10);
