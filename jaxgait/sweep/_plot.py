"""Atlas figures of a sweep: the largest Floquet multiplier modulus over two swept parameters.

The stability of a steady cycle is that of the fixed point of the stride map S (McGeer 1989,
eq 6; 1988 eq 30 for the walker): it is stable when every eigenvalue z of ∇S that counts
(the neutral ones excluded by the model's mode analysis) has |z| < 1.  The figure colours
each converged point by ``max |z|`` (``max_magnitude``), draws the boundary |z| = 1 as a
contour, and shows every point that did not give a physical cycle in its own flat colour,
labelled with its status in words (``no cycle: max iterations``, ``swing foot touches down
before lift-off`` …).
"""
from __future__ import annotations

import json

import numpy as np

from .._status import Status

#: flat colours of the non-converged statuses (in order of first appearance)
_FAIL_COLOURS = ("#bdbdbd", "#8c8c8c", "#f2d0a4", "#c9b3d9", "#a6cee3", "#e5a5a5",
                 "#b2df8a", "#fdbf6f", "#d9d9d9", "#6a6a6a")


_CURVE_LABELS = {"flip": "flip (z = −1)", "fold": "fold (z = +1)"}
_CURVE_STYLES = {"flip (z = −1)": {"color": "tab:red"}, "fold (z = +1)": {"color": "tab:blue"}}


def _axes_of(ds, x, y):
    dims = [d for d in ds.status.dims]
    if dims == ["point"]:
        names = [k for k in ds.coords if k != "point" and ds.coords[k].dims == ("point",)]
    else:
        names = dims
    if x is None and y is None:
        if len(names) != 2:
            raise ValueError(f"the sweep varies {len(names)} parameters ({', '.join(names)}); "
                             "give x and y (and select the others, e.g. ds.isel(NAME=0))")
        x, y = names
    for k, v in (("x", x), ("y", y)):
        if v not in names:
            raise ValueError(f"{k}={v!r} is not a swept parameter; the sweep varies "
                             f"{', '.join(names)}")
    if x == y:
        raise ValueError(f"x and y must be two different parameters, got {x!r} twice")
    extra = [d for d in dims if d not in (x, y, "point")]
    if extra:
        raise ValueError(f"the sweep also varies {', '.join(extra)}: select one value of each "
                         f"first (e.g. ds.isel({extra[0]}=0)) to draw {x} × {y}")
    return x, y, dims == ["point"]


def plot_atlas(ds, x: str | None = None, y: str | None = None, *, ax=None, curves=None,
               vmax: float = 2.0, title: str | None = None):
    """Draw the sweep's stability atlas: ``max |z|`` over the swept parameters ``x`` × ``y``.

    **Arguments:**

    - ``ds``: a sweep's Dataset (:func:`~jaxgait.sweep.open_sweep`, or a selection of it with
      two swept parameters left); ``x``, ``y``: the parameters of the horizontal and vertical
      axes (default: the two swept ones, in the sweep's order).  A grid is drawn as cells, a
      sample as dots.
    - ``curves``: optional overlays: the :class:`~jaxgait.sweep.BifurcationCurve` list of
      :func:`~jaxgait.sweep.bifurcation_curves` (flip and fold curves, labelled by kind), or
      ``{label: (x_values, y_values)}``.
    - ``vmax``: the colour scale's top (``max |z|`` from 0 to ``vmax``, larger values
      clipped); ``ax``: a Matplotlib axes to draw into (default: a new figure).

    Points with status ``converged`` are coloured by ``max |z|``; the |z| = 1 contour (a
    grid's) is drawn in black.  Every other status — no convergence, a failed stride, and the
    models' *flags* (a cycle that exists but is not physical, e.g. the runner's swing foot
    below the ground) — is masked in a flat colour named in the legend, with its number of
    points.  **Returns** the Matplotlib figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    if not (vmax > 1.0):
        raise ValueError(f"vmax must exceed 1 (the stability boundary), got {vmax!r}")
    x, y, sample = _axes_of(ds, x, y)
    words = {int(k): v for k, v in json.loads(ds.attrs.get("status_words", "{}")).items()}
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    else:
        fig = ax.figure
    if not sample:
        ds = ds.transpose(y, x, ...)
    status = np.asarray(ds.status.values)
    mag = np.asarray(ds.max_magnitude.values, np.float64)
    ok = status == int(Status.OK)
    fails = [int(c) for c in np.unique(status[~ok])]
    handles = []
    xs, ys = np.asarray(ds[x].values), np.asarray(ds[y].values)
    im = (_draw_sample if sample else _draw_grid)(ax, xs, ys, status, mag, fails, vmax,
                                                  handles)
    for i, c in enumerate(fails):
        label = words.get(c, f"status {c}")
        handles.append(Patch(color=_FAIL_COLOURS[i % len(_FAIL_COLOURS)],
                             label=f"{label} ({int(np.sum(status == c))})"))
    _draw_curves(ax, curves, x, y, handles)
    fig.colorbar(im, ax=ax, label="max |z| (converged cycles)", extend="max")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=2,
                  fontsize="small", frameon=False)
    ax.set_title(title if title is not None else
                 f"stability atlas: {int(ok.sum())} of {status.size} points converged, "
                 f"{int(np.sum(ok & (mag < 1.0)))} stable", fontsize="medium")
    return fig


def _draw_sample(ax, xs, ys, status, mag, fails, vmax, handles):
    """A sample's points as dots: the converged coloured by ``max |z|``, the others in the
    flat colour of their status; **returns** the coloured artist."""
    ok = status == int(Status.OK)
    im = ax.scatter(xs[ok], ys[ok], c=np.clip(mag[ok], 0, vmax), cmap="viridis", vmin=0,
                    vmax=vmax, s=14)
    for i, c in enumerate(fails):
        m = status == c
        ax.scatter(xs[m], ys[m], color=_FAIL_COLOURS[i % len(_FAIL_COLOURS)], s=14,
                   marker="s")
    return im


def _draw_grid(ax, xs, ys, status, mag, fails, vmax, handles):
    """A grid's points as cells (the converged coloured by ``max |z|``, the others in the
    flat colour of their status) and the |z| = 1 contour (its legend entry appended to
    ``handles``); **returns** the coloured artist."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    ok = status == int(Status.OK)
    im = ax.pcolormesh(xs, ys, np.ma.masked_where(~ok, np.clip(mag, 0, vmax)),
                       cmap="viridis", vmin=0, vmax=vmax, shading="nearest")
    if fails:
        code = np.full(status.shape, np.nan)
        for i, c in enumerate(fails):
            code[status == c] = i
        cmap = ListedColormap([_FAIL_COLOURS[i % len(_FAIL_COLOURS)]
                               for i in range(len(fails))])
        ax.pcolormesh(xs, ys, np.ma.masked_invalid(code), cmap=cmap, vmin=-0.5,
                      vmax=len(fails) - 0.5, shading="nearest")
    if ok.any() and np.nanmin(np.where(ok, mag, np.nan)) < 1.0 < np.nanmax(
            np.where(ok, mag, np.nan)) and min(status.shape) >= 2:
        ax.contour(xs, ys, np.ma.masked_where(~ok, mag), levels=[1.0], colors="k",
                   linewidths=1.5)
        handles.append(plt.Line2D([], [], color="k", lw=1.5, label="|z| = 1"))
    return im


def _draw_curves(ax, curves, x, y, handles):
    """The overlays (``plot_atlas``'s ``curves``), one legend entry per label appended to
    ``handles``."""
    if isinstance(curves, dict):
        curves = [(k, cx, cy) for k, (cx, cy) in curves.items()]
    else:  # BifurcationCurve's: one colour and one legend entry per kind
        curves = [(_CURVE_LABELS.get(c.kind, c.kind), *(
            (c.x, c.y) if (c.x_name, c.y_name) == (x, y) else (c.y, c.x)))
            for c in (curves or [])]
    seen = {}
    for k, cx, cy in curves:
        style = _CURVE_STYLES.get(k, {})
        line, = ax.plot(cx, cy, lw=1.8, ls="--", label=k, **style)
        if k not in seen:
            seen[k] = line
            handles.append(line)
