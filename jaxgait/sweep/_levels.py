"""The multilevel order of a warm-started grid: a coarse sub-grid first, then finer levels.

Design (the decision behind ``run_sweep(..., warm_start="multilevel")``, the default on grids
of two or more axes):

- **Levels.** Along an axis of ``n`` values the level-``k`` lattice is every ``s_k``-th index
  plus the last one (``i % s_k == 0`` or ``i == n − 1``), with ``s_0 = coarse`` (a power of
  two, at most the largest power of two ≤ n − 1) halved at each level down to 1.  A grid
  point belongs to the first level whose lattice holds it on every axis.  Level 0 (the
  coarse sub-grid, e.g. 14 × 14 of the 100 × 100 atlas with ``coarse = 8``) is solved from
  the model's default guess; the finer levels hold 3/4 of the points each time the spacing
  halves (480, 1925, 7399 points of the atlas).
- **Guesses.** A point of level ``k ≥ 1`` lies in a cell of the level-``(k − 1)`` lattice
  (between its two lattice neighbours on each axis where it is not on the lattice itself):
  its guess — the free state *and* the solved parameter (γ) — is the multilinear
  interpolation, in the axes' parameter values, of the cycles at the cell's ``≤ 2^d``
  corners.  Corners that did not converge are left out and the weights of the others
  renormalised (``start`` 5), so a failed neighbour never enters a guess; with no converged
  corner the point starts from the nearest converged point of the coarser levels (``start``
  1; grid-index distance over the axis lengths, so a cycle branch reaches into a region
  where the default guess fails), or with none from the default guess (``start`` 0).  Interpolation inside a cell
  is second-order accurate in the spacing (a neighbour's cycle, as the row order uses, is
  first-order).  With ``predictor="cubic"`` (default) a point whose whole cubic stencil
  converged (:func:`cell_stencil`: per axis the cell's two corners and their outer lattice
  neighbours, tensor product) starts from that cubic interpolation instead (``start`` 6):
  O(h⁴) at the midpoints each level refines; on the 100 × 100 atlas 2.36 Newton trials per
  point against 3.48 from the multilinear guess (README, Sweeps).
- **One batch per level.** Every point of a level depends only on coarser levels, so a
  level is solved as one big batch (at most :data:`LEVEL_BATCH` points per
  ``find_cycle`` call) through the work-queue driver, whose lanes are refilled as problems
  finish — nobody waits for the slowest point of a row.  Points whose warm solve fails are
  solved again from the default guess (``start`` 3; their Newton trials count both).
- **Store and resumption.** The store keeps its format and chunk protocol; its points are
  held in *level order* (level by level, C order within a level) and the array
  ``grid_index`` gives each stored point's C-order index in the grid (``open_sweep``
  un-permutes).  A chunk is a run of consecutive stored points, so it may straddle two
  levels; it is written (arrays first, ``done`` last) as soon as all its points are solved.
  A resumed sweep solves, level by level, the points of the chunks not done, from the same
  corners (finished chunks are read back from the store), so it computes the same guesses
  and ends in the store of an uninterrupted run.  On Dask each chunk is one task that waits
  for the chunks holding its corners (and solves its own levels in order).
"""
from __future__ import annotations

import numpy as np

#: most points of one ``find_cycle`` call of a level (memory of the results; progress)
#: (8192: the atlas's finest level, 7399 points, in one call — two calls of 4096 and 3303
#: had two tails of idle lanes)
LEVEL_BATCH = 8192
#: default spacing of the coarse level, in grid indices
COARSE = 8


def axis_spacing(n: int, coarse: int) -> int:
    """The coarse spacing of an axis of ``n`` values: ``coarse`` capped at the largest power
    of two ≤ n − 1 (1 for n ≤ 2)."""
    s = 1
    while 2 * s <= min(coarse, max(1, n - 1)):
        s *= 2
    return s


def check_coarse(coarse) -> int:
    import numbers

    if (isinstance(coarse, bool) or not isinstance(coarse, numbers.Integral) or coarse < 1
            or coarse & (coarse - 1)):
        raise ValueError(f"coarse must be a power of two ≥ 1 (the coarse level's spacing in "
                         f"grid indices), got {coarse!r}")
    return int(coarse)


def _on_lattice(i, n, s):
    return (i % s == 0) | (i == n - 1)


def grid_levels(shape, coarse: int):
    """**Returns** ``(level, spacings)``: each grid point's level (C order) and the spacing
    ``(n_levels, d)`` of each level along each axis."""
    s0 = np.array([axis_spacing(n, coarse) for n in shape])
    n_levels = int(np.log2(s0.max())) + 1
    spacings = np.array([np.maximum(1, s0 >> k) for k in range(n_levels)])
    idx = np.indices(shape).reshape(len(shape), -1)
    level = np.full(idx.shape[1], n_levels - 1)
    for k in range(n_levels - 2, -1, -1):
        on = np.ones(idx.shape[1], bool)
        for j, n in enumerate(shape):
            on &= _on_lattice(idx[j], n, spacings[k, j])
        level[on] = k
    return level, spacings


def level_order(shape, coarse: int):
    """**Returns** ``(grid_index, level)``: the C-order grid index of each stored point (level
    by level, C order within a level) and its level."""
    level, _ = grid_levels(shape, coarse)
    order = np.argsort(level, kind="stable")
    return order.astype(np.int64), level[order]


def cell_corners(shape, axes, flat, level, spacings):
    """The corners of the coarser-level cell of each grid point ``flat`` (C-order indices) of
    level ``level ≥ 1``, and their multilinear weights (in the axes' values).  **Returns**
    ``(corners, weights)`` of shape ``(m, 2^d)`` (C-order indices; a corner repeated with
    weight 0 on an axis where the point is on the lattice)."""
    d = len(shape)
    ij = np.array(np.unravel_index(flat, shape))  # (d, m)
    lo, hi, w_hi = [], [], []
    for j, n in enumerate(shape):
        t = spacings[level - 1, j]
        i = ij[j]
        on = _on_lattice(i, n, t)
        a = np.where(on, i, (i // t) * t)
        b = np.where(on, i, np.minimum(a + t, n - 1))
        v = np.asarray(axes[j], np.float64)
        w = np.where(on, 0.0, (v[i] - v[a]) / np.where(on, 1.0, v[b] - v[a]))
        lo.append(a), hi.append(b), w_hi.append(w)
    corners, weights = [], []
    for bits in range(2 ** d):
        c = np.empty_like(ij)
        wt = np.ones(ij.shape[1])
        for j in range(d):
            up = (bits >> j) & 1
            c[j] = hi[j] if up else lo[j]
            wt = wt * (w_hi[j] if up else 1.0 - w_hi[j])
        corners.append(np.ravel_multi_index(tuple(c), shape))
        weights.append(wt)
    return np.stack(corners, 1), np.stack(weights, 1)


#: most nodes per axis of the higher-order guess (4: the cubic through the cell's two corners
#: and their outer lattice neighbours)
STENCIL = 4


def _axis_nodes(i, n, t, v):
    """Lagrange nodes and weights along one axis for the grid indices ``i`` on the
    lattice of spacing ``t`` (every ``t``-th index and the last): an index on the lattice is
    its own node (weight 1); one between lattice neighbours ``a < i < b`` gets the cubic
    through ``a − t, a, b, b⁺`` (``b⁺`` the next lattice index after ``b``), the quadratic or
    linear one where the axis ends.  **Returns** ``(nodes, weights)`` of shape
    ``(m, STENCIL)`` (unused slots: node ``i`` or ``a``, weight 0)."""
    m = i.shape[0]
    nodes = np.repeat(i[:, None], STENCIL, 1)
    wts = np.zeros((m, STENCIL))
    on = _on_lattice(i, n, t)
    wts[on, 0] = 1.0
    for r in np.flatnonzero(~on):
        a = (i[r] // t) * t
        b = min(a + t, n - 1)
        cand = [a - t, a, b, b + t if b + t <= n - 1 else (n - 1 if b < n - 1 else -1)]
        nd = [c for c in cand if 0 <= c <= n - 1]
        nd = sorted(set(nd))
        x = v[np.array(nd)]
        w = np.ones(len(nd))
        for p in range(len(nd)):
            for q in range(len(nd)):
                if q != p:
                    w[p] *= (v[i[r]] - x[q]) / (x[p] - x[q])
        nodes[r, :len(nd)] = nd
        nodes[r, len(nd):] = a
        wts[r, :len(nd)] = w
    return nodes, wts


def cell_stencil(shape, axes, flat, level, spacings):
    """The tensor-product Lagrange stencil of the coarser-level lattice for each grid point
    ``flat`` (C-order indices) of level ``level ≥ 1``: cubic along each axis where the point
    lies between lattice neighbours (see :func:`_axis_nodes`), so the guess from a smooth
    cycle family is accurate to O(h⁴) in the lattice spacing ``h`` (at the cell midpoints
    that the levels refine; the multilinear :func:`cell_corners`: O(h²)).  **Returns**
    ``(nodes, weights)`` of shape ``(m, STENCIL^d)`` (C-order indices; weight-0 slots
    repeat a node)."""
    d = len(shape)
    ij = np.array(np.unravel_index(flat, shape))
    per = [_axis_nodes(ij[j], n, spacings[level - 1, j], np.asarray(axes[j], np.float64))
           for j, n in enumerate(shape)]
    m = ij.shape[1]
    nodes, weights = [], []
    for combo in np.ndindex(*(STENCIL,) * d):
        c = np.stack([per[j][0][:, combo[j]] for j in range(d)])
        w = np.ones(m)
        for j in range(d):
            w = w * per[j][1][:, combo[j]]
        nodes.append(np.ravel_multi_index(tuple(c), shape))
        weights.append(w)
    return np.stack(nodes, 1), np.stack(weights, 1)
