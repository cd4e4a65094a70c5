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
# # Transients, open and closed loop (McGeer 1989 §9, figures 15–16)
#
# A perturbed take-off state run through the *exact* stride map for 20 strides
# (`control.transient`), beside the linearised S-to-S prediction `Mᵏ Δx_0` (eq 23; M = ∇S in
# open loop, ∇S − ∇_c S K under feedback), with each stride's landing impulse.
#
# - **16a**: the figure-2 biped (identified in this project from eqs 24–25: see
#   `identify_figure2.ipynb`), zero slip, stabilised by an LQR law on stance thrust l_θ
#   (eq 26; the printed gain is withheld, so `control.lqr(…, controls=("l_theta",))` with
#   McGeer's equal weights), perturbed along the closed-loop mode of largest |z| to just below
#   the stumbling limit (`control.stumbling_limits` along it);
# - **16b**: the same biped, law and perturbation with μ = 0.6;
# - **15a/b**: an open-loop transient along the totter mode with μ = 0.6, of a cycle with a
#   stable totter pair near the unit circle; 15b just below the stumbling limit, 15a half of it.
#
# The friction stride programs compile for minutes on 2 cores, so the transients are computed by
# `python studies/transient_figures.py` and this notebook draws the stored ones with
# `control.plot_transient`.  Set `RECOMPUTE = True` to run that study again first.

# %%
import json
import pathlib
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np

from jaxgait import control

RECOMPUTE = False
RESULTS = pathlib.Path("..") / "studies" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("studies") / "results"
if RECOMPUTE:
    subprocess.run([sys.executable, str(RESULTS.parent / "transient_figures.py")], check=True)
study = json.loads((RESULTS / "transients.json").read_text())
data = dict(np.load(RESULTS / "transients.npz"))
ARRAYS = ("states", "linear", "controls", "linear_controls", "stride_status", "status",
          "failed_at", "perturbation", "gain", "matrix", "state", "control")


def stored(key):
    """The stored :class:`~jaxgait.control.Transient` of one figure."""
    rec = study[key]
    return control.Transient(
        **{f: data[f"{key}_{f}"] for f in ARRAYS},
        outputs={name: data[f"{key}_out_{name}"] for name in rec["outputs"]},
        state_names=tuple(rec["state_names"]), control_names=tuple(rec["control_names"]),
        closed_loop=rec["closed_loop"])


def modes(rec, which):
    m = rec[which]
    return ", ".join(f"{a:.3f}∠{p:+.2f}" for a, p in zip(m["abs"], m["phase"]))


def relative_linear_error(tr, index=None):
    """max_k |Δx_k − Mᵏ Δx_0| over max_k |Δx_k|: how well the linear prediction holds."""
    dev, lin = (tr.deviations, tr.linear) if index is None else (tr.deviations[index],
                                                                 tr.linear[index])
    return float(np.nanmax(np.abs(dev - lin)) / np.nanmax(np.abs(dev)))


# %% [markdown]
# ## Closed loop, zero slip (figure 16a)
#
# *The transient after a perturbation on the cycle of figure 2, just below the stumbling limit.
# The cycle is passively unstable, so it is stabilised by feedback on stance thrust.  The stance
# foot cannot slip, which calls for a negative (downward) impulse on many landings: physically
# impossible.*

# %%
r16a = study["16a"]
tr16a = stored("16a")
fig = control.plot_transient(tr16a, title="figure 16a: figure-2 biped, l_θ LQR, zero slip")
plt.show()
lim = r16a["limit"]
print("open-loop modes |z|∠phase:", modes(r16a, "open_modes"))
print("closed-loop modes (our Table 4; the paper's values are withheld):",
      modes(r16a, "closed_modes"))
print(f"stumbling limit along the mode (±): [{lim['amplitude'][0]:.4f}, {lim['upper'][0]:.4f}] "
      f"and [{lim['amplitude'][1]:.4f}, {lim['upper'][1]:.4f}] (paper: 'about the same for "
      f"perturbations in the positive and negative sense')")
print(f"perturbation: {r16a['below_limit']} × the limit = {r16a['amplitude']:.4f}; "
      f"outcome {r16a['status'][0]}")
imp = tr16a.outputs["impulse"]
print(f"negative landing impulses: {r16a['negative_impulses']} of {np.isfinite(imp).sum()} "
      f"landings (the paper: 'many'); the cycle's own impulse {r16a['cycle_impulse']:.1e}")
print(f"linear prediction's relative error: {relative_linear_error(tr16a):.2f}")
# the stored closed loop M = A − BK of the transient has the LQR design's modes, and the
# transient starts at the perturbation
z_M = np.sort_complex(np.linalg.eigvals(tr16a.matrix))
z_lqr = np.sort_complex(np.asarray(r16a["closed_modes"]["abs"])
                        * np.exp(1j * np.asarray(r16a["closed_modes"]["phase"])))
assert np.allclose(z_M, z_lqr, atol=1e-8), (z_M, z_lqr)
assert np.allclose(tr16a.deviations[..., 0, :], tr16a.perturbation, atol=1e-12)

# %% [markdown]
# ## Closed loop with friction, mu = 0.6 (figure 16b)
#
# *With finite friction (μ = 0.6) the anomalous landing impulses are resolved; the perturbation
# as in 16a.  The two transients are similar, and there is almost no difference in the
# stumbling limit.*
#
# The μ = 0.6 cycle has six take-off variables (the foot's slip speed v_foot added); the law
# is 16a's (zero weight on v_foot) and the perturbation 16a's in the five shared variables.

# %%
if "16b" in study:
    r16b = study["16b"]
    tr16b = stored("16b")
    fig = control.plot_transient(tr16b, title="figure 16b: the same, μ = 0.6")
    plt.show()
    print("slip sequence of the cycle:", r16b["slip_sequence"])
    print("closed-loop modes with 16a's law:", modes(r16b, "closed_modes"))
    la, lb = r16a["limit"], r16b["limit"]
    print(f"stumbling limit (+): zero slip {la['amplitude'][0]:.4f} | μ = 0.6 "
          f"{lb['amplitude'][0]:.4f};  (−): {la['amplitude'][1]:.4f} | {lb['amplitude'][1]:.4f}")
    print(f"negative landing impulses: {r16b['negative_impulses']} (16a: "
          f"{r16a['negative_impulses']}); outcome {r16b['status'][0]}")
    n = min(tr16a.deviations.shape[-1], tr16b.deviations.shape[-1])
    diff = np.nanmax(np.abs(tr16a.deviations[..., :5] - tr16b.deviations[..., :5]))
    print(f"largest difference of the two transients in the shared variables: {diff:.4f} "
          f"(largest deviation {np.nanmax(np.abs(tr16a.deviations)):.4f})")
else:
    print("figure 16b not computed yet (python studies/transient_figures.py --only 16b)")

# %% [markdown]
# ## Open loop: the totter mode with friction (figure 15a)
#
# *The transient after an initial excitation of the totter mode; the cycle is similar to those
# of figure 14, its totter eigenvalues z = 0.96 e^{±2.7i}: a slow oscillatory decay.  Symbols:
# stance and swing angles at take-off from the exact stride function; lines: the best fit by
# the linearised S-to-S equations.  Two strides are one full scissor of the legs.  Finite
# friction.*
#
# Figure 14's parameters are not in the text: the cycle here is the Table 1 biped with
# K_hip = 0.23 and stance damping ratio 0.03 on the slope that balances it, μ = 0.6.  Our
# dashed lines are the linear *prediction* from the same Δx_0, not a fit.

# %%
if "15" in study:
    r15 = study["15"]
    tr15 = stored("15")
    zt = complex(*r15["totter_z"])
    print(f"totter pair: paper 0.96 e^(±2.7i) | ours {abs(zt):.3f} e^(±{abs(np.angle(zt)):.2f}i)"
          f"; slope γ = {r15['gamma']:.4f}; slip sequence {r15['slip_sequence']}")
    print("open-loop modes:", modes(r15, "open_modes"))
    fig = control.plot_transient(tr15, index=0, title="figure 15a: totter excitation, μ = 0.6")
    plt.show()
    print(f"amplitude {r15['amplitudes'][0]:.4f}; relative error of the linear prediction "
          f"{relative_linear_error(tr15, 0):.2f}")
else:
    print("figure 15 not computed yet (python studies/transient_figures.py --only 15)")

# %% [markdown]
# ## Twice the perturbation, at the stumbling limit (figure 15b)
#
# *The perturbation twice that of 15a, as large as it can be without a stumble.  The patterns
# are qualitatively similar, but nonlinear effects appear and the linearisation fits poorly.*

# %%
if "15" in study:
    fig = control.plot_transient(tr15, index=1, title="figure 15b: twice the perturbation")
    plt.show()
    lim = r15["limit"]
    print(f"stumbling limit along the totter direction (±): {lim['amplitude'][0]:.4f} / "
          f"{lim['amplitude'][1]:.4f} (paper: about the same both ways); 15b at "
          f"{r15['below_limit']} × it, {r15['amplitudes'][1]:.4f}; outcome {r15['status'][1]}")
    print(f"relative error of the linear prediction: 15a {relative_linear_error(tr15, 0):.2f}, "
          f"15b {relative_linear_error(tr15, 1):.2f} (the paper: a reasonable fit, a poor one)")
