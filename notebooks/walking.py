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
# ## Stance and hip torque (figures 8–9), mass offset w (figure 10), leg length (figures 13–14)
# Each curve ends where the cycle vanishes (no root of eq 21 with π < ω_F τ0 < 3π/2).

# %%
n = 13
fig, axes = plt.subplots(4, 3, figsize=(11, 11), constrained_layout=True)
T = np.linspace(-0.02, 0.01, n)
for mH in (0.0, 0.7):
    plot_sweep(axes[0], T, sweep("T_C", T, base.replace(m_H=mH)), f"m_H={mH}", "T_C")
    plot_sweep(axes[1], T, sweep("T_H", T, base.replace(m_H=mH)), f"m_H={mH}", "T_H")
w = np.linspace(-0.02, 0.02, n)
plot_sweep(axes[2], w, sweep("w", w), "T_C = 0", "w")
dl = np.linspace(-0.03, 0.01, n)
plot_sweep(axes[3], dl, sweep("delta_l", dl), "α0 = 0.3", "Δl")
axes[0, 0].legend()
plt.show()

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
# ## Toe-off pulsing with the slope-independent impulse of eq 42 (figures 15–17)
# τ0 stays at its passive value on every slope; E grows as the slope steepens uphill.

# %%
gammas = np.linspace(-0.06, 0.0, 7)
# one slope per call, one compiled program (cheaper to compile than its vmap)
powered = jax.jit(lambda p, g: W.slope_independent_impulse(p, 0.3, g)[0])
pulse = jax.tree_util.tree_map(lambda *x: np.stack(x),
                               *[powered(as_arrays(base), jnp.asarray(g, float)) for g in gammas])
fig, axes = plt.subplots(1, 3, figsize=(11, 3), constrained_layout=True)
axes[0].plot(pulse.energy, gammas, ".-"); axes[0].set_xlabel("E"); axes[0].set_ylabel("γ")
axes[1].plot(pulse.energy, pulse.tau0, ".-"); axes[1].set_xlabel("E"); axes[1].set_ylabel("τ0")
axes[2].plot(pulse.energy, pulse.max_abs_z, ".-"); axes[2].set_xlabel("E")
axes[2].set_ylabel("max |z| (constant E, ε)")
plt.show()
print("ε (rad) =", np.asarray(pulse.epsilon)[:3], "… independent of γ")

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
