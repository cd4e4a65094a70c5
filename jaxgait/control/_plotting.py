"""Figures of transients and basins in the style of McGeer 1989 §10 (figures 15–16)."""
from __future__ import annotations

import numpy as np

from .._plotting import _mpl
from .._status import Status, status_word

#: symbols of the runner's take-off state (others: the model's state names)
_SYMBOLS = {"theta_c": "Δθ_CT", "theta_f": "Δθ_FT", "omega_c": "ΔΩ_CT", "omega_f": "ΔΩ_FT",
            "ldot_c": "Δl̇_CT", "v_foot": "Δv_foot", "l_theta": "Δl_θ", "T_T": "ΔT_T"}


def _label(name):
    return _SYMBOLS.get(name, f"Δ{name}")


def plot_transient(tr, *, index: int = 0, fig=None, title: str | None = None,
                   outputs=("impulse",)):
    """State deviations per stride (figures 15–16): one panel per take-off variable, the
    nonlinear transient as markers joined by solid lines, the linearised prediction dashed;
    then the control deviations Δc (closed loop) and the model's per-stride ``outputs`` (e.g.
    the runner's landing impulse: negative where the ground would have to pull, figure 16a).
    A failure is marked with its status in words.

    ``tr``: a :class:`~jaxgait.control.Transient` (``index`` picks one of a batch).  Returns
    the matplotlib figure.
    """
    plt = _mpl()
    batched = tr.states.ndim == 3
    pick = (lambda a: a[index]) if batched else (lambda a: a)  # noqa: E731
    dev, lin = pick(tr.deviations), pick(tr.linear)
    n = dev.shape[-1]
    extra = []
    if tr.closed_loop:
        extra += [("control", j) for j in range(len(tr.control_names))]
    outs = {k: pick(v) for k, v in tr.outputs.items() if k in outputs}
    extra += [("output", k) for k in outs]
    rows = n + len(extra)
    if fig is None:
        fig = plt.figure(figsize=(7.0, 1.35 * rows + 0.9))
    axes = fig.subplots(rows, 1, sharex=True)
    axes = np.atleast_1d(axes)
    k = np.arange(dev.shape[0])
    for i in range(n):
        ax = axes[i]
        ax.plot(k, dev[:, i], "o-", ms=3, lw=1.2, color="k", label="nonlinear")
        ax.plot(k, lin[:, i], "--", lw=1.0, color="tab:blue", label="linear (eq 23)")
        ax.axhline(0, color="0.7", lw=0.5)
        ax.set_ylabel(_label(tr.state_names[i]), rotation=0, ha="right", va="center")
    ks = np.arange(dev.shape[0] - 1)
    for ax, (kind, j) in zip(axes[n:], extra):
        if kind == "control":
            ax.plot(ks, pick(tr.controls)[:, j], "s-", ms=3, lw=1.2, color="tab:red")
            ax.plot(ks, pick(tr.linear_controls)[:, j], "--", lw=1.0, color="tab:blue")
            ax.set_ylabel(_label(tr.control_names[j]), rotation=0, ha="right", va="center")
        else:
            ax.bar(ks, outs[j], width=0.6, color="tab:gray")
            ax.set_ylabel(j, rotation=0, ha="right", va="center")
        ax.axhline(0, color="0.7", lw=0.5)
    axes[0].legend(loc="upper right", fontsize=7)
    st = int(pick(tr.status))
    loop = "closed loop" if tr.closed_loop else "open loop"
    if st != Status.OK:
        fa = int(pick(tr.failed_at))
        for ax in axes:
            ax.axvline(fa + 1, color="tab:red", lw=0.8, ls=":")
        outcome = f"{status_word(st)} on stride {fa + 1}"
    else:
        outcome = f"{tr.strides} strides, no failure"
    axes[-1].set_xlabel("stride")
    amp = float(np.max(np.abs(pick(tr.perturbation))))
    fig.suptitle(title or f"Transient, {loop}: max|Δx₀| = {amp:.3g}; {outcome}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_basin(basin, *, fig=None, title: str | None = None, labels=("a₁", "a₂")):
    """A basin slice (:class:`~jaxgait.control.BasinSlice`): left, each grid point coloured by
    its outcome (survived, or the first failure's status in words); right, the strides
    survived.  Returns the matplotlib figure."""
    plt = _mpl()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    if fig is None:
        fig = plt.figure(figsize=(11, 4.6))
    ax1, ax2 = fig.subplots(1, 2)
    a1, a2 = basin.amplitudes1, basin.amplitudes2
    codes = np.unique(basin.status)
    codes = np.concatenate([codes[codes == Status.OK], codes[codes != Status.OK]])
    # colour by position in `codes` (survived first, green)
    pos = np.zeros(basin.status.shape, int)
    for p, c in enumerate(codes):
        pos[basin.status == c] = p
    palette = ["tab:green", "tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink",
               "tab:gray", "tab:olive", "tab:cyan", "k"]
    cols = [palette[0] if c == Status.OK else palette[1 + p % (len(palette) - 1)]
            for p, c in enumerate(codes)]
    cmap = ListedColormap(cols)
    norm = BoundaryNorm(np.arange(len(codes) + 1) - 0.5, len(codes))
    ext = (a1[0], a1[-1], a2[0], a2[-1])
    ax1.imshow(pos, origin="lower", extent=ext, aspect="auto", cmap=cmap, norm=norm,
               interpolation="nearest")
    handles = [plt.Rectangle((0, 0), 1, 1, color=cols[p]) for p in range(len(codes))]
    names = ["survived" if c == Status.OK else status_word(c) for c in codes]
    ax1.legend(handles, names, fontsize=7, loc="upper right")
    ax1.plot([0], [0], "k+", ms=10)
    ax1.set_xlabel(labels[0])
    ax1.set_ylabel(labels[1])
    ax1.set_title("outcome", fontsize=9)
    im = ax2.imshow(basin.survived, origin="lower", extent=ext, aspect="auto", cmap="viridis",
                    vmin=0, vmax=basin.strides, interpolation="nearest")
    fig.colorbar(im, ax=ax2, label="strides survived")
    ax2.plot([0], [0], "w+", ms=10)
    ax2.set_xlabel(labels[0])
    ax2.set_title("strides survived", fontsize=9)
    loop = "closed loop" if basin.closed_loop else "open loop"
    fig.suptitle(title or f"Basin slice, {loop}, {basin.strides} strides "
                 f"({100 * basin.survival_fraction:.0f}% survive)", fontsize=10)
    fig.tight_layout()
    return fig


def plot_linear_error(amplitudes, errors, *, slope=None, ax=None, title=None):
    """Log-log plot of the nonlinear transient's departure from the linear prediction
    (max over strides) against the perturbation amplitude, with a fitted slope (≈ 2: the
    error is second order in the amplitude).  Returns the figure."""
    plt = _mpl()
    if ax is None:
        fig, ax = plt.subplots(figsize=(5.2, 4.2))
    else:
        fig = ax.figure
    a = np.asarray(amplitudes, float)
    e = np.asarray(errors, float)
    ax.loglog(a, e, "o-", label="max_k |Δx_k − Mᵏ Δx₀|")
    if slope is None:
        slope = np.polyfit(np.log(a), np.log(e), 1)[0]
    ref = e[0] * (a / a[0]) ** 2
    ax.loglog(a, ref, "--", color="0.5", label="slope 2")
    ax.set_xlabel("perturbation amplitude")
    ax.set_ylabel("departure from the linear transient")
    ax.set_title(title or f"fitted slope {slope:.3f}", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return fig
