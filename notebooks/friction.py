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
