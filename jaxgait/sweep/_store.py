"""The zarr store of a sweep, and reading it back as an :mod:`xarray` Dataset.

Layout (one group; every per-point array is flat over the points in solve order, chunked by
the sweep's chunk size, so one sweep chunk is exactly one zarr chunk of each array):

- ``state (N, n)``, ``solved (N,)``, ``residual (N,)``, ``max_magnitude (N,)`` float64 (NaN:
  not computed); ``eigenvalues (N, n)`` complex128; ``mode_labels (N, n)``, ``status (N,)``
  (fill: ``Status.INTERRUPTED``), ``iterations (N,)``, ``gait (N,)``, ``start (N,)`` int32;
- ``outputs/NAME (N,)``: the model's scalar stride outputs; ``params/NAME (N,)``: the swept
  values of each point (and ``grid_index (N,)`` for a multilevel grid), written when the
  store is created;
- ``done (n_chunks,)`` int32, one zarr chunk per element, written *after* the chunk's arrays:
  0 (or no file) = not done; ``k > 0`` = done, and the chunk wrote the first ``k`` of the
  store's *chunk arrays* (:func:`chunk_arrays`: :data:`CORE`, then ``outputs/NAME`` in the
  order of the root's ``outputs`` attribute) — the arrays its flag vouches for.  A chunk not
  done is ignored on reading and recomputed on resuming.  (zarr's local store writes every
  chunk file to a temporary name and renames it, so each file is whole.)

**Checksums (store format 2).**  Every chunk file of every array ends with the CRC-32C of
its bytes (zarr v3's ``crc32c`` codec, after ``zstd``; the ``done`` flags: crc32c alone), and
every chunk file is written even where it holds only fill values, so a finished chunk has a
file in each array it covers.  So the protocol of a chunk stays: its arrays (each file
checksummed as it is encoded), then its flag.  :func:`verify_sweep` (and :func:`open_sweep`,
and :func:`~jaxgait.sweep.run_sweep` before resuming) checks every chunk flagged done: each
of its files present and each checksum matching (``zarr`` refuses to decode a file whose
checksum fails: a changed byte or a truncated file is never read as values), and, in a store
marked ``complete``, that no flag is missing.  (The checksums are checked on each file's
bytes, nothing decoded: always by ``verify_sweep``, ``run_sweep`` and an eager ``open_sweep``;
by a lazy one for stores up to :data:`VERIFY_BYTES`, or with ``verify=True`` — else a chunk
failing its checksum raises when it is read; the files and flags are always checked.)  A
chunk failing any of these is *damaged*: it is reported by index with the arrays at fault,
its points read as status ``damaged`` (:data:`StoreStatus.DAMAGED`; every value NaN or
fill, never the damaged numbers), and running the same sweep again deletes its files and
flag and computes it again (it is simply not done).  The definition's arrays
(``params/NAME``, ``grid_index``) are checked too; where damaged they are rebuilt from the
definition (which determines them).  What cannot be told apart from an interrupted run: a
``done`` file deleted in a store not yet complete (the chunk is then not done, and
recomputed; nothing wrong is read).

**Metadata digests.**  zarr checksums no ``zarr.json`` (the group's attributes below, each
array's shape, chunks, dtype, fill value and codecs), so the store records digests of its
own: the root attribute ``metadata_digests`` maps each array's and sub-group's
``zarr.json`` (its path in the store) to the SHA-256 of its decoded JSON (keys sorted), and
``"zarr.json"`` to that of the root's attributes other than ``metadata_digests`` itself.
An array's digest is taken as it is created (a stride output's by its first writer, under
the lock); the root's again at each change of the attributes (:func:`_update_attrs`).
:func:`verify_sweep`, :func:`open_sweep` and resuming check every recorded file first and
refuse a store whose metadata changed, is missing or cannot be read
(:class:`DamagedMetadataError`, a ``ValueError`` naming the files: the store's numbers
cannot be trusted to decode; restore the file, or compute the sweep again with
``overwrite``).  A store written before the digests (format 2 without the attribute) is
read and resumed as before, its metadata unchecked.

**Older stores.**  Format 1 (jaxgait before checksums: ``done`` bool, no ``crc32c``, chunks
of fill values not written) is read, unverified, and says so (``attrs["verified"]``; a chunk
that cannot be decoded is still reported damaged); it is not resumed (``ValueError``: use
``overwrite=True``, which computes it again, or another path).  A store of a newer format is
refused.

The root's attributes hold the sweep's definition, the library version, the model, the base
parameters and the solver options (``identity``, a JSON string compared on resuming).
"""
from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import os
import warnings

import numpy as np

from .._status import Status, register_status
from ._define import SweepDefinition

#: the store format written (2: checksummed chunks, ``done`` counts the arrays it covers)
FORMAT = 2
#: the store formats read (1: read unverified, not resumed)
READ_FORMATS = (1, 2)
#: ``open_sweep(path, lazy=True)`` checks every chunk's checksum (reading the whole store)
#: when the store's arrays hold at most this many bytes (uncompressed); above, only that
#: every finished chunk's files and flags are present (``verify=True`` forces the check)
VERIFY_BYTES = 1 << 30


class StartCode(enum.IntEnum):
    """How a sweep point's Newton solve started: the values of a store's ``start`` array (the
    same integers as before this enumeration existed, so stored data is unchanged; the words
    are :data:`START_NAMES`, indexed by the code)."""

    DEFAULT_GUESS = 0  #: the model's default guess (a cold start)
    NEIGHBOUR = 1  #: a converged neighbour's cycle (row order; multilevel: nearest coarser point)
    SECANT = 2  #: the secant from two neighbours (row order)
    COLD_RETRY = 3  #: the warm start failed to converge, then the default guess
    INTERPOLATED = 4  #: interpolated from the coarser level (every corner converged)
    INTERPOLATED_PARTIAL = 5  #: interpolated from the coarser level's converged corners
    CUBIC = 6  #: cubic interpolation from the coarser level (every stencil node converged)
    GAVE_UP = 7  #: warm start failed, not solved again (a corner's default-guess solve failed)

    @property
    def description(self) -> str:
        """The words of :data:`START_NAMES` for this code."""
        return START_NAMES[self.value]


#: how each point's Newton solve started (the ``start`` array), indexed by :class:`StartCode`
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
#: points read per zarr read when checking a store without keeping its values
_BLOCK_POINTS = 1 << 20


class StoreStatus(enum.IntEnum):
    """The status of points a sweep store cannot give back (never stored: given by reading)."""

    DAMAGED = 50  #: the point's chunk in the store is damaged (a file missing, a checksum)


register_status(StoreStatus, {
    StoreStatus.DAMAGED: "damaged: the sweep store's chunk holding this point has a file "
    "missing or failing its checksum (run the same sweep again to compute it again)"})


class DamagedMetadataError(ValueError):
    """A sweep store's metadata (a ``zarr.json``) is missing, cannot be read or differs from
    the digest recorded when it was written (``problems``: file → what is wrong)."""

    def __init__(self, message, problems=None):
        super().__init__(message)
        self.problems = dict(problems or {})


class DamagedStoreWarning(UserWarning):
    """A sweep store holds damaged chunks (``chunks``: their indices)."""

    def __init__(self, message, chunks=()):
        super().__init__(message)
        self.chunks = tuple(chunks)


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

    root = os.path.join(path, "zarr.json")
    if os.path.isfile(root):
        try:
            with open(root, "rb") as fh:
                json.loads(fh.read())
        except (OSError, ValueError) as e:  # a store whose root metadata is damaged
            raise DamagedMetadataError(
                f"the sweep store at {path!r} has damaged metadata: {root} cannot be read "
                f"({type(e).__name__}); restore it, or compute the sweep again (overwrite=True)",
                {root: "cannot be read"}) from None
    try:
        g = zarr.open_group(path, mode="r")
    except Exception:
        return False
    return "jaxgait_sweep" in g.attrs


#: the root attribute holding the digests of the store's metadata (the module's docstring)
DIGESTS = "metadata_digests"


def _digest(doc) -> str:
    """SHA-256 of a decoded JSON document, its keys sorted (whitespace does not count)."""
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _attrs_digest(attrs) -> str:
    """The digest of the root's attributes other than :data:`DIGESTS`."""
    return _digest({k: v for k, v in attrs.items() if k != DIGESTS})


def _node_digest(path, rel) -> str:
    """The digest of the ``zarr.json`` at ``rel`` in the store at ``path`` (``OSError``,
    ``ValueError`` where it cannot be read)."""
    with open(os.path.join(path, *rel.split("/")), "rb") as fh:
        return _digest(json.loads(fh.read()))


def _metadata_files(path) -> list:
    """Every ``zarr.json`` below the root of the store at ``path``, as store paths."""
    out = []
    for r, _, files in os.walk(path):
        if "zarr.json" in files and os.path.abspath(r) != os.path.abspath(path):
            out.append(os.path.relpath(os.path.join(r, "zarr.json"), path).replace(os.sep, "/"))
    return sorted(out)


def _update_attrs(g, changes: dict, new_nodes=()):
    """Change the root's attributes (one write of its ``zarr.json``); where the store records
    metadata digests, add those of the just created ``new_nodes`` (store paths of
    ``zarr.json`` files) and take the root's again."""
    a = {**dict(g.attrs), **changes}
    if DIGESTS in a:
        root = os.fspath(g.store.root)
        digests = dict(a[DIGESTS])
        digests.update({rel: _node_digest(root, rel) for rel in new_nodes})
        digests["zarr.json"] = _attrs_digest(a)
        changes = {**changes, DIGESTS: digests}
    g.attrs.update(changes)


def metadata_problems(path, attrs) -> dict:
    """``{file: problem}`` for the metadata of the store at ``path`` (``attrs``: its root's
    attributes) against its recorded digests: ``"changed since written"``, ``"missing"``,
    ``"cannot be read"``; empty where whole or where no digests are recorded."""
    digests = attrs.get(DIGESTS)
    if digests is None:
        return {}
    bad = {}
    if not isinstance(digests, dict) or digests.get("zarr.json") != _attrs_digest(attrs):
        bad[os.path.join(path, "zarr.json")] = "changed since written (its attributes)"
        digests = digests if isinstance(digests, dict) else {}
    for rel, want in sorted(digests.items()):
        if rel == "zarr.json":
            continue
        f = os.path.join(path, *rel.split("/"))
        try:
            if _node_digest(path, rel) != want:
                bad[f] = "changed since written"
        except FileNotFoundError:
            bad[f] = "missing"
        except (OSError, ValueError) as e:
            bad[f] = f"cannot be read ({type(e).__name__})"
    return bad


def check_metadata(g, path):
    """Refuse (:class:`DamagedMetadataError`) the store ``g`` at ``path`` whose metadata is
    damaged (:func:`metadata_problems`)."""
    bad = metadata_problems(path, dict(g.attrs))
    if bad:
        k = len(bad)
        raise DamagedMetadataError(
            f"the sweep store at {path!r} has damaged metadata ({k} file{'s' * (k != 1)} "
            "not as written: " + "; ".join(f"{f}: {why}" for f, why in bad.items())
            + "); its numbers cannot be trusted to decode: restore the file, or compute the "
            "sweep again (overwrite=True)", bad)


def check_resumable(path, identity: dict):
    """Refuse (``ValueError``) resuming the store at ``path`` (a non-empty directory) for the
    sweep ``identity``: not a jaxgait sweep store, a store of format 1 (before checksums),
    damaged metadata, or a store of another sweep.  **Returns** the group (``r+``)."""
    import zarr

    if not _is_sweep(path):
        raise ValueError(f"path {path!r} exists and is not a jaxgait sweep store (use "
                         "another path, or overwrite=True)")
    g = zarr.open_group(path, mode="r+")
    if _format(g, path) != FORMAT:
        raise ValueError(f"the sweep store at {path!r} was written by an earlier jaxgait "
                         f"(store format {g.attrs['jaxgait_sweep']}, without checksums): "
                         "open_sweep reads it (unverified), but it is not resumed; use "
                         "another path, or overwrite=True (computes it all again)")
    check_metadata(g, path)
    if g.attrs["identity"] != json.dumps(identity, sort_keys=True):
        old = json.loads(g.attrs["identity"])
        diff = sorted(k for k in set(old) | set(identity)
                      if json.dumps(old.get(k), sort_keys=True)
                      != json.dumps(identity.get(k), sort_keys=True))
        raise ValueError(f"the store at {path!r} holds a different sweep (differs in "
                         f"{', '.join(diff)}); use another path, or overwrite=True")
    return g


def _codecs(compress: bool):
    """The bytes-to-bytes codecs of a chunk: zstd (``compress``) then its CRC-32C."""
    from zarr.codecs import Crc32cCodec, ZstdCodec

    return (ZstdCodec(level=0, checksum=False), Crc32cCodec()) if compress else (Crc32cCodec(),)


def _create(g, name, shape, chunks, dtype, compress=True):
    kind = np.dtype(dtype).kind
    fill = _INT_FILL.get(name.split("/")[-1], 0) if kind in "iu" else _FILL[kind]
    return g.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill,
                          compressors=_codecs(compress))


def _w(g, name):
    """Array ``name`` of ``g`` for writing: every chunk file written, fill values or not (a
    finished chunk has a file in each array it covers)."""
    return g[name].with_config({"write_empty_chunks": True})


def chunk_arrays(attrs) -> list:
    """The arrays a chunk writes, in the order its ``done`` count refers to: :data:`CORE`,
    then each stride output in the order of ``attrs["outputs"]``."""
    return list(CORE) + [f"outputs/{k}" for k in attrs["outputs"]]


def _covered(names_out, outputs) -> int:
    """A chunk's ``done`` value: the chunk arrays it wrote (its stride outputs ``outputs``
    among the store's ``names_out``), counted from the first."""
    idx = [list(names_out).index(k) for k in outputs]
    return len(CORE) + (max(idx) + 1 if idx else 0)


def _format(g, path) -> int:
    fmt = g.attrs["jaxgait_sweep"]
    if fmt not in READ_FORMATS:
        raise ValueError(f"the sweep store at {path!r} has format {fmt!r}, written by a newer "
                         f"jaxgait; this one reads formats {', '.join(map(str, READ_FORMATS))}")
    return int(fmt)


def open_for_writing(path, identity: dict, meta: dict, points: np.ndarray, names, chunk: int,
                     n_state: int, overwrite: bool, grid_index=None):
    """Create the store (or open an existing one of the same sweep, to resume).  ``points``:
    in store order; ``grid_index``: each stored point's C-order grid index where the store's
    order is not the grid's (a multilevel grid).  **Returns** the zarr group.  A store of
    format 1 (before checksums) is not resumed (``ValueError``)."""
    import zarr

    ident = json.dumps(identity, sort_keys=True)
    if os.path.isdir(path) and os.listdir(path) and not overwrite:
        return check_resumable(path, identity)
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
        _create(g, f"params/{name}", (n,), (chunk,), "float64")
        _w(g, f"params/{name}")[:] = points[:, j]
    _create(g, "done", (n_chunks,), (1,), "int32", compress=False)
    if grid_index is not None:
        _create(g, "grid_index", (n,), (chunk,), "int64")
        _w(g, "grid_index")[:] = grid_index
    attrs = {"jaxgait_sweep": FORMAT, "identity": ident, "chunk": chunk,
             "n_chunks": n_chunks, "outputs": [], "complete": False, **meta}
    digests = {rel: _node_digest(path, rel) for rel in _metadata_files(path)}
    g.attrs.update({**attrs, DIGESTS: {**digests, "zarr.json": _attrs_digest(attrs)}})
    return g


def reopen(path):
    """The store's group opened afresh for writing (its attributes as now on disk)."""
    import zarr

    return zarr.open_group(path, mode="r+")


def _new_output_nodes(g, new) -> list:
    """The ``zarr.json`` files that creating the stride outputs ``new`` writes: each array's,
    and the ``outputs`` group's where it is not yet recorded."""
    have = dict(g.attrs).get(DIGESTS, {})
    return ([] if "outputs/zarr.json" in have else ["outputs/zarr.json"]) + [
        f"outputs/{k}/zarr.json" for k in new]


def mark_complete(path):
    """The store at ``path`` marked ``complete`` (every chunk done)."""
    _update_attrs(reopen(path), {"complete": True})


def write_chunk(g, c: int, chunk: int, res: dict, outputs: dict, lock=None):
    """Write chunk ``c``'s arrays, then mark it done (last: the number of chunk arrays it
    wrote, :func:`chunk_arrays`).

    The first chunk to produce a stride output creates its array and lists it in the root's
    ``outputs`` attribute; with writers in several processes (Dask) that happens under
    ``lock`` (a context manager held by one writer at a time) on the group opened afresh.
    """
    sl = slice(c * chunk, c * chunk + len(res["status"]))
    names = list(g.attrs["outputs"])
    new = [k for k in outputs if k not in names]
    if new:
        with lock if lock is not None else contextlib.nullcontext():
            if lock is not None:
                g = reopen(g.store)
            names = list(g.attrs["outputs"])
            new = [k for k in outputs if k not in names]
            n = g["status"].shape[0]
            nodes = _new_output_nodes(g, new)
            for k in new:
                _create(g, f"outputs/{k}", (n,), (chunk,), "float64")
            if new:
                names = names + new
                _update_attrs(g, {"outputs": names}, nodes)
    for k in CORE:
        _w(g, k)[sl] = res[k]
    for k, v in outputs.items():
        _w(g, f"outputs/{k}")[sl] = v
    _w(g, "done")[c] = _covered(names, outputs)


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
        nodes = _new_output_nodes(g, new)
        for k in new:
            _create(g, f"outputs/{k}", (n,), (chunk,), "float64")
        _update_attrs(g, {"outputs": list(g.attrs["outputs"]) + new}, nodes)
    names = list(g.attrs["outputs"])
    runs, start = [], 0
    for i in range(1, len(cs) + 1):
        if i == len(cs) or cs[i] != cs[i - 1] + 1:
            runs.append((start, i))
            start = i
    for a, b in runs:
        sl = slice(cs[a] * chunk, cs[a] * chunk + sum(len(r["status"]) for r in results[a:b]))
        for k in CORE:
            _w(g, k)[sl] = np.concatenate([r[k] for r in results[a:b]])
        for k in outputs[a]:
            _w(g, f"outputs/{k}")[sl] = np.concatenate([o[k] for o in outputs[a:b]])
    done = _w(g, "done")
    for a, b in runs:
        done[cs[a]:cs[b - 1] + 1] = np.array([_covered(names, o) for o in outputs[a:b]],
                                             np.int32)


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


# -- checking a store ------------------------------------------------------------------------
def _reason(e) -> str:
    text = str(e)
    if "checksum" in text.lower():
        return "checksum mismatch"
    return f"unreadable ({type(e).__name__}: {text[:80]})"


def _runs(mask) -> list:
    """The contiguous runs ``[lo, hi)`` of True in ``mask``."""
    idx = np.flatnonzero(mask)
    if not idx.size:
        return []
    br = np.flatnonzero(np.diff(idx) > 1)
    return list(zip(np.r_[idx[0], idx[br + 1]].tolist(),
                    np.r_[idx[br] + 1, idx[-1] + 1].tolist()))


def _read_runs(arr, chunk: int, runs, out=None) -> dict:
    """Read the chunks ``runs`` (``[lo, hi)`` chunk indices) of ``arr`` (into ``out`` where
    given), a block of them at a time; a block that cannot be read is bisected down to its
    chunks.  **Returns** ``{chunk: why}`` for the chunks that cannot be read."""
    n = arr.shape[0]
    bad = {}

    def read(lo, hi):
        sl = slice(lo * chunk, min(n, hi * chunk))
        try:
            v = arr[sl]
        except Exception as e:  # (KeyboardInterrupt is not one: still interruptible)
            if hi - lo == 1:
                bad[lo] = _reason(e)
                return
            read(lo, (lo + hi) // 2)
            read((lo + hi) // 2, hi)
            return
        if out is not None:
            out[sl] = v

    step = max(1, _BLOCK_POINTS // (chunk * max(1, int(np.prod(arr.shape[1:])))))
    for lo, hi in runs:
        for b in range(lo, hi, step):
            read(b, min(hi, b + step))
    return bad


def _chunk_files(path, arr, n_chunks: int) -> dict:
    """``{chunk: file}`` for the chunks of ``arr`` (one zarr chunk along its first axis each)
    whose file exists in the local store at ``path``."""
    root = os.path.join(path, *arr.path.split("/"))
    tail = (0,) * (arr.ndim - 1)
    keys = {arr.metadata.encode_chunk_key((c,) + tail): c for c in range(n_chunks)}
    found = {}
    for r, _, files in os.walk(root):
        for f in files:
            full = os.path.join(r, f)
            c = keys.get(os.path.relpath(full, root).replace(os.sep, "/"))
            if c is not None:
                found[c] = full
    return found


def _members(g) -> dict:
    """Every array of the store by its path (one listing: each ``g[name]`` reads its
    metadata again)."""
    return {k: v for k, v in g.members(max_depth=None) if hasattr(v, "dtype")}


def _nbytes(g, m) -> int:
    """The bytes of the store's arrays (``m``: :func:`_members`), uncompressed."""
    return int(sum(int(np.prod(m[k].shape)) * m[k].dtype.itemsize
                   for k in chunk_arrays(g.attrs) + ["done"]))


@dataclasses.dataclass(frozen=True, eq=False)
class StoreReport:
    """What checking a sweep store found (:func:`verify_sweep`, :func:`open_sweep`).

    - ``path``, ``format`` (the store format: 1 before checksums, 2), ``chunk`` (points per
      chunk), ``points`` (of the sweep);
    - ``flags``: per chunk, its ``done`` value as read (0: not done; ``k > 0``: done,
      vouching for its first ``k`` chunk arrays; −1: the flag cannot be read);
    - ``damaged``: chunk index → its problems, one ``"ARRAY: PROBLEM"`` each (``"state:
      file missing"``, ``"max_magnitude: checksum mismatch"``, ``"done: flag checksum
      mismatch"``, ``"done: flag missing (the store is marked complete)"``), for each chunk
      flagged done (or whose flag is lost) that fails a check;
    - ``arrays``: the definition's arrays that fail a check (``params/NAME``, ``grid_index``
      → their problems; they are rebuilt from the definition);
    - ``checksums``: whether every finished chunk's checksums were checked (False: its files
      and flags only).

    ``done`` (per chunk: flagged and not damaged), ``intact``, :meth:`lines` (in words) and
    :meth:`summary` (JSON) are derived from these.
    """

    path: str
    format: int
    chunk: int
    points: int
    flags: np.ndarray
    damaged: dict
    arrays: dict
    checksums: bool

    @property
    def n_chunks(self) -> int:
        return len(self.flags)

    @property
    def done(self) -> np.ndarray:
        """Per chunk: done and not damaged (its points are data)."""
        ok = self.flags > 0
        ok[list(self.damaged)] = False
        return ok

    @property
    def sizes(self) -> np.ndarray:
        """Points per chunk."""
        return np.minimum(self.chunk, self.points - self.chunk * np.arange(self.n_chunks))

    @property
    def intact(self) -> bool:
        """Nothing damaged, and every check made (format 2, checksums read)."""
        return (self.format == FORMAT and self.checksums and not self.damaged
                and not self.arrays)

    def damage_words(self, limit: int = 4) -> str:
        """The damage in one line (the first ``limit`` chunks named)."""
        k = len(self.damaged)
        items = [f"chunk {c}: {', '.join(p)}" for c, p in sorted(self.damaged.items())]
        items += [f"{name}: {', '.join(p)}" for name, p in self.arrays.items()]
        more = f"; and {len(items) - limit} more" if len(items) > limit else ""
        head = (f"{k} damaged chunk{'s' * (k != 1)}" if k else "no damaged chunk")
        if self.arrays:
            m = len(self.arrays)
            head += f", {m} damaged definition array{'s' * (m != 1)}"
        return f"the sweep store at {self.path!r} has {head} ({'; '.join(items[:limit])}{more})"

    def verified_words(self) -> str:
        """What was checked, in words (``open_sweep``'s ``attrs["verified"]``)."""
        if self.format < FORMAT:
            return (f"no: a format-{self.format} store (written before checksums): its files "
                    "and checksums cannot be checked, only chunks that cannot be decoded are "
                    "found")
        if self.checksums:
            return "yes: every finished chunk's files present and checksums matching"
        return ("files and flags only: the chunks' checksums were not read (a lazy open "
                f"reads them for stores up to {VERIFY_BYTES / 2 ** 30:g} GiB, or with "
                "verify=True); a chunk failing its checksum raises when read")

    def lines(self) -> list:
        """The report in words, one line each (``jaxgait sweep --verify``)."""
        done = int(self.done.sum())
        lost = np.zeros(self.n_chunks, bool)
        lost[list(self.damaged)] = True
        todo = int(np.sum((self.flags == 0) & ~lost))
        out = [f"sweep store {self.path} (format {self.format}): {self.points} points in "
               f"{self.n_chunks} chunks of {self.chunk}"]
        rest = (f"; {todo} chunk{'s' * (todo != 1)} not computed yet (run the same sweep "
                "again to finish it)") if todo else ""
        if self.format < FORMAT:
            out.append(f"cannot be verified: written by an earlier jaxgait, before checksums "
                       f"(format {self.format}); {done} of {self.n_chunks} chunks done"
                       + (f", {len(self.damaged)} of them cannot be decoded"
                          if self.damaged else "") + rest)
        elif not self.damaged and not self.arrays:
            what = ("every file present and every checksum matching" if self.checksums else
                    "every file and flag present (checksums not read)")
            out.append(f"{'intact' if self.checksums else 'not damaged'}: {done} of "
                       f"{self.n_chunks} chunks done, {what}{rest}")
            return out
        if self.damaged:
            k = len(self.damaged)
            out.append(f"damaged: {k} chunk{'s' * (k != 1)}, whose points are not data "
                       f"(run the same sweep again to compute {'them' if k > 1 else 'it'} "
                       "again):")
            for c, probs in sorted(self.damaged.items()):
                lo, hi = c * self.chunk, min(self.points, (c + 1) * self.chunk) - 1
                out.append(f"  chunk {c} (stored points {lo}–{hi}): {'; '.join(probs)}")
        for name, probs in self.arrays.items():
            out.append(f"damaged: {name} (the definition's; running the same sweep again "
                       f"rebuilds it): {'; '.join(probs)}")
        if self.format == FORMAT:
            out.append(f"good: {done} of {self.n_chunks} chunks done, every file present and "
                       f"every checksum matching{rest}")
        return out

    def summary(self) -> dict:
        """The report as JSON-able values (``jaxgait sweep --verify --json``)."""
        return {"store": self.path, "format": self.format, "points": self.points,
                "chunks": self.n_chunks, "chunk_size": self.chunk,
                "chunks_done": int(self.done.sum()), "intact": self.intact,
                "checksums_verified": self.checksums and self.format == FORMAT,
                "damaged_chunks": {str(c): list(p) for c, p in sorted(self.damaged.items())},
                "damaged_arrays": {k: list(p) for k, p in self.arrays.items()}}


def _crc_problem(f):
    """``"checksum mismatch"`` where the chunk file ``f`` does not end with the CRC-32C of
    the rest of its bytes (as zarr's ``crc32c`` codec writes it, little-endian), else None:
    checked on the raw bytes, nothing decoded."""
    import google_crc32c  # (the crc32c codec's own dependency, installed with zarr)

    with open(f, "rb") as fh:
        data = fh.read()
    if len(data) < 4 or google_crc32c.value(data[:-4]) != int.from_bytes(data[-4:], "little"):
        return "checksum mismatch"
    return None


def _check_chunks(path, arr, chunk: int, need, checksums: bool, out=None, files=None) -> dict:
    """The chunks ``need`` (bool per chunk) of ``arr``: **returns** ``{chunk: problem}`` —
    ``"file missing"`` and, with ``checksums``, ``"checksum mismatch"`` where the array ends
    in a ``crc32c`` codec (format 2: every chunk has a file); where it does not (format 1),
    with ``checksums``, chunks that cannot be decoded.  The chunks found whole are read into
    ``out`` where given (``files``: :func:`_chunk_files`, if known)."""
    from zarr.codecs import Crc32cCodec

    crc = isinstance(arr.metadata.codecs[-1], Crc32cCodec)
    bad = {}
    if crc:
        files = _chunk_files(path, arr, len(need)) if files is None else files
        for c in np.flatnonzero(need):
            f = files.get(int(c))
            why = "file missing" if f is None else _crc_problem(f) if checksums else None
            if why:
                bad[int(c)] = why
    if out is not None or (checksums and not crc):
        whole = np.array(need, bool)
        whole[list(bad)] = False
        bad.update(_read_runs(arr, chunk, _runs(whole), out))
    return bad


def _scan(g, path, checksums: bool, keep: bool = False, m=None):
    """Check the store ``g`` at ``path``: every ``done`` flag read (its checksum checked);
    for each chunk flagged done, the file of each array it covers present (format 2) and,
    with ``checksums``, its CRC-32C matching; the definition's arrays likewise
    (``grid_index`` always read).  ``m``: the store's arrays (:func:`_members`).
    **Returns** ``(StoreReport, values)``: ``values`` (with ``keep``) every array as read
    (fill values where not done or damaged), and ``grid_index`` always."""
    a = dict(g.attrs)
    fmt = _format(g, path)
    if m is None:  # (open_sweep checks before listing the arrays)
        if fmt == FORMAT:
            check_metadata(g, path)
        m = _members(g)
    chunk, n = int(a["chunk"]), int(m["status"].shape[0])
    n_chunks = int(m["done"].shape[0])
    damaged: dict = {}

    def bad(c, what):
        damaged.setdefault(int(c), []).append(what)

    files = _chunk_files(path, m["done"], n_chunks)  # a flag's file missing: not done
    present = np.zeros(n_chunks, bool)
    present[list(files)] = True
    raw = np.zeros(n_chunks, m["done"].dtype)
    lost = _check_chunks(path, m["done"], 1, present, True, raw, files)
    flags = raw.astype(np.int64)
    for c, why in sorted(lost.items()):
        flags[c] = -1
        bad(c, f"done: flag {why}")
    if a.get("complete"):
        for c in np.flatnonzero(flags == 0):
            bad(c, "done: flag missing (the store is marked complete)")
    names = chunk_arrays(a)
    if fmt < FORMAT:
        covers = np.where(flags > 0, len(names), 0)
    else:
        covers = np.where(flags > 0, flags, 0)
        for c in np.flatnonzero(flags > len(names)):
            bad(c, f"done: vouches for {flags[c]} arrays, the store lists {len(names)}")
    values = {}
    for j, name in enumerate(names):
        arr = m[name]
        out = np.full(arr.shape, arr.fill_value, arr.dtype) if keep else None
        for c, why in sorted(_check_chunks(path, arr, chunk, covers > j, checksums,
                                           out).items()):
            bad(c, f"{name}: {why}")
        if keep:
            values[name] = out
    arrays = {}
    d = SweepDefinition.from_json(a["definition"])
    for name in [f"params/{k}" for k in d.names] + (["grid_index"] if "grid_index" in m
                                                       else []):
        arr = m[name]
        out = (np.full(arr.shape, arr.fill_value, arr.dtype) if keep or name == "grid_index"
               else None)
        probs = [f"chunk {c}: {why}" for c, why in sorted(_check_chunks(
            path, arr, chunk, np.ones(n_chunks, bool), checksums, out).items())]
        if out is not None:
            values[name] = out
        if probs:
            arrays[name] = tuple(probs)
    report = StoreReport(path, fmt, chunk, n, flags, {c: tuple(p) for c, p in damaged.items()},
                         arrays, bool(checksums) and fmt >= FORMAT)
    return report, values


def _is_store(path):
    path = check_path(path)
    if not os.path.isdir(path) or not _is_sweep(path):
        raise ValueError(f"path {path!r} is not a jaxgait sweep store")
    return path


def verify_sweep(path) -> StoreReport:
    """Check the sweep store at ``path`` without computing anything: every chunk flagged done
    has each of its files present and each checksum matching (every chunk file is read), no
    flag is missing in a store marked complete, the definition's arrays are whole.

    **Arguments:** ``path``: the store (``ValueError`` if it is not a jaxgait sweep store, or
    of a newer format).

    **Returns** a :class:`StoreReport`: ``report.intact``, ``report.damaged`` (chunk index →
    problems), ``report.lines()`` in words, ``report.summary()`` as JSON.  A format-1 store
    (before checksums) is never ``intact``: only chunks that cannot be decoded are found.
    A store whose metadata (a ``zarr.json``) is damaged raises :class:`DamagedMetadataError`
    naming the files (its chunks cannot be trusted to decode, so they are not checked).
    """
    import zarr

    path = _is_store(path)
    return _scan(zarr.open_group(path, mode="r"), path, checksums=True)[0]


def check_for_resuming(g, path) -> StoreReport:
    """:func:`verify_sweep` on the store being resumed (every finished chunk read)."""
    return _scan(g, path, checksums=True)[0]


def reset_unfinished(g, path, report: StoreReport, points, names, grid_index=None):
    """Before resuming: every chunk not ``report.done`` (not done, or damaged) made unwritten
    — the store marked incomplete, then its flag's file deleted, then its files in every
    chunk array — so that it is simply not done; a damaged definition array written again
    from ``points`` (store order; ``names``: the swept parameters) and ``grid_index``."""
    keep = report.done
    if not keep.all() and g.attrs.get("complete"):
        _update_attrs(g, {"complete": False})
    n_chunks = len(keep)
    m = _members(g)
    for name in ["done"] + chunk_arrays(g.attrs):
        for c, f in sorted(_chunk_files(path, m[name], n_chunks).items()):
            if not keep[c]:
                os.remove(f)
    for j, name in enumerate(names):
        if f"params/{name}" in report.arrays:
            for f in _chunk_files(path, m[f"params/{name}"], n_chunks).values():
                os.remove(f)  # (a damaged last chunk would be read to write it part-way)
            _w(g, f"params/{name}")[:] = points[:, j]
    if "grid_index" in report.arrays and grid_index is not None:
        for f in _chunk_files(path, m["grid_index"], n_chunks).values():
            os.remove(f)
        _w(g, "grid_index")[:] = grid_index


class _Masked:
    """A zarr array as :func:`dask.array.from_array` reads it: the chunks not done read as
    their fill values (``state`` per chunk: 0 read, 1 not done → ``fills[0]``, 2 damaged →
    ``fills[1]``) without touching their files."""

    def __init__(self, arr, chunk, state, fills):
        self.arr, self.chunk, self.state, self.fills = arr, chunk, state, fills
        self.shape, self.dtype, self.ndim = tuple(arr.shape), np.dtype(arr.dtype), arr.ndim

    def __getitem__(self, key):
        key = key if isinstance(key, tuple) else (key,)
        key = key + (slice(None),) * (self.ndim - len(key))
        lo, hi, _ = key[0].indices(self.shape[0])
        rest = key[1:]
        tail = np.empty((0,) + self.shape[1:])[(slice(None),) + rest].shape[1:]
        if hi <= lo:
            return np.empty((0,) + tail, self.dtype)
        c0, c1 = lo // self.chunk, (hi - 1) // self.chunk + 1
        if not self.state[c0:c1].any():
            return np.asarray(self.arr[key])
        parts = []
        for c in range(c0, c1):
            a, b = max(lo, c * self.chunk), min(hi, (c + 1) * self.chunk)
            s = self.state[c]
            parts.append(np.asarray(self.arr[(slice(a, b),) + rest]) if s == 0 else
                         np.full((b - a,) + tail, self.fills[s - 1], self.dtype))
        return np.concatenate(parts)


def open_sweep(path, *, lazy: bool = False, verify: bool | None = None):
    """The sweep in the store at ``path`` as an :class:`xarray.Dataset`, checked first.

    A grid's variables have one dimension per swept parameter (coordinates: the grid's values,
    in the definition's order); a sample's have a ``point`` dimension with each swept
    parameter as a coordinate along it.  Variables: ``state`` (dim ``state_name``), the solved
    parameter under its own name (e.g. ``gamma``; absent when the model solves none),
    ``eigenvalues`` and ``mode_labels`` (dim ``mode``), ``max_magnitude``, ``residual``,
    ``status`` (codes; ``attrs["status_words"]`` maps them to words), ``iterations``,
    ``gait``, ``start`` and each scalar stride output.  Points of chunks not finished (an
    interrupted sweep) read as NaN with status ``interrupted``; ``attrs["complete"]`` says
    whether every chunk is (and none damaged).  A multilevel grid's store holds its points
    level by level (``grid_index``); they are put back in grid order here.

    **Checked** (the module's docstring; :func:`verify_sweep` does it alone): every chunk
    flagged done must have each of its files present and each checksum matching.  A
    *damaged* chunk's points read as status ``damaged`` (:data:`StoreStatus.DAMAGED`), every
    value NaN or fill — never the damaged numbers — and a :class:`DamagedStoreWarning` names
    the chunks; ``attrs["damaged_chunks"]`` (JSON: chunk index → its problems, ``"state: file
    missing"``…), ``attrs["damaged_arrays"]`` (the definition's arrays, rebuilt from the
    definition) and ``attrs["verified"]`` (what was checked, in words) say so.  Running the
    same sweep again computes the damaged chunks again.  A store of format 1 (before
    checksums) is read unverified (``attrs["verified"]`` says so).  A store whose metadata
    (a ``zarr.json``: its attributes, an array's shape, dtype, codecs) differs from the
    digests recorded when it was written is refused: :class:`DamagedMetadataError` (a
    ``ValueError``) naming the files.

    **Arguments:**

    - ``lazy=True``: nothing of the per-point arrays is kept now — every variable (and a
      sample's parameter coordinates) is a :mod:`dask` array over the store's zarr chunks,
      read when computed (``ds.max_magnitude.max().compute()``, ``ds.sel(...).load()``), so a
      store larger than memory opens; the values equal the eager ones.  (Read now: the
      per-chunk ``done`` flags and, for a multilevel grid, its ``grid_index``; the
      ``status_words`` then list every registered status instead of those present.)
    - ``verify`` (with ``lazy=True``): ``True`` reads every finished chunk now to check its
      checksums; ``None`` (default) does so when the store's arrays hold at most
      :data:`VERIFY_BYTES` (1 GiB, uncompressed), else checks that its files and flags are
      present only (``attrs["verified"]`` says which) — a chunk failing its checksum then
      raises when read, it is never read as values; ``False``: files and flags only.  Read
      eagerly (``lazy=False``) every finished chunk is decoded, so checked, anyway.
    """
    import xarray as xr
    import zarr

    path = _is_store(path)
    if verify not in (None, True, False):
        raise ValueError(f"verify must be True, False or None (the default), got {verify!r}")
    if verify is False and not lazy:
        raise ValueError("verify=False goes with lazy=True (read eagerly, every finished chunk "
                         "is decoded, so its checksum checked, anyway)")
    g = zarr.open_group(path, mode="r")
    if _format(g, path) == FORMAT:
        check_metadata(g, path)
    a = dict(g.attrs)
    d = SweepDefinition.from_json(a["definition"])
    m = _members(g)
    checksums = (not lazy) or (verify if verify is not None else _nbytes(g, m) <= VERIFY_BYTES)
    report, values = _scan(g, path, checksums, keep=not lazy, m=m)
    if report.damaged or report.arrays:
        what = (f"their {int(report.sizes[list(report.damaged)].sum())} points read as "
                "'damaged'; run the same sweep again to compute them again"
                if report.damaged else "rebuilt from the definition")
        warnings.warn(DamagedStoreWarning(f"{report.damage_words()}: {what}",
                                          sorted(report.damaged)), stacklevel=2)
    read = _Reader(path, m, report, values, _grid_position(m, values, report, d, a), lazy,
                   d.size)
    data, coords = _variables(d, a, m, report, values, read, lazy)
    return xr.Dataset(data, coords=coords, attrs=_dataset_attrs(a, report, read, lazy))


def _grid_position(m, values, report, d, a):
    """A multilevel grid's stored position of each C-order grid index (None: the store
    holds the points in the definition's order)."""
    if "grid_index" not in m:
        return None
    gi = values["grid_index"].astype(np.int64)
    if "grid_index" in report.arrays:  # rebuilt from the definition, which fixes it
        from ._levels import level_order

        gi = level_order(d.shape, json.loads(a["identity"])["coarse"])[0]
    position = np.empty_like(gi)
    position[gi] = np.arange(d.size)
    return position


def _fills(name, dtype):
    """The values of a point not done and of a damaged one, in array ``name``."""
    if np.dtype(dtype).kind in "fc":
        return np.nan, np.nan
    if name == "status":
        return int(Status.INTERRUPTED), int(StoreStatus.DAMAGED)
    fill = _INT_FILL.get(name, 0)
    return fill, fill


class _Reader:
    """An array of the store as ``open_sweep`` gives it: the points not done and the damaged
    ones as their fill values, lazily (a dask array over :class:`_Masked`) or from the
    ``values`` read, in grid order (``position``)."""

    def __init__(self, path, m, report, values, position, lazy, n):
        self.path, self.m, self.values, self.position, self.lazy = (path, m, values, position,
                                                                    lazy)
        self.chunk = report.chunk
        # per chunk: 0 data, 1 not done, 2 damaged
        self.state = np.where(report.done, 0, 1).astype(np.int8)
        self.state[list(report.damaged)] = 2
        self.point_state = np.repeat(self.state, report.chunk)[:n]

    def __call__(self, name):
        arr = self.m[name]
        fills = _fills(name.split("/")[-1], arr.dtype)
        if self.lazy:
            import dask.array as da

            token = hashlib.sha1(f"{os.path.abspath(self.path)}|{name}|".encode()
                                 + self.state.tobytes()).hexdigest()[:16]
            v = da.from_array(_Masked(arr, self.chunk, self.state, fills), chunks=arr.chunks,
                              name=f"sweep-{name.replace('/', '-')}-{token}",
                              meta=np.empty((0,) * arr.ndim, arr.dtype))
        else:
            v = self.values[name]
            v[self.point_state == 1] = fills[0]
            v[self.point_state == 2] = fills[1]
        return v if self.position is None else v[self.position]


def _variables(d, a, m, report, values, read, lazy):
    """``(data, coords)`` of the Dataset: a grid's variables over its swept parameters, a
    sample's over ``point`` (its parameters as coordinates)."""
    if d.kind == "grid":
        dims = tuple(d.names)
        coords = {k: np.asarray(ax) for k, ax in zip(d.names, d.axes)}
        shape = d.shape
    else:
        dims, shape = ("point",), (d.size,)
        coords = {"point": np.arange(d.size)}
        pts = d.points() if report.arrays else None
        for j, k in enumerate(d.names):
            name = f"params/{k}"
            if name in report.arrays:  # rebuilt from the definition (store order = its order)
                v = pts[:, j]
            else:
                v = _from_zarr(m[name]) if lazy else values[name]
            coords[k] = ("point", v)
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
    return data, coords


def _from_zarr(arr):
    import dask.array as da

    return da.from_zarr(arr)


def _dataset_attrs(a, report, read, lazy) -> dict:
    """The Dataset's attributes (the store's, and what reading it found)."""
    from .._status import all_statuses, status_word

    if lazy:
        words = {int(i.member): status_word(int(i.member)) for i in all_statuses()}
    else:
        status = read("status")
        words = {int(c): status_word(int(c)) for c in np.unique(status)}
    done = report.done
    return {"definition": a["definition"], "jaxgait_version": a["jaxgait_version"],
            "model": a["model"], "identity": a["identity"], "complete": bool(done.all()),
            "points_done": int(report.sizes[done].sum()), "status_words": json.dumps(words),
            "mode_names": json.dumps(a["mode_names"]), "gait_names": json.dumps(a["gait_names"]),
            "start_names": json.dumps(list(START_NAMES)), "verified": report.verified_words(),
            "damaged_chunks": json.dumps(report.summary()["damaged_chunks"]),
            "damaged_arrays": json.dumps(report.summary()["damaged_arrays"])}
