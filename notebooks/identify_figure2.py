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
# # Identifying the figure-2 runner from its published gradient matrices
#
# McGeer (1989) prints, for the cycle of his figure 2 (not the Table 1 biped: seeds README),
# the stride Jacobian ∇S (eq 24), the control Jacobian ∇_c S (eq 25, columns l_θ and T_T),
# its eigen-analysis (Table 2) and two timings (§3: scissor period ≈ 2.57, two strides ≈ 2.52,
# so τ0 ≈ 1.26).  The figure with the parameters is lost.  `jaxgait.design.identify` fits the
# conservative design (R, r_gyr, c, w, K_leg, K_hip, m_T, θ_CT free; no damping, T_T = l_θ = 0;
# γ solved) to these numbers by Levenberg–Marquardt on the exact Jacobian through the cycle,
# each residual in units of its printed precision (half a unit in the last digit).
#
# This notebook only **loads** what `studies/identify_figure2.py` (the identification,
# second-order, ~8 min to compile) and `studies/identify_figure2_post.py` (re-solves, root
# loci, the cycle) saved in `studies/results/`; the only thing it compiles is the small
# eigen-analysis of a 5 × 5 matrix.

# %%
import json
import pathlib

import jax
import matplotlib.pyplot as plt
import numpy as np

jax.config.update("jax_enable_x64", True)
from jaxgait import design, gait, running  # noqa: E402
from jaxgait.plotting import plot_cycle, plot_root_locus  # noqa: E402
import jaxgait  # noqa: E402

jaxgait.enable_compile_cache()  # reuse compilations across processes

RESULTS = pathlib.Path("..") / "studies" / "results"
if not RESULTS.exists():
    RESULTS = pathlib.Path("studies") / "results"
MODEL = running.running_model()
STATES = ("θ_C", "θ_F", "Ω_C", "Ω_F", "l̇_C")
EQ24 = np.array([[-1.36, 0.002, 0.01, 0.013, 0.59], [-1.26, 1.39, 0.52, 0.70, 0.91],
                 [-1.73, 0.47, 0.26, 0.27, 1.46], [-6.34, -3.37, -2.92, -1.49, -0.06],
                 [0.51, -0.67, 0.70, -0.38, -0.30]])
TABLE2 = {"speed": (1.0, 0.0, [0.13, -0.08, 0.42, -0.72, 0.53], None),
          "swing": (0.22, 1.62, [0.03, 0.44, 0.07, 0.89, 0.08], [0, 1.85, -2.47, -1.44, 0.41]),
          "totter": (1.65, 2.42, [0.08, 0.23, 0.13, 0.95, 0.14], [0, -2.06, -1.07, 0.55, 1.59])}

studies = {}
for name in ("table1", "figure2", "figure2_human", "figure2_no_6.0"):
    path = RESULTS / f"identify_{name}.npz"
    if path.exists():
        studies[name] = design.IdentificationResult.load(str(path))
summary_path = RESULTS / "identify_figure2_summary.json"
summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
print("studies found:", list(studies) or "none (run studies/identify_figure2.py)")
if "table1_cycle" in summary:
    c = summary["table1_cycle"]
    print(f"compiled evaluator: first call {c['compile_s']:.0f} s, then "
          f"{c['evaluation_s']:.1f} s per batched evaluation")
if "gradient_check" in summary:
    print("exact Jacobian vs central differences of re-solved cycles (max relative "
          "difference per quantity):", summary["gradient_check"])


def leg_moments(res):
    """The legs' first and second moments about the hip, the only way the mass distribution
    enters the equations of motion: A = m_leg(1 − c), B = m_leg w,
    I = m_leg((1 − c)² + w² + r_gyr²)."""
    j = {n: i for i, n in enumerate(res.names)}
    t = res.theta
    m_leg = 0.5 * (1 - t[:, j["m_T"]])
    a = 1 - t[:, j["c"]]
    w = t[:, j["w"]]
    return m_leg * a, m_leg * w, m_leg * (a**2 + w**2 + t[:, j["r_gyr"]] ** 2)


# %%
def show(res, title):
    print(f"{title}: {res.theta.shape[0]} starts, {res.meta['iterations_done']} LM iterations, "
          f"{res.meta['wall_s']:.0f} s")
    print(f"{'start':>5} " + " ".join(f"{n:>8}" for n in res.names) + f" {'cost':>10} "
          f"{'max|r|':>7}")
    mar = res.max_abs_residual()
    for i in range(res.theta.shape[0]):
        print(f"{i:>5} " + " ".join(f"{v:8.4f}" for v in res.theta[i]) +
              f" {res.cost[i]:10.4g} {mar[i]:7.3g}" + ("" if res.status[i] == 0 else
                                                       "  (no clean cycle)"))
    A, B, I = leg_moments(res)
    for mi in res.minima(rtol=1e-2):
        i = mi["index"]
        print(f"minimum of starts {mi['starts']}: cost {mi['cost']:.4g}, max |r| "
              f"{mi['max_abs_residual']:.3g}; legs' moments A = {A[i]:.4f}, B = {B[i]:.1e}, "
              f"I = {I[i]:.4f}")
        print("   " + ", ".join(f"{k} = {v:.4f} ± {mi['std_error'][k]:.2g}"
                                for k, v in mi["theta"].items()))
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.semilogy(res.cost_history, ".-", ms=3)
    ax.set(xlabel="LM iteration", ylabel="cost ½Σr²", title=title)
    plt.show()


TITLES = {"table1": "Known answer: Table 1 biped from its own rounded ∇S, ∇_c S",
          "figure2": "Figure 2: eqs 24–25, τ0, scissor period, γ = 0 (starts: physical box)",
          "figure2_human": "Figure 2, starts in a human-like box",
          "figure2_no_6.0": "Figure 2 without eq 25's ∂θ_F/∂T_T = 6.0"}
for name, res in studies.items():
    show(res, TITLES[name])
    fam = summary.get("studies", {}).get(name, {}).get("null_family")
    if fam:
        print("  along the best design's family of equal leg moments (m_T "
              f"{min(fam['m_T']):.2f}–{max(fam['m_T']):.2f}): max |Δq|/σ = "
              f"{fam['max_dq_over_sigma']:.1e}, max |Δq| = {fam['max_abs_dq']:.1e}")

# %% [markdown]
# ## Known answer: the Table 1 biped
#
# Targets: the Table 1 biped's own ∇S and ∇_c S at θ_CT = 0.45, rounded to two decimals; the
# starts are the Table 1 design perturbed by up to ±15 %.

# %%
if "table1" in studies:
    res = studies["table1"]
    truth = dict(R=0.0, r_gyr=1 / 3, c=0.7, w=0.0, K_leg=20.0, K_hip=0.2, m_T=0.8,
                 theta_ct=0.45)
    ok = res.status == 0
    print("largest |θ − Table 1| over the starts:",
          {n: f"{np.max(np.abs(res.theta[ok, j] - truth[n])):.2g}"
           for j, n in enumerate(res.names)})
    print("3 × the standard errors of the best start:",
          {n: f"{3 * s:.2g}" for n, s in zip(res.names, res.std_error[res.best()])})
    A, B, I = leg_moments(res)
    print(f"legs' moments: Table 1 A = 0.03, B = 0, I = {0.1 * (0.09 + 1 / 9):.5f}; "
          f"identified A = {A[ok].min():.4f}–{A[ok].max():.4f}, I = {I[ok].min():.5f}–"
          f"{I[ok].max():.5f}")

# %% [markdown]
# ## Figure 2: the fit, entry by entry
#
# Residuals `r = (value − printed)/σ` of the best candidate (of the fit without eq 25's
# entry 6.0 where it exists): |r| ≤ 1 is a fit at the printed precision.

# %%
FIG2 = next((studies[k] for k in ("figure2_no_6.0", "figure2_human", "figure2")
             if k in studies), None)
if FIG2 is not None:
    res = FIG2
    b = res.best()
    r = res.residual[b]
    rS = r[:25].reshape(5, 5)
    rC = r[25:35].reshape(5, 2)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw=dict(width_ratios=[5, 2.4]),
                             constrained_layout=True)
    for ax, m, cols, ttl in ((axes[0], rS, STATES, "∇S (eq 24)"),
                             (axes[1], rC, ("l_θ", "T_T"), "∇_c S (eq 25)")):
        lim = max(3.0, np.max(np.abs(m)))
        im = ax.imshow(m, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_xticks(range(len(cols)), cols)
        ax.set_yticks(range(5), STATES)
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, f"{v:+.1f}", ha="center", va="center", fontsize=8)
        ax.set_title(f"{ttl}: residual / printed precision")
    fig.colorbar(im, ax=axes, shrink=0.8)
    plt.show()
    print(f"{'quantity':>28} {'printed':>9} {'±σ':>8} {'identified':>11} {'r':>8}")
    for lab, y, s, q, rr in res.table(b):
        print(f"{lab:>28} {y if np.isfinite(s) else float('nan'):9.3f} {s:8.4g} {q:11.4f} "
              f"{rr:+8.2f}")

# %% [markdown]
# ## Table 2 beside the identified cycle's eigen-analysis
#
# Eigenvectors normalised as Table 2 (unit 2-norm, θ_C component real and positive;
# `jaxgait.gait.modes`).  The eigenvalues of the printed eq 24 itself are shown too (they are
# Table 2's, seeds README).

# %%
def eig_rows(J, dS):
    m = gait.modes(MODEL, jax.numpy.asarray(J), jax.numpy.asarray(dS))
    z, v, lab = (np.asarray(m.eigenvalues), np.asarray(m.eigenvectors), np.asarray(m.labels))
    out = {}
    for k, name in enumerate(MODEL.mode_names[:3]):
        idx = np.flatnonzero(lab == k)
        if idx.size:
            i = idx[np.argmax(np.angle(z[idx]))]
            out[name] = (z[i], v[:, i])
    return out


if FIG2 is not None:
    res = FIG2
    b = res.best()
    ours = eig_rows(res.jacobian[b], res.dS_dsolved[b])
    z24 = np.linalg.eigvals(EQ24)
    print("eigenvalues of the printed eq 24:",
          ", ".join(f"{abs(z):.3f}∠{np.angle(z):+.3f}" for z in z24))
    print(f"{'':>10}" + "".join(f"{m:>28}" for m in TABLE2))
    print(f"{'':>10}" + "".join(f"{'Table 2':>14}{'identified':>14}" for _ in TABLE2))
    line = f"{'z':>10}"
    for mname, (mag, ph, _, _) in TABLE2.items():
        z = ours.get(mname, (np.nan, None))[0]
        line += f"{mag:>7.2f}∠±{ph:<5.2f}{abs(z):>8.3f}∠±{abs(np.angle(z)):<5.2f}"
    print(line)
    for k, sname in enumerate(STATES):
        line = f"{sname:>10}"
        for mname, (_, _, vm, vp) in TABLE2.items():
            v = ours.get(mname, (None, np.full(5, np.nan)))[1]
            if vp is None:  # real mode: signed components
                line += f"{vm[k]:>13.2f} {np.real(v[k]):>13.3f} "
            else:
                line += (f"{vm[k]:>7.2f}∠{vp[k]:+5.2f} {abs(v[k]):>7.3f}∠"
                         f"{np.angle(v[k]):+5.2f} ")
        print(line)

# %% [markdown]
# ## The identified cycle (figure 2 style) and root loci about it
#
# From `identify_figure2_post.py --study <the fit shown above>`: each candidate re-solved by `running.find_cycle` (the
# batched driver, an independent compiled solve), its ∇S compared with the identification's;
# eigenvalues along θ_CT and K_leg (±8 %/±20 % about the design, figures 5–6 style).

# %%
post_name = FIG2.meta.get("study", "figure2") if FIG2 is not None else "figure2"
post_path = RESULTS / f"identify_{post_name}_post.npz"
if post_path.exists():
    post = dict(np.load(post_path))
    info = json.loads((RESULTS / f"identify_{post_name}_post.json").read_text())
    for c in info["candidates"]:
        print(f"candidate start {c['index']}: re-solved {c['status']}, γ = {c['gamma']:.1e}, "
              f"max |Δ∇S| = {c['max_abs_jacobian_difference']:.1e}")
    if "traj_t" in post:
        traj = running.CycleTrajectory(
            **{k[5:]: v for k, v in post.items() if k.startswith("traj_")},
            tau_b=info["traj_tau_b"], tau0=info["traj_tau0"],
            params=running.RunningParams.create(**info["trajectory_params"]))
        plot_cycle(traj)
        plt.show()
    for k in range(len(info["candidates"])):
        fig, axes = plt.subplots(1, 2, figsize=(11, 5))
        for ax, kind, pname in zip(axes, ("theta_ct", "K_leg"), ("θ_CT", "K_leg")):
            ok = post[f"c{k}_{kind}_status"] == 0
            if ok.any():
                plot_root_locus(post[f"c{k}_{kind}_p"][ok], post[f"c{k}_{kind}_z"][ok],
                                post[f"c{k}_{kind}_labels"][ok], param_name=pname, ax=ax,
                                mode_names=MODEL.mode_names)
            ax.set_title(f"candidate {k}: root locus in {pname}")
        plt.show()
else:
    print("no post-processing results (run studies/identify_figure2_post.py)")

# %% [markdown]
# ## The identified cycle, animated
#
# Two strides of the same stored cycle as a stick figure (`jaxgait.plotting.animate`, the
# running biped's drawing `jaxgait.models.running_stick_figure`): legs coloured per physical
# leg, the contact point ▼, the hip's path traced; frames uniform in the model's time.  Nothing
# compiles: the strides are the stored trajectory, joined where the hips meet.
# `studies/make_animations.py` writes it, and a figure-16 transient, to `docs/assets/`; the
# command line does the same for any cycle: `jaxgait animate --strides 3 --out cycle.gif`.

# %%
from IPython.display import HTML, display  # noqa: E402

from jaxgait.models import running_stick_figure  # noqa: E402
from jaxgait.plotting import animate  # noqa: E402

if post_path.exists() and "traj_t" in post:
    anim = animate(figures=running_stick_figure(traj), strides=2, frames_per_stride=10,
                   fps=10, dpi=50, title="McGeer 1989 fig. 2 biped (identified)")
    print(f"{len(anim.frames_data)} frames, stride period {anim.frames_data.period:.4f}")
    display(HTML(anim.to_jshtml()))

# %% [markdown]
# ## A round-number guess, checked by a second code path
#
# The identified biped is close to Table 1's legs (A = 0.030, I = 0.0201) with R = 0.1,
# K_leg = 11, K_hip = 0.06, θ_CT = 0.6.  `studies/identify_figure2_check.py` evaluates that
# design with first-order tools only (`gait.steady_cycle(order=1)` and a `jacfwd` of the
# stride) and scores it against the same targets.

# %%
check_path = RESULTS / "identify_figure2_check.json"
if check_path.exists():
    chk = json.loads(check_path.read_text())
    print(f"design {chk['design']}: {chk['status']}")
    print(f"cost without eq 25's 6.0: {chk['cost_without_6_0']:.1f}, max |r| "
          f"{chk['max_abs_r']:.2f}, {chk['within']}/{chk['fitted']} entries within the printed "
          "precision")
    print("eigenvalues:", ", ".join(f"{m:.3f}∠{p:+.3f}" for m, p in chk["eigenvalues"]))
    for row in chk["rows"]:
        if abs(row["r"]) > 1:
            print(f"  {row['quantity']:>18}: printed {row['target']:7.3f}, value "
                  f"{row['value']:8.4f}, r {row['r']:+7.2f}")
