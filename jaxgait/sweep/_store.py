"""The zarr store of a sweep, and reading it back as an :mod:`xarray` Dataset.

Layout (one group; every per-point array is flat over the points in solve order, chunked by
the sweep's chunk size, so one sweep chunk is exactly one zarr chunk of each array):

- ``state (N, n)``, ``solved (N,)``, ``residual (N,)``, ``max_magnitude (N,)`` float64 (NaN:
  not computed); ``eigenvalues (N, n)`` complex128; ``mode_labels (N, n)``, ``status (N,)``
  (fill: ``Status.INTERRUPTED``), ``iterations (N,)``, ``gait (N,)``, ``start (N,)`` int32;
- ``outputs/NAME (N,)``: the model's scalar stride outputs; ``params/NAME (N,)``: the swept
  values of each point;
- ``done (n_chunks,)`` bool, one zarr chunk per element, written *after* the chunk's arrays:
  a chunk not marked done is ignored on reading and recomputed on resuming.  (zarr's local
  store writes every chunk file to a temporary name and renames it, so each file is whole.)

The root's attributes hold the sweep's definition, the library version, the model, the base
parameters and the solver options (``identity``, a JSON string compared on resuming).
"""
from __future__ import annotations

import contextlib
import json
import os

import numpy as np

from .._status import Status
from ._define import SweepDefinition

FORMAT = 1
#: how each point's Newton solve started (the ``start`` array)
START_NAMES = ("default guess", "neighbour's cycle", "secant from two neighbours",
               "warm start failed to converge, then the default guess",
               "interpolated from the coarser level (every corner converged)",
               "interpolated from the coarser level's converged corners (others failed)",
               "cubic interpolation from the coarser level (every stencil node converged)",
               "warm start failed, not solved again (a corner's default-guess solve failed)")
CORE = ("state", "solved", "residual", "max_magnitude", "eigenvalues", "mode_labels", "status",
        "iterations", "gait", "start")
_FILL = {"f": np.nan, "c": complex(np.nan, 0.0), "b": False}
_INT_FILL = {"status": int(Status.INTERRUPTED), "gait": -1, "mode_labels": -1}


def check_path(path) -> str:
    """The store path as a string, or ``ValueError`` (not a path, parent missing, a file)."""
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a file-system path, got {type(path).__name__}")
    path = os.fspath(path)
    if not path:
        raise ValueError("path must not be empty")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ValueError(f"path {path!r}: its parent directory {parent!r} does not exist")
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"path {path!r} is a file, not a zarr store (a directory)")
    return path


def _is_sweep(path) -> bool:
    import zarr

    try:
        g = zarr.open_group(path, mode="r")
    except Exception:
        return False
    return "jaxgait_sweep" in g.attrs


def _create(g, name, shape, chunks, dtype, compress=True):
    kind = np.dtype(dtype).kind
    fill = _INT_FILL.get(name.split("/")[-1], 0) if kind in "iu" else _FILL[kind]
    kw = {} if compress else {"compressors": None}
    return g.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill, **kw)


def open_for_writing(path, identity: dict, meta: dict, points: np.ndarray, names, chunk: int,
                     n_state: int, overwrite: bool, grid_index=None):
    """Create the store (or open an existing one of the same sweep, to resume).  ``points``:
    in store order; ``grid_index``: each stored point's C-order grid index where the store's
    order is not the grid's (a multilevel grid).  **Returns** the zarr group."""
    import zarr

    ident = json.dumps(identity, sort_keys=True)
    if os.path.isdir(path) and os.listdir(path) and not overwrite:
        if not _is_sweep(path):
            raise ValueError(f"path {path!r} exists and is not a jaxgait sweep store (use "
                             "another path, or overwrite=True)")
        g = zarr.open_group(path, mode="r+")
        old = json.loads(g.attrs["identity"])
        if g.attrs["identity"] != ident:
            diff = sorted(k for k in set(old) | set(identity)
                          if json.dumps(old.get(k), sort_keys=True)
                          != json.dumps(identity.get(k), sort_keys=True))
            raise ValueError(f"the store at {path!r} holds a different sweep (differs in "
                             f"{', '.join(diff)}); use another path, or overwrite=True")
        return g
    n = points.shape[0]
    n_chunks = -(-n // chunk)
    g = zarr.open_group(path, mode="w")
    _create(g, "state", (n, n_state), (chunk, n_state), "float64")
    _create(g, "eigenvalues", (n, n_state), (chunk, n_state), "complex128")
    _create(g, "mode_labels", (n, n_state), (chunk, n_state), "int32")
    for name in ("solved", "residual", "max_magnitude"):
        _create(g, name, (n,), (chunk,), "float64")
    for name in ("status", "iterations", "gait", "start"):
        _create(g, name, (n,), (chunk,), "int32")
    for j, name in enumerate(names):
        _create(g, f"params/{name}", (n,), (chunk,), "float64")[:] = points[:, j]
    _create(g, "done", (n_chunks,), (1,), "bool", compress=False)
    if grid_index is not None:
        _create(g, "grid_index", (n,), (chunk,), "int64")[:] = grid_index
    g.attrs.update({"jaxgait_sweep": FORMAT, "identity": ident, "chunk": chunk,
                    "n_chunks": n_chunks, "outputs": [], "complete": False, **meta})
    return g


def reopen(path):
    """The store's group opened afresh for writing (its attributes as now on disk)."""
    import zarr

    return zarr.open_group(path, mode="r+")


def write_chunk(g, c: int, chunk: int, res: dict, outputs: dict, lock=None):
    """Write chunk ``c``'s arrays, then mark it done (last).

    The first chunk to produce a stride output creates its array and lists it in the root's
    ``outputs`` attribute; with writers in several processes (Dask) that happens under
    ``lock`` (a context manager held by one writer at a time) on the group opened afresh.
    """
    sl = slice(c * chunk, c * chunk + len(res["status"]))
    new = [k for k in outputs if k not in g.attrs["outputs"]]
    if new:
        with lock if lock is not None else contextlib.nullcontext():
            if lock is not None:
                g = reopen(g.store)
            names = list(g.attrs["outputs"])
            new = [k for k in outputs if k not in names]
            n = g["status"].shape[0]
            for k in new:
                _create(g, f"outputs/{k}", (n,), (chunk,), "float64")
            if new:
                g.attrs["outputs"] = names + new
    for k in CORE:
        g[k][sl] = res[k]
    for k, v in outputs.items():
        g[f"outputs/{k}"][sl] = v
    g["done"][c] = True


def write_chunks(g, cs, chunk: int, results, outputs):
    """Write the chunks ``cs`` (sorted; ``results``, ``outputs``: theirs, as
    :func:`write_chunk` takes them), then mark them done (last, after every array of every
    chunk).  Each contiguous run of chunks is written with one zarr setitem per array, which
    zarr splits into its chunk files and writes concurrently (the 157 chunks of the 100 × 100
    atlas's end: 7.7 s one by one; README, Sweeps).  A process killed part-way leaves chunks
    whose files are written but whose ``done`` flags are not: they are recomputed."""
    cs = [int(c) for c in cs]
    if not cs:
        return
    have = set(g.attrs["outputs"])
    new = [k for k in dict.fromkeys(k for o in outputs for k in o) if k not in have]
    if new:  # a stride output not yet in the store: its array first (one process writes)
        n = g["status"].shape[0]
        for k in new:
            _create(g, f"outputs/{k}", (n,), (chunk,), "float64")
        g.attrs["outputs"] = list(g.attrs["outputs"]) + new
    runs, start = [], 0
    for i in range(1, len(cs) + 1):
        if i == len(cs) or cs[i] != cs[i - 1] + 1:
            runs.append((start, i))
            start = i
    for a, b in runs:
        sl = slice(cs[a] * chunk, cs[a] * chunk + sum(len(r["status"]) for r in results[a:b]))
        for k in CORE:
            g[k][sl] = np.concatenate([r[k] for r in results[a:b]])
        for k in outputs[a]:
            g[f"outputs/{k}"][sl] = np.concatenate([o[k] for o in outputs[a:b]])
    for a, b in runs:
        g["done"][cs[a]:cs[b - 1] + 1] = True


def read_points(g, idx: np.ndarray, start=False):
    """``(state, solved, status)`` of points ``idx`` (for warm starts); with ``start``
    also their ``start`` codes."""
    idx = np.asarray(idx)
    if idx.size == 0:
        out = (np.zeros((0, g["state"].shape[1])), np.zeros(0), np.zeros(0, np.int32))
        return out + (np.zeros(0, np.int32),) if start else out
    lo, hi = int(idx.min()), int(idx.max()) + 1
    rel = idx - lo
    out = (g["state"][lo:hi][rel], g["solved"][lo:hi][rel], g["status"][lo:hi][rel])
    return out + (g["start"][lo:hi][rel],) if start else out


def open_sweep(path, *, lazy: bool = False):
    """The sweep in the store at ``path`` as an :class:`xarray.Dataset`.

    A grid's variables have one dimension per swept parameter (coordinates: the grid's values,
    in the definition's order); a sample's have a ``point`` dimension with each swept
    parameter as a coordinate along it.  Variables: ``state`` (dim ``state_name``), the solved
    parameter under its own name (e.g. ``gamma``; absent when the model solves none),
    ``eigenvalues`` and ``mode_labels`` (dim ``mode``), ``max_magnitude``, ``residual``,
    ``status`` (codes; ``attrs["status_words"]`` maps them to words), ``iterations``,
    ``gait``, ``start`` and each scalar stride output.  Points of chunks not finished (an
    interrupted sweep) read as NaN with status ``interrupted``; ``attrs["complete"]`` says
    whether every chunk is.  A multilevel grid's store holds its points level by level
    (``grid_index``); they are put back in grid order here.

    ``lazy=True``: nothing of the per-point arrays is read now — every variable (and a
    sample's parameter coordinates) is a :mod:`dask` array over the store's zarr chunks,
    read when computed (``ds.max_magnitude.max().compute()``, ``ds.sel(...).load()``), so a
    store larger than memory opens; the values equal the eager ones.  (Read now: the
    per-chunk ``done`` flags and, for a multilevel grid, its ``grid_index``; the
    ``status_words`` then list every registered status instead of those present.)
    """
    import xarray as xr
    import zarr

    from .._status import all_statuses, status_word

    path = check_path(path)
    if not os.path.isdir(path) or not _is_sweep(path):
        raise ValueError(f"path {path!r} is not a jaxgait sweep store")
    g = zarr.open_group(path, mode="r")
    a = dict(g.attrs)
    d = SweepDefinition.from_json(a["definition"])
    chunk, n = int(a["chunk"]), d.size
    done_c = np.asarray(g["done"][:], bool)
    position = None  # C-order grid index → stored position
    if "grid_index" in g:
        gi = np.asarray(g["grid_index"][:], np.int64)
        position = np.empty_like(gi)
        position[gi] = np.arange(n)
    if lazy:
        import dask.array as da

        done = da.repeat(da.from_array(done_c, chunks=1), chunk)[:n].rechunk(chunk)
    else:
        done = np.repeat(done_c, chunk)[:n]

    def fill_of(name, v):
        if v.dtype.kind in "fc":
            return np.nan
        if name == "status":
            return int(Status.INTERRUPTED)
        return _INT_FILL.get(name, 0)

    def read(name):
        arr = g[name]
        if lazy:
            v = da.from_zarr(arr)
            m = done.reshape((n,) + (1,) * (v.ndim - 1))
            v = da.where(m, v, np.asarray(fill_of(name, v), v.dtype))
        else:
            v = np.asarray(arr[:])
            v[~done] = fill_of(name, v)
        return v if position is None else v[position]

    if d.kind == "grid":
        dims = tuple(d.names)
        coords = {k: np.asarray(ax) for k, ax in zip(d.names, d.axes)}
        shape = d.shape
    else:
        dims, shape = ("point",), (n,)
        coords = {"point": np.arange(n)}
        for k in d.names:
            arr = g[f"params/{k}"]
            coords[k] = ("point", da.from_zarr(arr) if lazy else np.asarray(arr[:]))
    coords["state_name"] = list(a["state_names"])
    coords["mode"] = np.arange(len(a["state_names"]))
    data = {}

    def put(name, v, extra=()):
        data[name] = (dims + extra, v.reshape(shape + v.shape[1:]))

    put("state", read("state"), ("state_name",))
    if a.get("solved_name"):
        put(a["solved_name"] if a["solved_name"] not in dims else "solved", read("solved"))
    put("eigenvalues", read("eigenvalues"), ("mode",))
    put("mode_labels", read("mode_labels"), ("mode",))
    for k in ("max_magnitude", "residual", "status", "iterations", "gait", "start"):
        put(k, read(k))
    for k in a["outputs"]:
        put(k if k not in data and k not in coords else f"output_{k}", read(f"outputs/{k}"))
    if lazy:
        words = {int(i.member): status_word(int(i.member)) for i in all_statuses()}
    else:
        status = read("status")
        words = {int(c): status_word(int(c)) for c in np.unique(status)}
    sizes = np.minimum(chunk, n - chunk * np.arange(len(done_c)))
    attrs = {"definition": a["definition"], "jaxgait_version": a["jaxgait_version"],
             "model": a["model"], "identity": a["identity"], "complete": bool(done_c.all()),
             "points_done": int(sizes[done_c].sum()), "status_words": json.dumps(words),
             "mode_names": json.dumps(a["mode_names"]), "gait_names": json.dumps(a["gait_names"]),
             "start_names": json.dumps(list(START_NAMES))}
    return xr.Dataset(data, coords=coords, attrs=attrs)
