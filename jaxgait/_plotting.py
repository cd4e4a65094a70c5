"""Figures in the style of McGeer 1989: the cycle (figure 2) and root loci (figures 5–9)."""
from __future__ import annotations

import numpy as np


def _mpl():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover
            pass
    import matplotlib.pyplot as plt

    return plt


def _biped_points(theta_c, theta_f, hip, l_c, l_f, R):
    """Stick-figure polylines for one instant: (stance leg, swing leg, hip)."""
    hip = np.asarray(hip)
    u_c = -np.array([np.cos(theta_c), np.sin(theta_c)])
    u_f = np.array([np.cos(theta_f), np.sin(theta_f)])
    return (np.stack([hip, hip + l_c * u_c]), np.stack([hip, hip + l_f * u_f]), hip)


def plot_cycle(traj, *, snapshots: int = 7, fig=None):
    """Figure 2 of McGeer 1989 for one stride: θ_C, θ_F and l_C against time, the flight and
    stance phases shaded, and stick-figure snapshots of the biped below.

    ``traj`` is a :class:`jaxgait.running.CycleTrajectory` (from ``stride_trajectory``).
    Angles are shown in the labels of the stride's first take-off (leg C takes off, flies,
    leg F lands and is in stance).  Returns the matplotlib figure.
    """
    plt = _mpl()
    if fig is None:
        fig = plt.figure(figsize=(8.5, 7.0))
    ax1, ax2 = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    t = traj.t
    ax1.axvspan(0, traj.tau_b, color="tab:blue", alpha=0.08, label="flight")
    ax1.axvspan(traj.tau_b, traj.tau0, color="tab:orange", alpha=0.10, label="stance")
    ax1.plot(t, traj.theta_c, label="θ_C (leg that took off)")
    ax1.plot(t, traj.theta_f - np.pi, label="θ_F − π (leg that lands)")
    ax1.plot(t, traj.l_c, "k--", label="l of the leg in contact")
    ax1.axhline(0, color="0.6", lw=0.5)
    ax1.set_xlabel("time  [√(l₀/g)]")
    ax1.set_ylabel("angle [rad], length [l₀]")
    ax1.set_title(f"Running cycle: flight τ_b = {traj.tau_b:.3f}, stance τ_c = "
                  f"{traj.tau0 - traj.tau_b:.3f}, stride τ₀ = {traj.tau0:.3f}")
    ax1.legend(loc="best", fontsize=8)
    # stick figures
    R = float(traj.params.R)
    idx = np.linspace(0, len(t) - 1, snapshots).astype(int)
    for k in idx:
        th_c, th_f = traj.theta_c[k], traj.theta_f[k]
        hip = traj.hip[k]
        stance = traj.phase[k] == "stance"
        l_contact = traj.l_c[k] if stance else 1.0
        # in stance the leg that landed (old F) carries l_c; old C is the swing leg
        # in stance the leg that took off swings forward shortened, clear of the ground
        lc = 1.0 if not stance else min(1.0, hip[0] / max(np.cos(th_c), 1e-3))
        lf = l_contact if stance else 1.0
        leg_c, leg_f, h = _biped_points(th_c, th_f, hip, lc, lf, R)
        col = "tab:orange" if stance else "tab:blue"
        ax2.plot(leg_c[:, 1], leg_c[:, 0], color="tab:green", lw=1.5)
        ax2.plot(leg_f[:, 1], leg_f[:, 0], color=col, lw=1.5)
        ax2.plot([h[1]], [h[0]], "o", color="k", ms=5)
    ax2.axhline(0, color="k", lw=1)
    ax2.set_aspect("equal")
    ax2.set_xlabel("y (along the ground) [l₀]")
    ax2.set_ylabel("x [l₀]")
    ax2.set_title("snapshots (green: leg that took off; blue/orange: leg that lands)")
    fig.tight_layout()
    return fig


MODE_COLOURS = {"speed": "tab:green", "swing": "tab:blue", "totter": "tab:red",
                "slip": "tab:purple"}


def plot_root_locus(p, eigenvalues, labels, *, param_name="p", ax=None, mode_names=None):
    """Root locus: eigenvalues on the complex plane with the unit circle, coloured by the
    parameter, modes labelled, start (○) and end (□) marked (figures 5–9 of McGeer 1989).

    ``eigenvalues`` (N, n) complex, ``labels`` (N, n) ints into ``mode_names``.
    """
    plt = _mpl()
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.5, 6))
    else:
        fig = ax.figure
    mode_names = mode_names or ("speed", "swing", "totter", "slip")
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    z = np.asarray(eigenvalues)
    lab = np.asarray(labels)
    pp = np.asarray(p)
    sc = None
    for j in range(z.shape[1]):
        sc = ax.scatter(z[:, j].real, z[:, j].imag, c=pp, s=9, cmap="viridis")
        ax.plot(z[:, j].real, z[:, j].imag, lw=0.5, color="0.6")
        ax.plot(z[0, j].real, z[0, j].imag, "o", mfc="none", mec="k", ms=8)
        ax.plot(z[-1, j].real, z[-1, j].imag, "s", mfc="none", mec="k", ms=8)
        mid = len(pp) // 2
        ax.annotate(mode_names[int(lab[mid, j])], (z[mid, j].real, z[mid, j].imag),
                    fontsize=8, color=MODE_COLOURS.get(mode_names[int(lab[mid, j])], "k"),
                    xytext=(4, 4), textcoords="offset points")
    if sc is not None:
        fig.colorbar(sc, ax=ax, label=param_name)
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(f"S-to-S eigenvalues vs {param_name} (○ start, □ end)")
    return fig


def plot_cycle_outputs(p, outputs: dict, *, param_name="p", fig=None):
    """Companion plots: V, τ₀, τ_c, τ_b, γ (and impulse) against the parameter; for a model
    with none of these, every entry of ``outputs``."""
    plt = _mpl()
    keys = [k for k in ("speed", "tau0", "tau_c", "tau_b", "gamma", "impulse") if k in outputs]
    keys = keys or list(outputs)
    if fig is None:
        fig, axes = plt.subplots(len(keys), 1, figsize=(6, 1.6 * len(keys) + 0.6), sharex=True)
    else:
        axes = fig.subplots(len(keys), 1, sharex=True)
    names = {"speed": "V", "tau0": "τ₀", "tau_c": "τ_c", "tau_b": "τ_b", "gamma": "γ",
             "impulse": "impulse"}
    for ax, k in zip(np.atleast_1d(axes), keys):
        ax.plot(p, outputs[k], "-", lw=1.2)
        ax.set_ylabel(names.get(k, k))
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel(param_name)
    fig.tight_layout()
    return fig
