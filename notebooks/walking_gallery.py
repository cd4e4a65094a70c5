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
# # The walking paper's remaining figures (McGeer 1988: figures 5–6, 16, 18–22)
#
# The synthetic wheel (§3), toe-off pulsing over slopes *and* stride lengths (§16), the torso
# that leans for descents and stays vertical for climbs (§18, eqs 45–47), and the swaying
# torso (§§19–24).  `notebooks/walking.ipynb` draws the sweeps of figures 8–17 at α0 = 0.3;
# this one draws what it does not.
#
# Each program of the walker (the linearised cycle with and without an impulse, with a held
# or a swaying torso, the vertical-torso Newton, the exact step) compiles for tens of seconds,
# so the numbers are made by `python studies/walking_figures.py` (minutes of compiling on
# 2 cores, about 3 with a warm compile cache; it checks itself) and this notebook plots the
# stored results.  Set
# `RECOMPUTE = True` to run that study again from here first.
#
# The figures' own parameter lists are lost with the scanned figures; the parameters used here
# are stated with each figure (the default walker `walking.WalkerParams()`: R = 0.4,
# r_gyr = 0.3, c = 0.5, m_H = 0.7, and a torso biped with m_H = 0.2, m_T = 0.5, c_T = 0.3).

# %%
import json
import pathlib
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np

import jaxgait.walking as W
from jaxgait.models import walker_stick_figure

RECOMPUTE = False
RESULTS = pathlib.Path("..") / "studies" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("studies") / "results"

if RECOMPUTE:
    subprocess.run([sys.executable, str(RESULTS.parent / "walking_figures.py")], check=True)
study = json.loads((RESULTS / "walking_figures.json").read_text())
data = dict(np.load(RESULTS / "walking_figures.npz"))
print("checks of the stored study:", {k: "ok" if v else "FAILED"
                                      for k, v in study["checks"].items()})
assert all(study["checks"].values()), study["checks"]
OK = 0  # WalkingStatus.OK


def ok(prefix):
    return data[f"{prefix}_status"] == OK


# %% [markdown]
# ## The synthetic wheel: frames of one step (figure 5)
#
# *A "synthetic wheel": in its natural limit cycle it rolls like an ordinary wheel; on each
# step the free leg swings forward to synthesise a continuous rim.*
#
# The wheel's limit is R = 1 and all the mass at the hip; the parameter ranges need R < 1 and
# m_H < 1, so this is R = 0.999, m_H = 0.99 (r_gyr = 0.3, c = 0.5).  One step of the *exact*
# walker (`walking.exact_step_trajectory`) from the start of its linearised cycle at
# α0 = 0.3, drawn at six instants A–F (stance leg dark, swing leg light; the swing foot, which
# the model lets pass through the ground, is drawn shortened).

# %%
wheel = study["wheel"]
omega_F = wheel["omega_F"]
wheel_params = W.WalkerParams(**wheel["params"])
t_w, x_w = data["wheel_t"], data["wheel_x"]
sf = walker_stick_figure(wheel_params, t_w, x_w)
frames = np.searchsorted(t_w, np.linspace(0, t_w[-1], 6))
frames[-1] = len(t_w) - 1
fig, ax = plt.subplots(figsize=(11, 2.8))
SPACING = 1.3  # the frames side by side (the hip itself moves 2 α0 R = 0.6 over the step)
for j, (letter, k) in enumerate(zip("ABCDEF", frames)):
    shift = np.array([SPACING * j - sf.hip[k, 0], 0.0])
    for seg, cls in zip(sf.segments[k], sf.colours):
        a, b = seg + shift
        ax.plot([a[0], b[0]], [a[1], b[1]], color="k" if cls == sf.LEG_A else "tab:orange",
                lw=1.5)
    ax.text(SPACING * j, sf.hip[k, 1] + 0.1, f"{letter}  (ω_F t = {omega_F * t_w[k]:.2f})",
            ha="center", fontsize=8)
ax.axhline(0, color="0.5", lw=0.8)
ax.set_aspect("equal"); ax.set_ylim(-0.1, 1.3); ax.set_xticks([])
ax.set_xlabel("frames A–F, each drawn about its hip (stance leg black, swing leg orange)")
plt.show()

# %% [markdown]
# ## The synthetic wheel: leg angles against time (figure 6)
#
# *One step of a synthetic wheel.  If support is transferred when the angles are equal and
# opposite, the cycle continues without loss of energy.  The period (non-dimensionalised by the
# pendulum frequency of the swing leg) is independent of the step length.*
#
# Markers: the exact step; lines: eqs 1–2 (the stance leg turning at constant Ω_C = 2α0/τ0,
# the swing leg a free pendulum at ω_F).  Time is ω_F t, so the step ends at ω_F τ0.

# %%
omega_F = wheel["omega_F"]
x_end = wheel["eq3_root"]
s = np.linspace(0, x_end, 200)
a0 = wheel["alpha0"]
Om = 2 * a0 / (x_end / omega_F)
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(omega_F * t_w, x_w[:, 0], "k.", ms=3, label="θ_C, exact")
ax.plot(omega_F * t_w, x_w[:, 1] - np.pi, ".", color="tab:orange", ms=3,
        label="θ_F − π, exact")
ax.plot(s, -a0 + Om * s / omega_F, "k-", lw=0.8, label="eq 1")
ax.plot(s, a0 * np.cos(s) + Om / omega_F * np.sin(s), "-", color="tab:orange", lw=0.8,
        label="eq 2")
for letter, k in zip("ABCDEF", frames):
    ax.annotate(letter, (omega_F * t_w[k], x_w[k, 0]), textcoords="offset points",
                xytext=(0, 6), ha="center")
ax.set_xlabel("ω_F t"); ax.set_ylabel("angle from the surface normal (rad)"); ax.legend()
plt.show()
print(f"ω_F τ0: paper (eq 3) 4.058 | eq 3 solved {wheel['eq3_root']:.4f} | this wheel's "
      f"linearised cycle {wheel['omega_F_tau0_linear']:.4f} | its exact step "
      f"{wheel['omega_F_tau0_exact']:.4f}")
dw = study["default_walker"]
print(f"the paper's machine: ω_F = 1.39, ω_F τ0 = 3.89 at α0 = 0.3; the default walker "
      f"(not the machine, whose parameters are not in the text): ω_F = {dw['omega_F']:.3f}, "
      f"ω_F τ0 = {dw['omega_F_tau0']:.3f}")

# %% [markdown]
# ## Toe-off pulsing over slopes and stride lengths (figure 16)
#
# *Toe-off pulsing allows a great deal of flexibility: instability arises only in relatively
# steep climbs with a short stride (a static more than a dynamic problem).  The table gives the
# impulse angles which make the step period independent of slope, and the periods: the impulse
# nearly parallel to the trailing leg, with a slight forward incline.*
#
# The default walker, the impulse of eq 42 (`walking.slope_independent_impulse`) for each
# α0 and uphill slope (γ < 0), stability at constant energy and angle (appendix F).  The
# printed table's values are not in the text we have; the spread columns show that ε and τ0
# do not change with γ (eq 42's point).

# %%
f16 = study["figure16"]
fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
for i, a in enumerate(f16["alpha0"]):
    m = data["f16_status"][i] == OK
    g = data["f16_slope"][i][m]
    axes[0].plot(g, data["f16_energy"][i][m], ".-", label=f"α0 = {a}")
    axes[1].plot(g, data["f16_max_abs_z"][i][m], ".-")
    axes[2].plot(g, data["f16_tau0"][i][m], ".-")
axes[1].axhline(1, color="k", lw=0.5)
for ax, name in zip(axes, ("toe-off energy E", "max |z|", "τ0")):
    ax.set_xlabel("γ (uphill < 0)"); ax.set_ylabel(name)
axes[0].legend(fontsize=8)
plt.show()
print(f"{'α0':>6} {'ε (mrad)':>10} {'spread over γ':>14} {'τ0':>8} {'spread':>9}")
for a, e, de, t, dt in zip(f16["alpha0"], f16["epsilon"], f16["epsilon_spread"], f16["tau0"],
                           f16["tau0_spread"]):
    print(f"{a:6.2f} {1e3 * e:10.2f} {1e3 * de:14.2e} {t:8.4f} {dt:9.1e}")
print(f"{f16['converged']} of {f16['of']} (α0, γ) cycles exist")

# %% [markdown]
# ## The torso for descents and climbs (figures 18–19)
#
# *Figure 18: a steep descent is held by leaning a massive torso backward (as much as 0.4 rad
# on a 10 % grade); on a shallow slope the torso is exactly vertical (θ_T = −γ); for climbing it
# stays vertical and a toe-off pulse adds the energy E, its angle chosen so that τ0 does not
# depend on slope.*
# *Figure 19: stability and step period over up- and downhill grades with that schedule; two
# other uphill options: the torso leaning back from the vertical (more stable, more energy) or
# forward.*
#
# The torso biped (m_H = 0.2, m_T = 0.5, c_T = 0.3, r_gyr_T = 0.3, legs as the default
# walker), α0 = 0.3.  Downhill: no impulse, θ_T swept from the vertical cycle
# (`walking.vertical_torso_cycle`) backward, γ solved.  Uphill: θ_T = −γ (+ a lean of ±0.1 rad
# for the two options) and the impulse of eq 47 in its exact form
# (`walking.impulse_for_cycle` at the vertical cycle's τ0), the cycle then solved with that
# impulse (its τ0 and γ checked by the study).

# %%
f18 = study["figure18_19"]
gd, thd, md = data["f18_down_gamma"], data["f18_down_theta_T"], ok("f18_down")
gu = data["f19_slope"]
fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
axes[0].plot(gd[md], thd[md], "k.-", label="θ_T (downhill, no impulse)")
mu_ = data["f19_up_designed"]  # the re-solved cycle is the designed one (τ0 held)
axes[0].plot(gu[mu_], data["f19_up_energy"][mu_], "b.-", label="E (uphill, torso vertical)")
axes[0].plot(gu[mu_], -gu[mu_], "b:", lw=0.8, label="θ_T = −γ")
axes[0].set_xlabel("γ (downhill > 0)"); axes[0].set_title("figure 18"); axes[0].legend(fontsize=8)
styles = {"up": ("b", "vertical torso"), "back": ("g", f"leaning back {f18['lean']}"),
          "forward": ("r", f"leaning forward {f18['lean']}")}
axes[1].plot(gd[md], data["f18_down_max_abs_z"][md], "k.-", label="downhill: θ_T")
axes[2].plot(gd[md], data["f18_down_tau0"][md], "k.-")
for name, (col, label) in styles.items():
    m = data[f"f19_{name}_designed"]
    axes[1].plot(gu[m], data[f"f19_{name}_max_abs_z"][m], ".-", color=col, label=f"uphill: {label}")
    axes[2].plot(gu[m], data[f"f19_{name}_tau0"][m], ".-", color=col)
axes[1].axhline(1, color="k", lw=0.5)
axes[1].set_ylabel("max |z|"); axes[2].set_ylabel("τ0")
for ax in axes[1:]:
    ax.set_xlabel("γ"); ax.set_title("figure 19")
axes[1].legend(fontsize=7)
plt.show()
print(f"vertical torso cycle: γ_V = {f18['gamma_vertical']:.4f}, τ0 = {f18['tau0_vertical']:.4f}")
ours = (f"θ_T = {f18['theta_T_at_10pc']:.3f} rad" if f18["theta_T_at_10pc"] is not None
        else "not reached by θ_T ≥ −0.8")
print(f"recline on a 10 % descent: paper ≈ 0.4 rad (its parameters) | ours {ours}; "
      f"θ_T = −0.4 holds γ = {f18['gamma_at_0.4']:.3f} here")
sd = f18["stable_downhill"]
print("stable by torso inclination alone: paper from 0 to slightly more than 10 % downhill | "
      f"ours γ from {sd[0]:.3f} to {sd[1]:.3f} (the swept θ_T range)" if sd else
      "no stable downhill cycle in the swept range")
for name in ("up", "back", "forward"):
    m = data[f"f19_{name}_designed"]
    P = data[f"f19_{name}_impulse"]
    print(f"uphill, {styles[name][1]}: the designed cycle (τ0 held) on {m.sum()} of {m.size} "
          f"slopes (elsewhere the re-solve finds another root, or none); the trailing leg "
          f"pulls (normal P < 0) on {(m & (P[:, 0] < 0)).sum()} of them")

# %% [markdown]
# ## The swaying torso: the cycle (figure 20)
#
# *The walking cycle with a swaying torso: stabilisation is soft, so the jerk at support
# transfer is followed by a pronounced forward sway and a recovery that takes the whole step;
# with θ_T > 0 throughout, the mean stance torque is positive and shortens the step (§24).
# With ω_F = 1.30 it has ω_F τ0 = 3.86, 5 % from the synthetic wheel's 4.058 (§26).*
#
# The torso biped with the PD law of eq 49 (closed-loop ω_T = 1.5, ζ_T = 1: gains from
# `walking.torso_gains`), the set point θ_T* = 0 and the offset w = −0.03 (at w = 0 so soft a
# torso has no cycle: figure 21), `linear_steady_cycle(…, torso="swaying")`,
# sampled over the step from the linear stance solution (eq 116).  The figure's parameter list
# is lost: 3.86 is the paper's number for *its* biped.

# %%
f20 = study["figure20"]
t20, th20 = data["f20_t"], data["f20_theta"]
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(t20, th20[:, 0], "k-", label="θ_C")
ax.plot(t20, th20[:, 1], "-", color="tab:orange", label="θ_F − π")
ax.plot(t20, th20[:, 2], "-", color="tab:green", label="θ_T")
ax.axhline(0, color="0.6", lw=0.6)
ax.set_xlabel("t (√(l/g))"); ax.set_ylabel("rad"); ax.legend()
plt.show()
# the sampled stance ends at heel strike, the legs at ±α0 (the cycle's next start)
assert np.allclose(th20[-1, :2], [0.3, -0.3], atol=1e-8), th20[-1]
k_T, tau_T = f20["gains"]
print(f"ω_T = {f20['omega_T']}, w = {f20['w']}, ζ_T = {f20['zeta_T']}: k_T = {k_T:.4f}, τ_T = {tau_T:.4f}; "
      f"γ = {f20['gamma']:.4f}, θ_T0 = {f20['theta_T0']:.4f}, max |z| = {f20['max_abs_z']:.3f}")
print(f"ω_F τ0: paper 3.86 (ω_F = 1.30) | ours {f20['omega_F_tau0']:.3f} (ω_F = "
      f"{f20['omega_F']:.3f}); τ0 = {f20['tau0']:.4f} against {f20['stabilised_tau0']:.4f} with "
      f"the torso held at θ_T0")

# %% [markdown]
# ## The swaying torso: softer stabilisation (figure 21)
#
# *As torso stabilisation softens the step period decreases and ultimately the cycle
# disappears; a negative w recovers it, at the cost of a slightly higher specific resistance
# (§24).*
#
# A family in the torso's closed-loop frequency ω_T (ζ_T = 1; the PD gains k_T, τ_T of eq 49
# from eq 50, `walking.torso_gains`), sampled at w = 0 and w = −0.03; a curve ends where no
# cycle is found.

# %%
om = data["f21_omega_T"]
fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
for key, info in study["figure21"].items():
    m = ok(key)
    for ax, f in zip(axes, ("tau0", "gamma", "max_abs_z")):
        ax.plot(om[m], data[f"{key}_{f}"][m], ".-", label=f"w = {info['w']}")
for ax, name in zip(axes, ("τ0", "γ (= specific resistance)", "max |z|")):
    ax.set_xscale("log"); ax.set_xlabel("ω_T (softer ←)"); ax.set_ylabel(name)
axes[2].axhline(1, color="k", lw=0.5); axes[0].legend()
plt.show()
for key, info in study["figure21"].items():
    print(f"w = {info['w']}: the softest ω_T with a cycle {info['softest_omega_T']}")

# %% [markdown]
# ## The swaying torso over slopes (figure 22)
#
# *With w chosen appropriately, stability and step period with a swaying torso are
# qualitatively as with perfect stabilisation (figure 19); the torso controller here is slow.*
# *§18 (figure 19; for figure 22 "the same explanations apply", §24): for uphill walking
# θ_T + γ can be fixed and P selected … it fails if the slope calls for the trailing foot to
# pull rather than push; hence the gap between the "uphill" and "downhill" solutions.  An
# alternative is to shift the range of θ_T for "downhill" walking by adjusting w.*
#
# The swaying torso of figure 20's biped with the slow controller (ω_T = 3, ζ_T = 1), at
# w = 0 and −0.03.  Downhill (solid): no impulse, the set point θ_T* swept from 0 backward,
# `linear_steady_cycle(…, torso="swaying")` solving eq 67 for (τ0, γ, θ_T0); w shifts the
# range of slopes.  Uphill (dashed), as figure 19's vertical torso: from the cycle whose set
# point is vertical (θ_T* = −γ_V, found by secant on the downhill family) the set point is
# held vertical, θ_T* = −γ, τ0 held at that cycle's, and the toe-off impulse and start torso
# angle solved from eq 67 (`walking.swaying_impulse_for_cycle`, the swaying counterpart of
# the held torso's `impulse_for_cycle`); its stability by the nonlinear S-to-S map with
# constant energy and angle (S_e of eq 68), which must return the designed cycle.  Stored
# apart (`walking_figures_f22_uphill.*`, `python studies/walking_figures.py --only
# figure22_uphill`).

# %%
up22 = json.loads((RESULTS / "walking_figures_f22_uphill.json").read_text())
updata = dict(np.load(RESULTS / "walking_figures_f22_uphill.npz"))
print("checks of the stored uphill branch:", {k: "ok" if v else "FAILED"
                                             for k, v in up22["checks"].items()})
assert all(up22["checks"].values()), up22["checks"]
fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
th22 = data["f22_theta_T"]
for w, col in ((0.0, "tab:blue"), (-0.03, "tab:orange")):
    key = f"f22_w{w:+.3f}"
    m = ok(key)
    g = data[f"{key}_gamma"][m]
    axes[0].plot(g, th22[m], ".-", color=col, label=f"θ_T*, downhill, w = {w}")
    axes[1].plot(g, data[f"{key}_max_abs_z"][m], ".-", color=col, label=f"downhill, w = {w}")
    axes[2].plot(g, data[f"{key}_tau0"][m], ".-", color=col)
    ukey = f"f22up_w{w:+.3f}"
    mu = updata[f"{ukey}_status"] == OK
    gu = updata[f"{ukey}_slope"][mu]
    axes[0].plot(gu, updata[f"{ukey}_energy"][mu], "x--", color=col, ms=4,
                 label=f"E, uphill, w = {w}")
    axes[1].plot(gu, updata[f"{ukey}_max_abs_z"][mu], "x--", color=col, ms=4,
                 label=f"uphill (θ_T* = −γ), w = {w}")
    axes[2].plot(gu, updata[f"{ukey}_tau0"][mu], "x--", color=col, ms=4)
for ax, name in zip(axes, ("θ_T* (downhill) | E (uphill)", "max |z|", "τ0")):
    ax.set_xlabel("γ (downhill > 0)"); ax.set_ylabel(name)
axes[1].axhline(1, color="k", lw=0.5); axes[0].legend(fontsize=7); axes[1].legend(fontsize=7)
plt.show()
for w in (0.0, -0.03):
    key, ukey = f"f22_w{w:+.3f}", f"f22up_w{w:+.3f}"
    info = up22[ukey]
    m = ok(key)
    gd22 = data[f"{key}_gamma"][m]
    stable = m & (data[f"{key}_max_abs_z"] < 1)
    mu = updata[f"{ukey}_status"] == OK
    gu, zu = updata[f"{ukey}_slope"], updata[f"{ukey}_max_abs_z"]
    eps = updata[f"{ukey}_epsilon"][mu][1:]  # the first is the vertical cycle, P0 = 0
    print(f"w = {w}: downhill γ from {gd22.min():.4f} to {gd22.max():.4f} "
          f"(stable to {data[f'{key}_gamma'][stable].max():.4f}); the vertical set-point cycle "
          f"γ_V = {info['gamma_vertical']:.4f}, τ0 = {info['tau0_vertical']:.4f}; uphill from "
          f"it: a cycle on {info['cycles']} of {info['of']} slopes to γ = {gu[mu].min():.3f}, "
          f"stable (max |z| < 1) to γ = {gu[mu & (zu < 1)].min():.4f}; the trailing foot "
          f"pulls on {info['pulls']}; ε = {1e3 * eps.mean():.2f} mrad, spread "
          f"{1e3 * np.ptp(eps):.2f} mrad")

# %% [markdown]
# The two branches meet at the vertical set-point cycle (there eq 67 needs no impulse: the
# study checks P0 = 0); along the uphill branch the impulse angle ε to the trailing leg stays
# within a fraction of a milliradian, the swaying counterpart of eq 47's property (τ0 and ε
# invariant with slope).  With the set point vertical and τ0 held the trailing
# foot pushes on every slope computed here, so this schedule leaves no gap between the
# "uphill" and "downhill" solutions; the paper's gap comes where the slope calls for a pull
# (leaning forward or changing τ0, figure 19's other options).  The offset w = −0.03
# lengthens the step and moves the slopes a given θ_T* walks (the stable set points on the
# sweep's grid shrink from θ_T* ≥ −0.425 to ≥ −0.125 for this ω_T = 3 torso); its use in figure
# 22's text, keeping cycles when the torso is softer, is figure 21's (cycles down to ω_T = 0.6
# against 2.6).

# %% [markdown]
# ## Stance torque and leg length at several offsets w (figures 10, 14)
#
# *Figure 10: the mass offset w shifts the range of slopes over which stance torque gives a
# stable cycle.  Figure 14: length adjustment, like torque, exchanges energy only while the
# cycle exists and is stable: over a limited range of step periods, whose slopes are shifted
# by the offset w.*
#
# The default walker at α0 = 0.3, the families in T_C and in Δl at w = −0.02, 0, 0.02
# (`notebooks/walking.ipynb` draws them at w = 0); each curve ends where the cycle vanishes.

# %%
fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), constrained_layout=True)
for row, (field, label) in enumerate((("T_C", "T_C"), ("delta_l", "Δl"))):
    x = data[f"f10_14_{field}"]
    for w in study["figure10_14"]["w"]:
        key = f"f10_14_{field}_w{w:+.3f}"
        m = ok(key)
        axes[row, 0].plot(x[m], data[f"{key}_gamma"][m], ".-", label=f"w = {w}")
        axes[row, 1].plot(data[f"{key}_gamma"][m], data[f"{key}_max_abs_z"][m], ".-")
        axes[row, 2].plot(data[f"{key}_tau0"][m], data[f"{key}_max_abs_z"][m], ".-")
    axes[row, 0].set_xlabel(label); axes[row, 0].set_ylabel("γ")
    axes[row, 1].set_xlabel("γ"); axes[row, 2].set_xlabel("τ0")
    for ax in axes[row, 1:]:
        ax.set_ylabel("max |z|"); ax.axhline(1, color="k", lw=0.5)
    axes[row, 0].legend(fontsize=8)
axes[0, 1].set_title("figure 10: stance torque"); axes[1, 2].set_title("figure 14: leg length")
plt.show()
for field in ("T_C", "delta_l"):
    for w in study["figure10_14"]["w"]:
        key = f"f10_14_{field}_w{w:+.3f}"
        stable = ok(key) & (data[f"{key}_max_abs_z"] < 1)
        g = data[f"{key}_gamma"][stable]
        print(f"{field}, w = {w:+.2f}: stable on γ in "
              + (f"[{g.min():.4f}, {g.max():.4f}]" if g.size else "none"))
