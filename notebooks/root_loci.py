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
# # Root loci of passive running (McGeer 1989, figures 5–9)
#
# Steady running cycles of the Table 1 biped are traced with pseudo-arclength continuation
# (`jaxgait.running.trace_family`, built on the generic `continuation` package), and the
# eigenvalues of the stride-to-stride Jacobian ∇S (eq 6, exact by forward-mode autodiff) are
# followed along each family.  Mode labels (speed, swing, totter) are tracked from point to
# point by eigenvector overlap.
#
# Sizes are kept small so that this notebook runs in CI; raise `STEPS` for smooth curves.

# %%
import numpy as np
import matplotlib.pyplot as plt

import jaxgait
jaxgait.enable_compile_cache()  # reuse compilations across processes
jaxgait.enable_fast_compile()  # XLA CPU fusion emitters off: a third less compile time
from jaxgait.running import RunningParams, find_cycle, trace_family
from jaxgait.plotting import plot_root_locus, plot_cycle_outputs

STEPS = 14  # continuation steps per family (CI size)

# %% [markdown]
# ## The default cycle and its modes (Table 2's layout)

# %%
cyc = find_cycle()
print("status:", jaxgait.status_word(cyc.status))
print("take-off state:", np.round(np.asarray(cyc.state), 5), " γ =", float(cyc.gamma))
for lab, z in zip(np.asarray(cyc.modes.labels), np.asarray(cyc.modes.eigenvalues)):
    print(f"{jaxgait.running.MODE_NAMES[lab]:7s} |z| = {abs(z):.3f}  phase = {np.angle(z):+.2f}")

# %% [markdown]
# ## Cadence: the hip spring K_hip (figure 7)
# As K_hip increases the totter eigenvalues move in along the broad outer arc, split along the
# negative real axis, rejoin and arc back near the rim of the unit circle; the swing pair
# follows a small inner arc and the speed eigenvalue stays at 1.

# %%
fam_k = trace_family("K_hip", 0.1, 0.5, max_steps=STEPS)
print("end:", fam_k.end)
print("special points:", [(sp.kind, round(float(sp.p), 4)) for sp in fam_k.branch.special_points])
plot_root_locus(fam_k.p, fam_k.eigenvalues, fam_k.labels, param_name="K_hip");

# %%
out = dict(fam_k.outputs, gamma=fam_k.gamma)
plot_cycle_outputs(fam_k.p, out, param_name="K_hip");

# %% [markdown]
# ## Speed via the take-off angle θ_CT (figures 3 and 5)
# The cycle amplitude sets the speed; the stride period stays near half the scissor period.

# %%
fam_th = trace_family("theta_ct", 0.45, 0.65, max_steps=STEPS)
print("end:", fam_th.end)
fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
plot_root_locus(fam_th.p, fam_th.eigenvalues, fam_th.labels, param_name="θ_CT", ax=ax[0])
ax[1].plot(fam_th.outputs["speed"], fam_th.outputs["tau0"], label="τ₀")
ax[1].plot(fam_th.outputs["speed"], fam_th.outputs["tau_c"], label="τ_c")
ax[1].plot(fam_th.outputs["speed"], fam_th.outputs["tau_b"], label="τ_b")
ax[1].set_xlabel("speed V"); ax[1].legend(); ax[1].set_title("timing versus speed");
# one eigenvalue stays at 1 along a conservative family
print("max |z_speed − 1| along the branch:",
      float(np.max(np.abs(fam_th.eigenvalues[fam_th.labels == 0] - 1))))

# %% [markdown]
# Figure 3's amplitude axis: *speed rises with the scissor amplitude; the stride period stays
# near half the scissor period* (2π/ω_sc = 1.41 for Table 1, §6; eq 64).  V and the
# stance/flight ratio τ_c/τ_b against θ_CT, and τ₀ beside half the scissor period.

# %%
from jaxgait.running import scissor_frequency  # noqa: E402

half_scissor = float(np.pi / scissor_frequency(RunningParams.create()))
fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
ax[0].plot(fam_th.p, fam_th.outputs["speed"], ".-"); ax[0].set_ylabel("speed V")
ax[1].plot(fam_th.p, fam_th.outputs["tau_c"] / fam_th.outputs["tau_b"], ".-")
ax[1].set_ylabel("stance / flight  τ_c / τ_b")
ax[2].plot(fam_th.p, fam_th.outputs["tau0"], ".-", label="τ₀")
ax[2].axhline(half_scissor, color="0.5", ls="--", label="half the scissor period")
ax[2].legend()
for a in ax:
    a.set_xlabel("θ_CT")
ax[0].set_title("figure 3: the amplitude axis", fontsize=10)
print(f"V from {fam_th.outputs['speed'][0]:.3f} to {fam_th.outputs['speed'][-1]:.3f} over θ_CT "
      f"in [{fam_th.p.min():.3f}, {fam_th.p.max():.3f}]; τ₀ / (half scissor period) in "
      f"[{np.min(fam_th.outputs['tau0']) / half_scissor:.3f}, "
      f"{np.max(fam_th.outputs['tau0']) / half_scissor:.3f}]")

# %% [markdown]
# ## Stance damping (figure 9)
# Damping makes the cycle dissipative: it now needs a downhill slope γ (= its specific
# resistance, eq 7), the speed eigenvalue moves inside the unit circle, and the totter arc bends
# inwards.  We start from a stiffer hip (K_hip = 0.3) where the totter mode is near neutral.

# %%
base = RunningParams.create(K_hip=0.3)
fam_d = trace_family("d_leg", 0.0, 0.6, base, max_steps=STEPS)
print("end:", fam_d.end)
fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
plot_root_locus(fam_d.p, fam_d.eigenvalues, fam_d.labels, param_name="d_leg", ax=ax[0])
ax[1].plot(fam_d.p, fam_d.gamma)
ax[1].set_xlabel("d_leg"); ax[1].set_ylabel("slope γ = specific resistance");

# %% [markdown]
# ## Where is passive running stable?
# The largest non-speed |z| along each family (below 1 = stable):

# %%
for name, fam in [("K_hip", fam_k), ("θ_CT", fam_th), ("d_leg (K_hip=0.3)", fam_d)]:
    margin = np.where(fam.labels != 0, np.abs(fam.eigenvalues), 0).max(axis=1)
    stable = fam.p[margin < 1]
    rng = f"{stable.min():.3g} … {stable.max():.3g}" if stable.size else "nowhere in range"
    print(f"{name:18s} stable for {rng}")

# %% [markdown]
# Friction (figures 18–19, the whole range of μ) is in `friction.ipynb`.
