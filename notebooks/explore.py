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
# # Live exploration: sliders that re-solve the cycle
#
# Move a parameter of a registered model and watch the steady cycle and its stride-to-stride
# eigenvalues follow.  This notebook is a thin layer over `jaxgait.models.Explorer`:
#
# - `Explorer()` takes a model of the registry (`jaxgait.models.get_model`; default the
#   running biped of McGeer 1989) and solves its cycle once from the model's default guess;
# - `explorer.update(K_hip=0.25)` re-solves the cycle by Newton **warm from the last
#   converged cycle**, with one compiled program (`jaxgait.gait.solve_cycle`; the parameters
#   and the guess are arguments of that program, never static, so no slider move
#   recompiles), and returns an `ExploreResult`: the cycle, the eigenvalues of ∇S (eq 6),
#   the status in words;
# - a warm solve that ends without a cycle, or on a flagged one (valid numbers of a cycle
#   that is not physical: a large move can land the runner on a branch with a landing
#   impulse whose swing foot is below the ground at take-off), is tried again from the
#   model's default guess (`ExploreResult.start` says which start gave the cycle);
# - a failed update reports its status in words and keeps the last good cycle as the next
#   warm start (its eigenvalues are drawn hollow, never as this update's numbers);
# - `ExplorerView` draws the eigenvalues on the unit circle (the point of a root locus, with
#   the trail of the earlier updates) and the biped's stick figures at take-off, landing and
#   the next take-off; `explorer_widgets` makes one slider per parameter, over a range taken
#   from the model's spec (`ModelSpec.parameters`' allowed ranges; a window around the
#   default where a range is unbounded), and θ_CT.
#
# **Update time.** After the first compile, a warm update for a small move (parameters
# built and checked, the Newton solve — 4 stride evaluations and the finishing one — and the
# copy to the host) costs **~70 ms of CPU time** on this project's 2-core CPU machine; its
# wall time there was a median of **57–80 ms** over 20 updates while other jobs loaded the
# machine to a load average of ≈ 7, and up to ~170 ms when this process got less than half
# a core — the wall time is the CPU time on an idle core, stretched by the machine's load.
# Of it the solve is ~45 ms, the host's share ~9 ms.  A larger move takes more Newton
# trials (K_hip 0.2 → 0.3 at once: 7), and one that the warm solve fails (or ends on a
# flagged branch) pays a second solve from the default guess.  Redrawing the figure (Agg,
# 100 dpi) costs another ~0.3–0.6 s, which the slider pays once per release
# (`continuous_update=False`).  The last cell measures all of it again where the notebook
# runs.
#
# The first solve compiles the warm solve (tens of seconds; a few seconds in a later process,
# from the lowered-program store of `jaxgait.enable_compile_cache`).  In a live session the
# sliders below drive it; run headless (the test suite) the cells make a few updates from
# code and print them.

# %%
import os
import time

import numpy as np
from IPython.display import display

import jaxgait
jaxgait.enable_compile_cache()  # reuse compilations across processes
jaxgait.enable_fast_compile()  # XLA CPU fusion emitters off: a third less compile time
from jaxgait.models import Explorer, ExplorerView, explorer_widgets

t0 = time.perf_counter()
explorer = Explorer()  # the running biped, Table 1 parameters, θ_CT = 0.45
print(f"first solve (compile included): {time.perf_counter() - t0:.1f} s")
print(explorer.history[-1].summary())

# %% [markdown]
# ## The sliders
#
# One per parameter with a finite default (γ is solved for; μ = ∞ chooses the zero-slip
# model and has no slider), then θ_CT.  Their ranges:

# %%
for p in explorer.parameters:
    lo, hi = explorer.slider_range(p.name)
    print(f"{p.symbol:>8s}  {lo:8.4g} … {hi:<8.4g} allowed {p.allowed:14s} {p.meaning}")

# %%
view = ExplorerView(explorer)
ui = explorer_widgets(explorer, view)
display(ui.box)
with ui.output:
    display(view.figure)

# %% [markdown]
# ## A few updates from code
#
# Setting a slider's value runs the same callback as a hand on it.  A stiffer hip spring
# moves the swing pair; a larger take-off angle θ_CT moves the totter mode; a leg spring as
# soft as K_leg = 0.5 has no running cycle — the status says so and the last good cycle
# stays.

# %%
ui.sliders["K_hip"].value = 0.3
print("K_hip = 0.3:  ", ui.explorer.history[-1].summary())
ui.sliders["theta_ct"].value = 0.5
print("θ_CT = 0.5:   ", ui.explorer.history[-1].summary())
failed = ui.on_change("K_leg", 0.5)  # outside the slider's range, as code may ask
print("K_leg = 0.5:  ", failed.summary())
print("              ", failed.message)
ui.sliders["K_leg"].value = 20.0
print("K_leg = 20:   ", ui.explorer.history[-1].summary())
r = explorer.history[-1]
for z, label in zip(r.eigenvalues, r.labels):
    print(f"   {label:7s} z = {z.real:+.5f} {z.imag:+.5f} i   |z| = {abs(z):.5f}")
display(view.figure)

# %% [markdown]
# ## The update time, measured here
#
# Twenty warm updates moving K_leg by 0.1 % of its slider's range back and forth, after the
# first compile; no update traces the solve again (`explorer.traces` counts the traces: 1,
# or 0 when the program came from the store).

# %%
traces = explorer.traces
cpu0 = time.process_time()
times = explorer.timings(20, name="K_leg")
cpu = (time.process_time() - cpu0) / len(times)
print(f"warm update: median {1e3 * np.median(times):.0f} ms, min {1e3 * times.min():.0f} ms, "
      f"max {1e3 * times.max():.0f} ms over {len(times)} updates "
      f"({explorer.history[-1].iterations} Newton trials each); CPU time {1e3 * cpu:.0f} ms "
      f"per update; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
print(f"traces of the warm solve: {explorer.traces} (before the 20 updates: {traces})")
t0 = time.perf_counter()
for _ in range(3):
    view.show(explorer.history[-1])
print(f"redraw of the figure: {1e3 * (time.perf_counter() - t0) / 3:.0f} ms")
