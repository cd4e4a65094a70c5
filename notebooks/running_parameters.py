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
# # Parameter studies of passive running (McGeer 1989, figures 3, 4, 6–14, 20–23)
#
# McGeer's running report varies one parameter of the biped at a time and shows the steady
# cycle's features and its root locus — the eigenvalues z of the stride-to-stride Jacobian ∇S
# (eq 6) — along the family.  Each family here is one `running.trace_family` call for the
# paper's Table 1 biped (`RunningParams()` defaults: K_leg = 20, K_hip = 0.2, m_T = 0.8,
# c = 0.7, r_gyr = 1/3, R = w = 0, θ_CT = 0.45), with the change the caption asks for.  The
# figures' own parameter lists were printed on the lost figures: where the text gives a value
# it is used, every other choice is listed with the family (`chosen`).
#
# The families take minutes to compile and trace on a 2-core CPU, so this notebook plots the
# ones stored by `python studies/running_figures.py` (`GaitFamily.save` under
# `studies/results/running_figures/`, with a `manifest.json` of the parameters, the ranges,
# the wall times, the jaxgait version and commit).  Set `RECOMPUTE = True` to run the study
# again from here (it traces only the families not yet stored; `--force` traces all again).
#
# A family that ends before its range does (the flight phase vanishes, a negative landing
# impulse trips the cycle, the corrector fails at a fold) is a physical result; each section
# prints where and why its branch stopped.  Where the text prints a number the section prints
# the paper's beside ours.

# %%
import functools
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
STUDY = RESULTS / "running_figures"

if RECOMPUTE:  # the study's own script traces and stores what is missing
    subprocess.run([sys.executable, str(RESULTS.parent / "running_figures.py")])
manifest = json.loads((STUDY / "manifest.json").read_text())
FAMILIES = manifest["families"]
for name, why in manifest.get("failed", {}).items():
    print(f"{name}: not traced — {why}")

TOTTER = 2  # mode label (running.MODE_NAMES: speed, swing, totter, slip)


@functools.cache
def load(name):
    """The stored family ``name``, its manifest entry and its derived quantities."""
    fam = GaitFamily.load(str(STUDY / name))
    entry = FAMILIES[name]
    return fam, entry, {k: np.asarray(v, float) for k, v in entry.get("derived", {}).items()}


def describe(name):
    fam, e, _ = load(name)
    sps = ", ".join(f"{sp['kind']} at {sp['p']:.4g}" for sp in e["special_points"]) or "none"
    print(f"{name}: {e['param']} from {e['p_from']:g} towards {e['p_to']:g}, changes "
          f"{e['base_changes'] or 'none'}, θ_CT = {e['theta_ct']:g}"
          f"{', constant scissor frequency' if e['constant_scissor'] else ''}\n"
          f"  chosen here: {e['chosen']}\n"
          f"  {e['points']} cycles, {e['param']} in [{e['p_reached'][0]:.4g}, "
          f"{e['p_reached'][1]:.4g}]; the branch ends: {e['end']}\n"
          f"  special points: {sps}; traced in {e['wall_s']:.0f} s")


def locus(name, ax, label=None):
    fam, e, _ = load(name)
    plot_root_locus(fam.p, fam.eigenvalues, fam.labels, param_name=label or e["param"],
                    ax=ax, mode_names=fam.mode_names)
    ax.set_title(f"{name}: root locus against {label or e['param']}", fontsize=10)


def totter_max(fam):
    """Largest |z| of the totter pair at each point."""
    return np.where(fam.labels == TOTTER, np.abs(fam.eigenvalues), 0).max(axis=1)


def crossing(x, y, level=1.0):
    """The first x where y crosses ``level`` (linear interpolation), or NaN."""
    x, y = np.asarray(x, float), np.asarray(y, float) - level
    i = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    if not i.size:
        return float("nan")
    i = i[0]
    return float(x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i]))


def joined(low, high):
    """Two families traced from one start in opposite directions, as one in increasing
    parameter order: ``(p, outputs, eigenvalues, labels, max_magnitude)``."""
    a, b = load(low)[0], load(high)[0]
    if a.p[-1] > a.p[0]:
        a, b = b, a
    cat = lambda x, y: np.concatenate([x[::-1], y[1:]])  # noqa: E731
    out = {k: cat(a.outputs[k], b.outputs[k]) for k in ("speed", "tau0", "tau_c", "tau_b",
                                                          "impulse", "K_hip")}
    out["gamma"] = cat(a.gamma, b.gamma)
    return (cat(a.p, b.p), out, cat(a.eigenvalues, b.eigenvalues), cat(a.labels, b.labels),
            cat(a.max_magnitude, b.max_magnitude))


def compare(what, paper, ours):
    print(f"  {what:58s} paper: {paper:>14s}   here: {ours}")


def stable_range(x, fam):
    s = np.asarray(x)[fam.max_magnitude < 1 + 1e-9]
    return f"{s.min():.3g} … {s.max():.3g}" if s.size else "nowhere"


# %% [markdown]
# ## Figure 3: speed by the scissor amplitude
#
# *Figure 3: increasing the amplitude of the legs' scissor action increases the running speed
# (V normalised by sqrt(g l₀); humans run at 1 < V < 4).  While the stance/flight ratio
# changes with speed, the time for one cycle remains nearly constant at just over half the
# scissor-mode period.*  The Table 1 biped, θ_CT traced both ways from 0.45.

# %%
describe("fig3_low"); describe("fig3")
p3, out3, *_ = joined("fig3_low", "fig3")
half3 = np.pi / np.asarray(FAMILIES["fig3"]["derived"]["omega_sc"])[0]  # eq 64, K_hip fixed
fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
ax[0].plot(p3, out3["speed"], ".-"); ax[0].set_ylabel("speed V")
ax[1].semilogy(p3, out3["tau_c"] / out3["tau_b"], ".-")
ax[1].set_ylabel("stance / flight τ_c / τ_b")
ax[2].plot(p3, out3["tau0"] / half3, ".-"); ax[2].set_ylabel("τ₀ / (half the scissor period)")
for a in ax:
    a.set_xlabel("θ_CT")
ax[0].set_title("figure 3", fontsize=10)
print("agreement with the text:")
compare("speed range traced", "1 < V < 4 (humans)",
        f"V = {np.min(out3['speed']):.3f} … {np.max(out3['speed']):.3f}")
r = out3["tau_c"] / out3["tau_b"]
compare("stance/flight ratio changes with speed", "(not printed)",
        f"τ_c/τ_b = {r.max():.2f} … {r.min():.2f}")
compare("cycle time: just over half the scissor period", "> 1, ≈ 1",
        f"τ₀ / (π/ω_sc) = {np.min(out3['tau0']) / half3:.3f} … "
        f"{np.max(out3['tau0']) / half3:.3f}")

# %% [markdown]
# ## Figures 4 and 6: speed by the stance stiffness K_leg
#
# *Figure 4: an alternative to controlling speed via scissor amplitude is adjustment of the
# stance stiffness. The technique fails at low speed, because the swing leg makes contact
# before the stance leg can lift off. The stance/flight ratio changes with speed, but the
# stride period stays nearly constant.  Figure 6: the root locus; much the same as figure 5.*
#
# §12.1 says figure 4 has θ_CT = 0.6, but the Table 1 biped has no cycle at θ_CT = 0.6 and
# K_leg = 20 (the swing foot touches down before lift-off), so the family is at θ_CT = 0.45,
# traced from K_leg = 20 down (softer, slower) and up.

# %%
for name in ("fig4_soft", "fig4_stiff"):
    describe(name)
K, cat, z4, lab4, mag4 = joined("fig4_soft", "fig4_stiff")
fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
plot_root_locus(K, z4, lab4, param_name="K_leg", ax=ax[0], mode_names=load("fig4_soft")[0].mode_names)
ax[0].set_title("figure 6: root locus against K_leg", fontsize=10)
for k, lab in (("tau0", "τ₀ (stride)"), ("tau_c", "τ_c (stance)"), ("tau_b", "τ_b (flight)")):
    ax[1].plot(cat["speed"], cat[k], label=lab)
ax[1].set_xlabel("speed V"); ax[1].legend(); ax[1].set_title("figure 4: timing against speed")
ax[2].plot(K, cat["speed"], label="V")
ax[2].plot(K, cat["tau_c"] / cat["tau0"], label="stance fraction τ_c / τ₀")
ax[2].set_xlabel("K_leg"); ax[2].legend(); ax[2].set_title("speed and stance fraction")
fig.subplots_adjust(wspace=0.35, hspace=0.35)
print("agreement with the text:")
compare("low-speed end of the K_leg control (fig 4)", "flight vanishes",
        f"{FAMILIES['fig4_soft']['end']} (V = {cat['speed'][0]:.3f})")
compare("stride period over the family (fig 4)", "'nearly constant'",
        f"τ₀ {cat['tau0'].min():.3f} … {cat['tau0'].max():.3f} for V {cat['speed'].min():.2f}"
        f" … {cat['speed'].max():.2f}; stance fraction {(cat['tau_c'] / cat['tau0']).min():.2f}"
        f" … {(cat['tau_c'] / cat['tau0']).max():.2f}")
compare("totter mode over the speed range (§6, fig 6)", "unstable throughout",
        f"largest non-speed |z| {mag4.min():.3f} … {mag4.max():.3f}")

# %% [markdown]
# ## Figure 7: cadence, the hip spring K_hip at two stance stiffnesses
#
# *Figure 7a: as K_hip increases the totter eigenvalues converge along a broad outer locus,
# split along the real axis, reverse and, as K_hip approaches 0.22, meet near z = −1; they
# then follow the arc of the unit circle.  Figure 7b: the same with a softer stance spring.
# Figure 7c: a larger K_hip raises the legs' scissor frequency, which is nearly equal to the
# cadence (the full-stride frequency).*
#
# Cadence here is the full-stride frequency 2π/(2τ₀) (a full stride is two steps of τ₀);
# ω_sc is eq 64 with each point's K_hip.

# %%
for name in ("fig7a", "fig7b"):
    describe(name)
fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
locus("fig7a", ax[0], "K_hip")
ax[0].set_title("figure 7a: K_leg = 20", fontsize=10)
locus("fig7b", ax[1], "K_hip")
ax[1].set_title(f"figure 7b: K_leg = {FAMILIES['fig7b']['base_changes']['K_leg']:g}",
                fontsize=10)
for i, name in enumerate(("fig7a", "fig7b")):
    fam, e, d = load(name)
    kleg = e["params"]["K_leg"]
    if i == 0:  # eq 64 does not involve K_leg
        ax[2].plot(fam.p, d["omega_sc"], color="k", label="scissor frequency ω_sc (eq 64)")
    ax[2].plot(fam.p, np.pi / fam.outputs["tau0"], "--", color=f"C{i}",
               label=f"cadence 2π/(2τ₀), K_leg = {kleg:g}")
ax[2].set_xlabel("K_hip"); ax[2].set_ylabel("frequency, rad per unit time")
ax[2].legend(fontsize=8); ax[2].set_title("figure 7c: scissor frequency and cadence")
fig.subplots_adjust(wspace=0.35, hspace=0.35)

fam7, _, d7 = load("fig7a")
fam7b, _, d7b = load("fig7b")
print("agreement with the text:")
flips = [round(sp["p"], 3) for sp in FAMILIES["fig7a"]["special_points"] if sp["kind"] == "flip"]
compare("K_hip where the totter pair meets near z = −1 (fig 7a)", "≈ 0.22",
        f"a multiplier crosses z = −1 (flip) at K_hip = {flips}")
compare("K_hip from which the totter |z| ≤ 1 (fig 7a: 'K_hip > 0.22')", "≈ 0.22",
        f"{crossing(fam7.p, totter_max(fam7)):.3f}")
compare("the same with the softer stance spring (fig 7b)", "(not printed)",
        f"{crossing(fam7b.p, totter_max(fam7b)):.3f}")
i02 = int(np.argmin(np.abs(fam7.p - 0.2)))
T_sc = 2 * np.pi / np.interp(0.2, fam7.p, d7["omega_sc"])
compare("scissor period 2π/ω_sc at K_hip = 0.2 (§6, eq 64)", "1.41", f"{T_sc:.3f}")
compare("cadence, full strides per second, l₀ = 0.9 m (the text rounds the period to 0.4 s)", "≈ 2.5",
        f"{1 / (T_sc * np.sqrt(0.9 / 9.81)):.2f} (from ω_sc); "
        f"{1 / (2 * np.interp(0.2, fam7.p, fam7.outputs['tau0']) * np.sqrt(0.9 / 9.81)):.2f}"
        " (from τ₀)")
ratio = d7["omega_sc"] * fam7.outputs["tau0"] / np.pi
compare("ω_sc τ₀ / π along fig 7a ('nearly equal')", "≈ 1 (§4)",
        f"{ratio.min():.3f} … {ratio.max():.3f}")

# %% [markdown]
# ## Figure 8: speed via θ_CT at a stiffer hip
#
# *Figure 8a: speed is the parameter, as in figure 5, but the hip stiffness is higher.  The
# totter eigenvalues converge to the real axis along a broad outer arc, split left and right,
# rejoin near z = −1 and split again nearly along the rim of the unit circle: jogging is
# unstable, running and sprinting near-neutral.  Figure 8b: the cycle features show the same
# trend with speed as in figures 3 and 4; the period is shorter, about the same as a fraction
# of the scissor period.*

# %%
for name in ("fig8_low", "fig8"):
    describe(name)
e8 = FAMILIES["fig8"]
th8, out8, z8, lab8, mag8 = joined("fig8_low", "fig8")
V8 = out8["speed"]
w8 = np.asarray(FAMILIES["fig8"]["derived"]["omega_sc"])[0]  # K_hip is fixed along θ_CT
tot8 = np.where(lab8 == TOTTER, np.abs(z8), 0).max(axis=1)
fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
plot_root_locus(th8, z8, lab8, param_name="θ_CT", ax=ax[0], mode_names=load("fig8")[0].mode_names)
ax[0].set_title(f"figure 8a: K_hip = {e8['params']['K_hip']:g}", fontsize=10)
for k, lab in (("tau0", "τ₀"), ("tau_c", "τ_c"), ("tau_b", "τ_b")):
    ax[1].plot(V8, out8[k], label=lab)
ax[1].set_xlabel("speed V"); ax[1].legend(); ax[1].set_title("figure 8b: timing against speed")
ax[2].plot(V8, tot8, label="totter |z|")
ax[2].plot(V8, w8 * out8["tau0"] / np.pi, label="ω_sc τ₀ / π")
ax[2].axhline(1, color="0.6", lw=0.8)
ax[2].set_xlabel("speed V"); ax[2].legend()
fig.subplots_adjust(wspace=0.35, hspace=0.35)
s8 = V8[mag8 <= 1 + 1e-9]
print("agreement with the text:")
compare("totter mode: 'jogging unstable, running and sprinting near-neutral'", "see left",
        f"largest non-speed |z| ≤ 1 for V in {s8.min():.3g} … {s8.max():.3g} of "
        f"{V8.min():.3g} … {V8.max():.3g}" if s8.size else "unstable throughout")
compare("low-speed end (θ_CT down)", "(not printed)", FAMILIES["fig8_low"]["end"])
# the biped is conservative, so its symmetric cycle lands with no impulse on level ground;
# where the totter pair grazes the unit circle the traced branch passes onto an asymmetric
# cycle whose landing impulse needs a slope (γ > 0)
asym = out8["impulse"] > 1e-6
if asym.any():
    print(f"  the branch carries a landing impulse (> 1e-6) at θ_CT = "
          f"{', '.join(f'{t:.4f}' for t in th8[asym])} ({asym.sum()} of {len(th8)} cycles; "
          f"γ ≤ {out8['gamma'].max():.1e}): an asymmetric cycle, not the symmetric one")
compare("τ₀ as a fraction of the scissor period (8b vs 7a)", "'about the same'",
        f"ω_sc τ₀/π = {(w8 * out8['tau0'] / np.pi).min():.3f} … "
        f"{(w8 * out8['tau0'] / np.pi).max():.3f} here, {ratio.min():.3f} … {ratio.max():.3f}"
        " on figure 7a's family")
compare("the period itself, shorter (8b)", "'substantially'",
        f"τ₀ = {out8['tau0'].mean():.3f} here (K_hip = 0.5), "
        f"{np.interp(0.2, fam7.p, fam7.outputs['tau0']):.3f} at K_hip = 0.2")

# %% [markdown]
# ## Figure 9b: speed, slope and landing impulse under stance damping
#
# *Figure 9b: if all other cycle parameters are held constant, then as damping increases so
# do the slope and running speed.  Damping makes the cycle asymmetric; stopping the foot on
# landing then calls for an impulse, normal to the stance leg.*  (Figure 9a, the root locus,
# is drawn in [Root loci](root_loci.ipynb); the same family is stored here, K_hip = 0.3.)

# %%
describe("fig9")
fam9, e9, d9 = load("fig9")
zeta9 = fam9.p / np.sqrt(4 * e9["params"]["K_leg"])
fig, ax = plt.subplots(1, 4, figsize=(18, 4.3))
locus("fig9", ax[0], "d_leg")
for a, y, lab in ((ax[1], fam9.gamma, "slope γ"), (ax[2], fam9.outputs["speed"], "speed V"),
                  (ax[3], fam9.outputs["impulse"], "landing impulse")):
    a.plot(zeta9, y); a.set_xlabel("damping ratio ζ = d_leg/√(4 K_leg)"); a.set_ylabel(lab)
fig.subplots_adjust(wspace=0.35, hspace=0.35)
print(f"γ rises {fam9.gamma[0]:.2e} → {fam9.gamma[-1]:.4f}, V {fam9.outputs['speed'][0]:.3f} → "
      f"{fam9.outputs['speed'][-1]:.3f}, impulse {fam9.outputs['impulse'][0]:.2e} → "
      f"{fam9.outputs['impulse'][-1]:.4f} over ζ ≤ {zeta9[-1]:.3f}")

# %% [markdown]
# ## Figure 10: stance damping ratio 0.06 and the specific resistance
#
# *Figure 10a: speed is adjusted via θ_CT as in figure 3, with K_leg and K_hip chosen for
# better totter stability and stance damping for a damping ratio of 0.06 (Raibert's hopper).
# The descent gradient equals the specific resistance: here SR is about 10 % for fast
# jogging.  Figure 10b: with high cadence and stance damping, passive running is stable
# across the whole speed range; the outer and inner totter arcs almost coincide.*

# %%
for name in ("fig10_low", "fig10"):
    describe(name)
th10, out10, z10, lab10, mag10 = joined("fig10_low", "fig10")
V10 = out10["speed"]
sr10 = np.sin(out10["gamma"])  # eq 7 (running.specific_resistance)
fig, ax = plt.subplots(1, 2, figsize=(11, 4.8))
plot_root_locus(th10, z10, lab10, param_name="θ_CT", ax=ax[0], mode_names=load("fig10")[0].mode_names)
ax[0].set_title("figure 10b", fontsize=10)
ax[1].plot(V10, sr10, label="SR = sin γ (eq 7)")
ax[1].plot(V10, out10["tau0"] / 10, "--", label="τ₀ / 10")
ax[1].set_xlabel("speed V"); ax[1].legend(); ax[1].set_title("figure 10a")
fig.subplots_adjust(wspace=0.35, hspace=0.35)
jog = (V10 >= 1.4) & (V10 <= 1.9)
print("agreement with the text:")
compare("SR in a fast jog (here 1.4 ≤ V ≤ 1.9; §7.4: 'fast jogging and below' is V < 1.9)",
        "≈ 0.10", f"{sr10[jog].min():.3f} … {sr10[jog].max():.3f}" if jog.any() else
        f"no cycle with 1.4 ≤ V ≤ 1.9 (V {V10.min():.2f} … {V10.max():.2f})")
compare("stable across the speed range (10b)", "yes",
        f"largest non-speed |z| ≤ 1 for V in "
        + (f"{V10[mag10 <= 1].min():.2f} … {V10[mag10 <= 1].max():.2f}" if (mag10 <= 1).any()
           else "none") + f" (traced V {V10.min():.2f} … {V10.max():.2f})")

# %% [markdown]
# ## Figure 11: hip damping and the mass offset w
#
# *Figure 11a: damping added at the hip of an otherwise symmetric run makes the foot land
# with excess forward speed; stopping it then calls for a negative impulse (a pull), and only
# slight hip damping trips the passive cycle.  Shifting each leg's mass centre backward from
# the leg axis retrieves it.  Figure 11b: the offset restores running with a dissipative hip,
# but it destabilises.*  (w < 0 is backward: `RunningParams`' w is forward positive.)

# %%
W11 = [n for n in FAMILIES if n.startswith("fig11_")]
for name in W11:
    describe(name)
fig, ax = plt.subplots(1, 3 + len(W11), figsize=(5 * (2 + len(W11)), 4.5),
                       gridspec_kw={"width_ratios": [1] * 3 + [1.1] * len(W11)})
for i, name in enumerate(W11):
    fam, e, d = load(name)
    lab = f"w = {e['params']['w']:+g}"
    ax[0].plot(fam.p, fam.outputs["impulse"], color=f"C{i}", label=lab)
    ax[1].plot(fam.p, d["specific_resistance"], color=f"C{i}", label=lab)
    ax[2].plot(fam.p, fam.max_magnitude, color=f"C{i}", label=lab)
    locus(name, ax[3 + i], "d_hip")
    ax[3 + i].set_title(f"figure 11b: {lab}", fontsize=10)
ax[0].axhline(0, color="0.6", lw=0.8)
ax[0].set_ylabel("landing impulse"); ax[1].set_ylabel("SR = sin γ")
ax[2].set_ylabel("largest non-speed |z|"); ax[2].axhline(1, color="0.6", lw=0.8)
for a in ax[:3]:
    a.set_xlabel("d_hip"); a.legend(fontsize=8)
ax[0].set_title("figure 11a")
fig.subplots_adjust(wspace=0.35, hspace=0.35)
print("agreement with the text:")
for name in W11:
    fam, e, d = load(name)
    sr = d["specific_resistance"]
    compare(f"w = {e['params']['w']:+g}: SR added by hip damping before the cycle trips",
            "< 0.01 (§7.3)", f"{sr[-1] - sr[0]:.4f} at d_hip = {fam.p[-1]:.3g} ({e['end']})")

# %% [markdown]
# ## Figure 12: stance torque T_T
#
# *Figure 12a: torque on the stance leg during stance changes only the slope, with negligible
# effects on the rest of the run; on a fixed slope it is a speed control.  Figure 12b: it has
# only a small effect on stability.*
#
# §8.1 reads figure 12 as a dissipative biped ("one specifies speed via γ_P; the higher the
# speed, the larger γ_P (figure 10)"), so the family is figure 10's biped at θ_CT = 0.45.  On
# the conservative Table 1 biped the landing impulse is zero at T_T = 0 and a positive torque
# makes it negative: that branch trips just past T_T = 0 (drawn beside it).
#
# Eq 13 (the energy balance 2 T_T θ_CT ≈ s (γ_P − γ)) gives the slope's sensitivity
# dγ/dT_T ≈ −2θ_CT/s; with a torso of c_T = 0.3 leaning to produce the torque (eq 15),
# θ_T/Δγ ≈ s / (2 m_T c_T θ_CT), "≈ 9" in the text for "parameters as in figure 12".

# %%
for name in ("fig12", "fig12_damped"):
    describe(name)
fam12, e12, _ = load("fig12_damped")
cons, _, _ = load("fig12")
fig, ax = plt.subplots(1, 4, figsize=(19, 4.5))
locus("fig12_damped", ax[0], "T_T")
ax[0].set_title("figure 12b: figure 10's biped", fontsize=10)
ax[1].plot(fam12.p, fam12.gamma, label="figure 10's biped (ζ = 0.06)")
ax[1].plot(cons.p, cons.gamma, label="Table 1 biped (conservative)")
ax[1].axhline(0, color="0.6", lw=0.8)
ax[1].set_xlabel("T_T"); ax[1].set_ylabel("slope γ"); ax[1].legend(fontsize=8)
ax[1].set_title("figure 12a")
i0 = int(np.argmin(np.abs(fam12.p)))
for k, lab in (("speed", "V"), ("tau0", "τ₀"), ("tau_c", "τ_c"), ("tau_b", "τ_b")):
    y = fam12.outputs[k]
    ax[2].plot(fam12.p, y / y[i0], label=lab)
ax[2].set_xlabel("T_T"); ax[2].set_ylabel("relative to T_T = 0"); ax[2].legend()
for f, lab in ((fam12, "figure 10's biped"), (cons, "Table 1 biped")):
    ax[3].plot(f.p, f.outputs["impulse"], label=lab)
ax[3].axhline(0, color="0.6", lw=0.8)
ax[3].set_xlabel("T_T"); ax[3].set_ylabel("landing impulse"); ax[3].legend(fontsize=8)
fig.subplots_adjust(wspace=0.35, hspace=0.35)
s0 = float(fam12.outputs["s"][i0])
slope = float(np.polyfit(fam12.p, fam12.gamma, 1)[0])
th_ct = e12["theta_ct"]
print("agreement with the text (figure 10's biped):")
compare("dγ/dT_T (eq 13: −2θ_CT/s)", f"{-2 * th_ct / s0:.3f} (eq 13)",
        f"{slope:.3f} (exact cycles, a line through the family)")
compare("θ_T/Δγ with c_T = 0.3 (eq 15)", "≈ 9",
        f"{1 / (abs(slope) * e12['params']['m_T'] * 0.3):.2f} (exact dγ/dT_T), "
        f"{s0 / (2 * e12['params']['m_T'] * 0.3 * th_ct):.2f} (eq 15 with our s = {s0:.3f})")
for k in ("speed", "tau0", "tau_c", "tau_b"):
    y = fam12.outputs[k]
    print(f"  {k:6s} changes by {100 * np.ptp(y) / abs(y[i0]):.2f} % over T_T in "
          f"[{fam12.p.min():.3g}, {fam12.p.max():.3g}]")
print(f"  largest non-speed |z| from {fam12.max_magnitude[0]:.4f} to {fam12.max_magnitude[-1]:.4f}")

# %% [markdown]
# ## Figure 13: stance thrust l_θ at several offsets w
#
# *Figure 13: thrust by ramping the spring's equilibrium length, l_zf = l₀ + l_θ θ_C (eq 16).
# A sufficiently large l_θ makes the landing impulse negative and trips the cycle; to
# compensate, the legs' mass centres are offset backward — a steeper climb needs more l_θ and
# more offset.*  Eq 21 estimates γ_P − γ ≈ l_θ; the text: "l_θ turns out to be about
# one-third again more powerful than indicated by (21)".

# %%
W13 = [n for n in FAMILIES if n.startswith("fig13_")]
for name in W13:
    describe(name)
fig, ax = plt.subplots(1, 3, figsize=(16, 4.5))
print("agreement with the text:")
for i, name in enumerate(W13):
    fam, e, _ = load(name)
    lab = f"w = {e['params']['w']:+g}"
    ax[0].plot(fam.p, fam.gamma, color=f"C{i}", label=lab)
    ax[1].plot(fam.p, fam.outputs["impulse"], color=f"C{i}", label=lab)
    ax[2].plot(fam.p, fam.max_magnitude, color=f"C{i}", label=lab)
    if len(fam.p) < 2:
        compare(f"{lab}: thrust trips the symmetric cycle at once", "(figure 13)", e["end"])
        continue
    slope13 = float(np.polyfit(fam.p[:4], fam.gamma[:4], 1)[0])
    th0 = fam.states[0, 0]  # θ_CT (pinned)
    # eq 18 with the exact cycle's τ_c, τ₀, s at l_θ = 0 (eq 21 sets that factor to 1)
    eq18 = 2 * th0 / fam.outputs["tau_c"][0] * fam.outputs["tau0"][0] / fam.outputs["s"][0]
    compare(f"{lab}: −dγ/dl_θ at l_θ = 0 (eq 21: 1; text: 'one-third again')", "≈ 1.33",
            f"{-slope13:.3f} (exact); eq 18 with the exact τ_c, τ₀, s: {eq18:.3f}")
    compare(f"{lab}: the steepest climb traced", "(not printed)",
            f"γ = {np.nanmin(fam.gamma):.4f} at l_θ = {fam.p[np.nanargmin(fam.gamma)]:.3g}; "
            f"{e['end']}")
ax[0].set_ylabel("slope γ (negative: uphill)"); ax[1].set_ylabel("landing impulse")
ax[1].axhline(0, color="0.6", lw=0.8)
ax[2].set_ylabel("largest non-speed |z|"); ax[2].axhline(1, color="0.6", lw=0.8)
for a in ax:
    a.set_xlabel("l_θ"); a.legend(fontsize=8)
ax[0].set_title("figure 13")
fig.subplots_adjust(wspace=0.35, hspace=0.35)

# %% [markdown]
# ## Figure 14: two cycles on two slopes
#
# *Figure 14: two running cycles for an example biped; the slopes differ by 17 %, but the
# cycles and their stability are nearly identical thanks to appropriate control of stance
# thrust and leg mass offset.  Angles are from the surface normal: measured from the
# vertical, the zero shifts by 0.17 rad between the two.*  The figure's biped is not in the
# text.  Ours, stored by `python studies/two_slopes.py`: the Table 1 biped with the offset
# w = −0.10 (figure 13's stored family) on γ = +0.005 and −0.165.  First with θ_CT pinned at
# 0.45 and l_θ solved for each slope (interpolated along figure 13's family, then a secant
# iteration of batched `find_cycle`): the speed follows l_θ whatever w, so the climbing cycle
# is much slower.  Then l_θ *and* θ_CT (the speed control of §6) solved per slope for one
# speed, V = 0.9 (a two-unknown Newton iteration): this pair is the figure.

# %%
from jaxgait import running  # noqa: E402
from jaxgait.plotting import plot_cycle  # noqa: E402

two = json.loads((RESULTS / "two_slopes.json").read_text())
tr_arrays = dict(np.load(RESULTS / "two_slopes.npz"))
rows = [("slope γ (− uphill)", "gamma", "{:+.4f}"), ("thrust l_θ", "l_theta", "{:.4f}"),
        ("take-off θ_CT (from the normal)", "theta_ct", "{:.4f}"),
        ("speed V", "speed", "{:.4f}"), ("stride τ₀", "tau0", "{:.4f}"),
        ("stance τ_c", "tau_c", "{:.4f}"), ("flight τ_b", "tau_b", "{:.4f}"),
        ("landing impulse", "impulse", "{:.2e}"),
        ("largest non-speed |z|", "max_magnitude", "{:.4f}")]
print(f"w = {two['w']:+g}; columns: θ_CT pinned (two), matched at V = {two['speed']:g} (two)")
ds = two["pinned"]["designs"] + two["designs"]
for label, key, f in rows:
    print(f"  {label:32s}" + "".join(f"{f.format(d[key]):>10s}" for d in ds))
print(f"  {'θ_CT + γ (from the vertical)':32s}"
      + "".join(f"{d['theta_ct'] + d['gamma']:>10.4f}" for d in ds))
d1, d2 = two["designs"]
print("agreement with the text (the matched pair):")
compare("difference in gradient", "17 %", f"{abs(d1['gamma'] - d2['gamma']):.3f} rad")
compare("stride, stance, flight times", "nearly identical",
        f"τ₀ {d1['tau0']:.3f}/{d2['tau0']:.3f}, τ_c {d1['tau_c']:.3f}/{d2['tau_c']:.3f}, "
        f"τ_b {d1['tau_b']:.3f}/{d2['tau_b']:.3f}")
compare("take-off angle from the vertical", "almost identical",
        f"{d1['theta_ct'] + d1['gamma']:.3f} and {d2['theta_ct'] + d2['gamma']:.3f} rad")
compare("stability", "nearly identical (stable: fig 15a)",
        f"max |z| {d1['max_magnitude']:.3f} and {d2['max_magnitude']:.3f}: alike, both unstable")
for k, d in enumerate(two["designs"]):
    traj = running.CycleTrajectory(
        **{key[3:]: v for key, v in tr_arrays.items() if key.startswith(f"d{k}_")},
        tau_b=d["traj_tau_b"], tau0=d["traj_tau0"],
        params=running.RunningParams.create(**d["params"]))
    fig = plot_cycle(traj)
    fig.suptitle(f"figure 14: γ = {d['gamma']:+.3f}, l_θ = {d['l_theta']:.3f}, "
                 f"θ_CT = {d['theta_ct']:.3f}, w = {two['w']:+g}", fontsize=10)

# %% [markdown]
# ## Figure 20: foot radius R
#
# *Figure 20a: the foot radius is increased while all other parameters, θ_CT included, are
# held.  The centrifugal effect falls; an approximate 1-D model of the stance rebound (the
# "stance approximation", eq 38) predicts a longer stance, verified by the exact cycles.
# Flight time and speed fall, and at some point the flight phase is too short and the cycle
# vanishes.  Figure 20b: the totter mode destabilises (the circular section is the outer
# totter arc).*  The approximation is eq 38 evaluated with the exact cycle's l̇_CT and Ω_C
# (`running.stance_time_approximation`, §12.1).

# %%
describe("fig20")
fam20, e20, d20 = load("fig20")
fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
locus("fig20", ax[0], "R")
ax[0].set_title("figure 20b", fontsize=10)
ax[1].plot(fam20.p, fam20.outputs["tau_c"], label="τ_c exact")
ax[1].plot(fam20.p, d20["stance_time_approximation"], "--", label="τ_c, stance approximation (38)")
ax[1].plot(fam20.p, fam20.outputs["tau_b"], label="τ_b (flight)")
ax[1].plot(fam20.p, fam20.outputs["speed"], label="speed V")
ax[1].set_xlabel("foot radius R"); ax[1].legend(fontsize=8); ax[1].set_title("figure 20a")
fig.subplots_adjust(wspace=0.35, hspace=0.35)
err = d20["stance_time_approximation"] / fam20.outputs["tau_c"] - 1
print(f"stance approximation / exact τ_c − 1: {np.nanmin(err):+.3f} … {np.nanmax(err):+.3f}; "
      f"exact τ_c rises by {fam20.outputs['tau_c'][-1] - fam20.outputs['tau_c'][0]:+.4f}, "
      f"the approximation by {d20['stance_time_approximation'][-1] - d20['stance_time_approximation'][0]:+.4f}")
print("totter |z| from", f"{totter_max(fam20)[0]:.4f} (R = 0) to {totter_max(fam20)[-1]:.4f} "
      f"(R = {fam20.p[-1]:.3g})")

# %% [markdown]
# ## Figures 21 to 23: leg inertia, mass centre and leg mass at constant scissor frequency
#
# *Figure 21: the legs' inertia varies between the point-mass and dumbbell limits with K_hip
# adjusted so that the scissor frequency stays constant: no significant effect on the cycle
# (21a) nor on stability (21b).  Figure 22: the legs' mass centre moves from foot to hip at
# constant scissor frequency: minor changes, mediated by the centrifugal effect (22a, 22b).
# Figure 23: mass is moved from the legs to the torso, K_hip adjusted for a constant scissor
# frequency; the cycle is insensitive (23a); heavier legs destabilise, countered by a higher
# cadence (23b).*
#
# Each family follows the constrained path `trace_family(…, constant_scissor=True)` (K_hip from
# eq 64 at each point); its K_hip at the start is set so that ω_sc is the Table 1 biped's all
# along (for `fig23_fast`, that of K_hip = 0.4).  The dumbbell limit of r_gyr is √(c(1 − c)).

# %%
SCISSOR = [("fig21", "r_gyr"), ("fig22", "c"), ("fig23", "m_T")]
for name, _ in SCISSOR + [("fig23_fast", "m_T")]:
    describe(name)
fig, ax = plt.subplots(2, 3, figsize=(16, 9.5))
for j, (name, label) in enumerate(SCISSOR):
    fam, e, d = load(name)
    for k, lab in (("speed", "V"), ("tau0", "τ₀"), ("tau_c", "τ_c"), ("tau_b", "τ_b")):
        ax[0, j].plot(fam.p, fam.outputs[k], label=lab)
    ax[0, j].plot(fam.p, fam.outputs["K_hip"], ":", label="K_hip (adjusted)")
    ax[0, j].set_xlabel(label); ax[0, j].legend(fontsize=8)
    ax[0, j].set_title(f"figure {name[3:]}a", fontsize=10)
    locus(name, ax[1, j], label)
    ax[1, j].set_title(f"figure {name[3:]}b", fontsize=10)
    spread = np.ptp(d["omega_sc"]) / d["omega_sc"].mean()
    swing = np.where(fam.labels == 1, np.abs(fam.eigenvalues), 0).max(axis=1)
    if swing.max() > 1:
        print(f"{name}: the swing mode leaves the unit circle (|z| up to {swing.max():.3f}) "
              f"from {label} = {fam.p[np.argmax(swing > 1)]:.3g}")
    print(f"{name}: ω_sc held to {spread:.1e} (relative spread); V {fam.outputs['speed'].min():.3f}"
          f" … {fam.outputs['speed'].max():.3f}, τ₀ {fam.outputs['tau0'].min():.3f} … "
          f"{fam.outputs['tau0'].max():.3f}, largest non-speed |z| "
          f"{fam.max_magnitude.min():.3f} … {fam.max_magnitude.max():.3f}")
fig.subplots_adjust(wspace=0.35, hspace=0.35)

# %% [markdown]
# Figure 23b: the totter mode against m_T at the two scissor frequencies.

# %%
fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
for i, name in enumerate(("fig23", "fig23_fast")):
    fam, e, d = load(name)
    ax[0].plot(fam.p, totter_max(fam), color=f"C{i}", label=f"ω_sc = {d['omega_sc'][0]:.2f}")
ax[0].axhline(1, color="0.6", lw=0.8)
ax[0].set_xlabel("m_T (torso mass; legs 1 − m_T)"); ax[0].set_ylabel("totter |z|")
ax[0].legend(); ax[0].set_title("figure 23b: heavier legs destabilise, cadence counters")
locus("fig23_fast", ax[1], "m_T")
fig.subplots_adjust(wspace=0.35, hspace=0.35)
for name in ("fig23", "fig23_fast"):
    fam, e, d = load(name)
    t = totter_max(fam)
    print(f"{name}: ω_sc = {d['omega_sc'][0]:.3f}; totter |z| = {t[0]:.3f} at m_T = {fam.p[0]:.2f}"
          f" (heavy legs), {t[-1]:.3f} at m_T = {fam.p[-1]:.2f}")
