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
# # McGeer (1988): stability and control of two-dimensional biped walking
#
# A thin layer over `jaxgait.walking`: steady cycles of the linearised-stance walker and their
# step-to-step stability, swept over the energy-input and trim parameters of the paper's
# figures 8–10 and 13–19 (slope γ, step period τ0 and the largest S-to-S eigenvalue |z|), the
# linearisation error against the exact walker, and a stepping-stone walk (figure 12).
# The figures' own parameters are lost with the figures: the default walker throughout.
# Sizes are kept small so that the notebook runs in well under a minute.

# %%
import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

jax.config.update("jax_enable_x64", True)
import jaxgait.walking as W  # noqa: E402
import jaxgait
jaxgait.enable_compile_cache()  # reuse compilations across processes
jaxgait.enable_fast_compile()  # XLA CPU fusion emitters off: a third less compile time

base = W.WalkerParams()  # R = 0.4, r_gyr = 0.3, c = 0.5, m_H = 0.7
print("synthetic wheel ω_F τ0 =", float(W.synthetic_wheel()))


def as_arrays(params):
    """Every field a float64 array: one compiled program serves all parameter values."""
    return jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), params)


# one steady cycle per call, jitted once (the function `walking_cycle_report` jits): a loop of
# cheap calls compiles less than a vmapped sweep, and every sweep below reuses it
cycle = jax.jit(lambda p, a: W.linear_steady_cycle(p, a))


def sweep(field, values, params=base, alpha0=0.3):
    """Cycles varying one field (``field=None``: varying ``α0 = values``), stacked."""
    cycles = []
    for v in values:
        q, a = (params, v) if field is None else (params.replace(**{field: float(v)}), alpha0)
        cycles.append(cycle(as_arrays(q), jnp.asarray(a, float)))
    return jax.tree_util.tree_map(lambda *x: np.stack(x), *cycles)


def plot_sweep(ax_row, x, cycles, label, xlabel):
    ok = np.asarray(cycles.status) == 0
    for ax, y, name in zip(ax_row, (cycles.gamma, cycles.tau0, cycles.max_abs_z),
                           ("γ", "τ0", "max |z|")):
        ax.plot(np.asarray(x)[ok], np.asarray(y)[ok], ".-", label=label)
        ax.set_ylabel(name)
        ax.set_xlabel(xlabel)
    ax_row[2].axhline(1.0, color="k", lw=0.5)


# %% [markdown]
# ## Stance and hip torque (figures 8–9), mass offset w (figure 10)
# Each curve ends where the cycle vanishes (no root of eq 21 with π < ω_F τ0 < 3π/2).

# %%
n = 13
fig, axes = plt.subplots(3, 3, figsize=(11, 8.5), constrained_layout=True)
T = np.linspace(-0.02, 0.01, n)
torque = {}  # the stance-torque families, kept for figure 14's comparison below
for mH in (0.0, 0.7):
    torque[mH] = sweep("T_C", T, base.replace(m_H=mH))
    plot_sweep(axes[0], T, torque[mH], f"m_H={mH}", "T_C")
    plot_sweep(axes[1], T, sweep("T_H", T, base.replace(m_H=mH)), f"m_H={mH}", "T_H")
w = np.linspace(-0.02, 0.02, n)
plot_sweep(axes[2], w, sweep("w", w), "T_C = 0", "w")
axes[0, 0].legend()
plt.show()

# %% [markdown]
# ## Leg length change at a constant step length (figures 13–14)
# *Figure 13: "Another method of exchanging energy with the walking mode is leg length
# adjustment. If the swing leg is shortened during the step, then the machine will topple
# further prior to heel strike, and so convert the additional potential energy into kinetic
# energy at support transfer. Here α0 is varied with Δl so that the same stride length is used
# on all slopes."*  §12: "Figure 13 shows Δl varying with slope just as simple energy analysis
# suggests", the estimate Δl/l ≈ −2 α0 (γ_P − γ).
#
# The step length held is the distance walked per step (`walking.step_length`: the feet's
# spacing at heel strike, eq 9's geometry with the landing leg 1 + Δl, plus the stance foot's
# roll), that of the passive cycle at α0 = 0.3; `walking.alpha_for_step_length` gives α0 for
# each Δl.  The dashed curves hold α0 = 0.3 instead (the step then lengthens with Δl).
# The τ0 and |z| panels are figure 14's at w = 0 (stable only over a range of step periods).
# With the step held, lengthening the landing leg (Δl > 0, a descent) finds no cycle past
# Δl = 0 (status `MAX_ITERATIONS`: the S-to-S map from the solved state does not return to it),
# so the held family is the climbing half.

# %%
dl = np.linspace(-0.03, 0.01, n)
length = W.step_length(base, 0.3)
alpha_for = jax.jit(W.alpha_for_step_length)
alphas = np.array([float(alpha_for(as_arrays(base.replace(delta_l=float(d))), length))
                   for d in dl])
held = []
for d, a in zip(dl, alphas):
    held.append(cycle(as_arrays(base.replace(delta_l=float(d))), jnp.asarray(a, float)))
held = jax.tree_util.tree_map(lambda *x: np.stack(x), *held)
fixed_alpha = sweep("delta_l", dl)
gamma_P = float(cycle(as_arrays(base), jnp.asarray(0.3, float)).gamma)
ok = held.status == 0
fig, axes = plt.subplots(1, 4, figsize=(13, 3), constrained_layout=True)
axes[0].plot(held.gamma[ok], dl[ok], ".-", label="α0 varied (step length held)")
okf = fixed_alpha.status == 0
axes[0].plot(fixed_alpha.gamma[okf], dl[okf], "--", color="gray", label="α0 = 0.3")
g_line = np.linspace(np.nanmin(held.gamma), np.nanmax(held.gamma), 20)
axes[0].plot(g_line, W.length_change_estimate(0.3, g_line, gamma_P), "k:", lw=1,
             label="§12: −2 α0 (γ_P − γ)")
axes[0].set_xlabel("γ"); axes[0].set_ylabel("Δl"); axes[0].legend(fontsize=7)
axes[1].plot(dl, alphas, ".-"); axes[1].set_xlabel("Δl"); axes[1].set_ylabel("α0")
for ax, y, yf, name in ((axes[2], held.tau0, fixed_alpha.tau0, "τ0"),
                        (axes[3], held.max_abs_z, fixed_alpha.max_abs_z, "max |z|")):
    ax.plot(held.gamma[ok], y[ok], ".-"); ax.plot(fixed_alpha.gamma[okf], yf[okf], "--",
                                                  color="gray")
    ax.set_xlabel("γ"); ax.set_ylabel(name)
axes[3].axhline(1.0, color="k", lw=0.5)
plt.show()
# the energy estimate against the computed families: the ratio Δl / estimate, point by point
est = W.length_change_estimate(alphas, held.gamma, gamma_P)
nz = ok & (np.abs(dl) > 1e-12)
print(f"step length {float(length):.4f}; α0 from {alphas.min():.3f} to {alphas.max():.3f}")
print("Δl / (−2 α0 (γ_P − γ)), step length held:", np.round(dl[nz] / est[nz], 3))
print(f"dΔl/dγ: {np.polyfit(held.gamma[ok], dl[ok], 1)[0]:.3f} (step length held), "
      f"{np.polyfit(fixed_alpha.gamma[okf], dl[okf], 1)[0]:.3f} (α0 = 0.3); "
      f"the estimate's 2 α0 = 0.6")
# §12: "Both figures [9 and 14] show stable walking over only a limited range of step periods;
# the ranges indicated by the two figures are almost identical"
for name, fam in (("length change", held), ("stance torque T_C (figure 9)", torque[0.7])):
    st = (fam.status == 0) & (fam.max_abs_z < 1)
    print(f"{name}: stable (|z| < 1) for τ0 in [{fam.tau0[st].min():.3f}, "
          f"{fam.tau0[st].max():.3f}], γ in [{fam.gamma[st].min():.4f}, "
          f"{fam.gamma[st].max():.4f}] (of the traced points)")

# %% [markdown]
# ## Step length α0 and torso angle (figures 16, 18–19)

# %%
fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), constrained_layout=True)
a = np.linspace(0.1, 0.45, n)
plot_sweep(axes[0], a, sweep(None, a), "passive", "α0")
torso = base.replace(m_H=0.2, m_T=0.5, c_T=0.3, r_gyr_T=0.3)
th = np.linspace(-0.3, 0.05, n)
plot_sweep(axes[1], th, sweep("theta_T", th, torso), "stabilised torso", "θ_T")
plt.show()

# %% [markdown]
# ## Toe-off pulsing with the slope-independent impulse of eq 42 (figure 15)
# *Figure 15: "… By appropriate choice of magnitude and direction of the impulse, the step
# period can be made independent of slope, and so stable walking can be achieved over a broad
# range of slopes."*  The impulse acts at the trailing foot's centre of curvature.  Its angle ε
# to the trailing leg is eq 42's (`walking.impulse_for_cycle` at the passive τ0; the direction
# does not depend on γ), and its magnitude is solved per slope with that angle held
# (`walking.fixed_angle_impulse`, the program figure 17 needs too: with eq 42's ε it returns
# eq 42's impulse).  τ0 stays at its passive value on every slope; E grows as the slope
# steepens uphill; |z| with constant E and ε (the spring-driven piston of §15).

# %%
# one program for every toe-off cycle below (figures 15 and 17): α0, γ and ε are arguments
fixed = jax.jit(lambda p, a, g, e: W.fixed_angle_impulse(p, a, g, e))
eq42 = jax.jit(W.impulse_for_cycle)


def epsilon_eq42(params, alpha0):
    """ε of eq 42 for step α0: the angle of the slope-cancelling impulse to the trailing leg."""
    q, a = as_arrays(params), jnp.asarray(alpha0, float)
    P = eq42(q, a, cycle(q, a).tau0, jnp.asarray(-0.05, float))
    return float(np.arctan2(P[1], P[0]) - W.trailing_angle(params, alpha0))


def toe_off(alpha0, gammas, epsilon, params=base):
    cs = [fixed(as_arrays(params), jnp.asarray(alpha0, float), jnp.asarray(g, float),
                jnp.asarray(e, float)) for g, e in np.broadcast(gammas, epsilon)]
    return jax.tree_util.tree_map(lambda *x: np.stack(x), *cs)


gammas = np.linspace(-0.06, 0.0, 7)
eps42 = epsilon_eq42(base, 0.3)
pulse = toe_off(0.3, gammas, eps42)
tau_P = float(cycle(as_arrays(base), jnp.asarray(0.3, float)).tau0)
fig, axes = plt.subplots(1, 3, figsize=(11, 3), constrained_layout=True)
axes[0].plot(pulse.energy, gammas, ".-"); axes[0].set_xlabel("E"); axes[0].set_ylabel("γ")
axes[1].plot(pulse.energy, pulse.tau0, ".-"); axes[1].set_xlabel("E"); axes[1].set_ylabel("τ0")
axes[2].plot(pulse.energy, pulse.max_abs_z, ".-"); axes[2].set_xlabel("E")
axes[2].set_ylabel("max |z| (constant E, ε)")
plt.show()
print(f"ε (eq 42, α0 = 0.3) = {1e3 * eps42:.2f} mrad; all {int(np.sum(pulse.status == 0))} "
      f"cycles found; max |τ0 / τ0(passive) − 1| = {np.max(np.abs(pulse.tau0 / tau_P - 1)):.0e}")

# %% [markdown]
# The held-angle solve is ill-conditioned near eq 42's angle on steep climbs (that |τ0 − τ0
# passive| grows from ~1e-8 at γ = −0.03 to ~5e-7 at −0.06): there ∂τ0/∂ε grows without
# bound, because near γ ≈ −0.09 (α0 = 0.3) a second held-angle cycle meets eq 42's.  That is
# figure 17's sensitivity to ε seen from the other side.
#
# ## The actuator parallel to the leg, ε = 0 (figure 17)
# *Figure 17: "Since the data in figure 16 indicate that the toe-off impulse should be nearly
# parallel to the leg, it would seem practically reasonable to build the actuator exactly
# parallel to the leg. However, comparison of this plot with figure 16 reveals that only a few
# mrad in ε makes quite a difference to step period and stability. Thus ε must be adjusted
# with a great deal of care."*  §16: ε = 0 "shows a significant reduction in the range of
# stable α0 and γ … the margin for error in ε, even on a modest grade, is only of order
# 10 mrad."
#
# For each stride α0 and uphill slope γ the impulse magnitude is solved with the angle held at
# ε = 0 (solid).  Dashed: figure 16's cycles (eq 42's ε, τ0 independent of γ,
# `walking.slope_independent_impulse`) as stored by `studies/walking_figures.py` for
# the [walking gallery](walking_gallery.ipynb) (the same default walker).  Stability with
# constant E and ε; a missing point: no cycle (no root with π < ω_F τ0 < 3π/2).  The last
# panel sweeps ε about eq 42's at α0 = 0.3 on a 5 % climb.

# %%
import pathlib  # noqa: E402

RESULTS = pathlib.Path("..") / "studies" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("studies") / "results"
f16 = dict(np.load(RESULTS / "walking_figures.npz"))
uphill = np.linspace(-0.1, 0.0, 6)
fig, axes = plt.subplots(1, 4, figsize=(14, 3.2), constrained_layout=True)
for k, a in enumerate((0.2, 0.3, 0.4)):
    c = toe_off(a, uphill, 0.0)
    ok = c.status == 0
    i = int(np.argmin(np.abs(f16["f16_alpha0"][:, 0] - a)))
    m = f16["f16_status"][i] == 0
    g16 = f16["f16_slope"][i]
    for ax, y, y16 in ((axes[0], c.tau0, f16["f16_tau0"][i]),
                       (axes[1], c.max_abs_z, f16["f16_max_abs_z"][i]),
                       (axes[2], c.energy, f16["f16_energy"][i])):
        ax.plot(uphill[ok], y[ok], ".-", color=f"C{k}", label=f"α0 = {a}, ε = 0")
        ax.plot(g16[m], y16[m], "--", color=f"C{k}", lw=1,
                label=f"ε = {1e3 * f16['f16_epsilon'][i][m][0]:.1f} mrad (eq 42)")
    st, st16 = ok & (c.max_abs_z < 1), m & (f16["f16_max_abs_z"][i] < 1)
    rng = lambda g: f"[{g.min():.2f}, {g.max():.2f}]" if g.size else "none"
    print(f"α0 = {a}: stable on γ ∈ {rng(uphill[st])} with ε = 0 ({ok.sum()}/{len(uphill)} "
          f"cycles), {rng(g16[st16])} with eq 42's ε; τ0 {np.nanmin(c.tau0):.3f} … "
          f"{np.nanmax(c.tau0):.3f} against eq 42's {f16['f16_tau0'][i][m][0]:.3f}")
for ax, name in zip(axes[:3], ("τ0", "max |z| (constant E, ε)", "E")):
    ax.set_xlabel("γ (uphill < 0)"); ax.set_ylabel(name)
axes[1].axhline(1.0, color="k", lw=0.5)
axes[0].legend(fontsize=6)
d_eps = np.array([-40, -30, -20, -10, -5, -2, 0, 2, 4, 6]) * 1e-3
sens = toe_off(0.3, -0.05, eps42 + d_eps)
axes[3].plot(1e3 * d_eps, sens.max_abs_z, ".-", label="max |z|")
axes[3].plot(1e3 * d_eps, sens.tau0 / tau_P, ".-", label="τ0 / τ0(eq 42)")
axes[3].axvline(-1e3 * eps42, color="gray", lw=0.5)  # ε = 0
axes[3].axhline(1.0, color="k", lw=0.5)
axes[3].set_xlabel("ε − ε(eq 42) (mrad); α0 = 0.3, γ = −0.05"); axes[3].legend(fontsize=7)
plt.show()
found = sens.status == 0
print(f"α0 = 0.3, γ = −0.05, ε − ε(eq 42) in mrad:", (1e3 * d_eps).astype(int))
print("  max |z|:", np.round(sens.max_abs_z, 3))
print("  τ0 / τ0(eq 42):", np.round(sens.tau0 / tau_P, 4))
last = d_eps[found].max()
print(f"  a cycle up to ε − ε(eq 42) = {1e3 * last:.0f} mrad, none from "
      f"{1e3 * d_eps[d_eps > last].min():.0f}; |z| < 1 from −30 mrad on; τ0 "
      f"{100 * (sens.tau0[d_eps == -0.01][0] / tau_P - 1):+.1f} % at −10 mrad")

# %% [markdown]
# ## Linearised versus exact stance dynamics
# The paper linearises the stance equations about legs-vertical; the exact walker integrates the
# full Lagrangian equations with heel strike as an event.  One step of each from the same
# start-of-step state (the linearised cycle): the discrepancy grows like α0³ (relative α0²).
# (`W.exact_steady_cycle` solves the exact cycle itself; at α0 = 0.3 its τ0 is ~5 % longer.)

# %%
exact_step = jax.jit(lambda p, z, g: W.exact_step(p, z, g))
for a0 in (0.05, 0.1, 0.2, 0.3):
    lin = cycle(as_arrays(base), jnp.asarray(a0, float))
    z0 = jnp.concatenate([lin.alpha0[None], lin.omega])
    ex = exact_step(as_arrays(base), z0, lin.gamma)
    print(f"α0={a0:.2f}  τ lin {float(lin.tau0):.4f} exact {float(ex.tau):.4f}   "
          f"α_next lin {a0:.4f} exact {float(ex.state[0]):.4f}")

# %% [markdown]
# ## Stepping stones (figure 12)
# Level walking at α0 = 0.25 trimmed with w = −0.01 and T_C; each step's ΔT_C, ΔT_H from
# eqs 29–30 hold the step period at τ0 while the feet land on randomly spaced stones.

# %%
p = W.WalkerParams(w=-0.01)
T_C, tau0, _ = jax.jit(lambda p: W.level_walking_torque(p, 0.25))(as_arrays(p))
p = p.replace(T_C=float(T_C))
stones = W.random_stones(p, 0.25, num_steps=10, spread=0.03, seed=1)
# jitted: one program for the whole walk (eagerly, many small ones); control gain 1 = eq 30
walk = jax.jit(lambda p, s, g: W.stepping_stone_walk(p, 0.25, s, plant="linear", control=g))(
    as_arrays(p), stones, 1.0)
fig, axes = plt.subplots(1, 2, figsize=(11, 3), constrained_layout=True)
axes[0].plot(np.asarray(stones), np.zeros(len(stones)), "s", label="stones")
axes[0].plot(np.asarray(walk.footfalls), np.zeros(len(stones)) + 0.01, "v", label="footfalls")
axes[0].set_ylim(-0.05, 0.06); axes[0].legend(); axes[0].set_xlabel("distance")
axes[1].plot(walk.delta_T_C, ".-", label="ΔT_C"); axes[1].plot(walk.delta_T_H, ".-", label="ΔT_H")
axes[1].set_xlabel("step"); axes[1].legend()
plt.show()
print("max placement error:", float(np.max(np.abs(walk.placement_error))))
