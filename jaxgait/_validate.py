"""Checks of a request at the API boundary, shared by the front doors and the command line.

Each check raises, before any work, ``TypeError`` (not numbers, not the kind of object
expected) or ``ValueError`` (NaN or infinity, a value outside its range, a shape that does not
match, a path that cannot be written, a size that would not fit in memory), with a one-line
message that names the argument; the command line turns them into its usage errors (one line,
exit 2).  Values that are JAX tracers (inside ``jit`` or ``vmap``) are checked for their shape
only: their values are not known yet.
"""
from __future__ import annotations

import numbers
import os
import tempfile

import jax
import numpy as np

__all__ = ["is_traced", "real", "positive_int", "batch_size", "broadcast_params", "pinned",
           "model_params", "cycle_inputs", "writable_dir", "writable_files",
           "npz_json", "available_memory", "fits_in_memory", "format_bytes"]


# ------------------------------------------------------------------ numbers
def is_traced(value) -> bool:
    """Whether ``value`` (or a leaf of it) is a JAX tracer (its values unknown)."""
    import jax

    return any(isinstance(a, jax.core.Tracer) for a in jax.tree.leaves(value))


def _what(value) -> str:
    text = " ".join(repr(value).split())
    return f"{type(value).__name__} {text[:40] + '…' if len(text) > 40 else text}"


def real(name: str, value, *, finite: bool = True, ndim: tuple | None = None):
    """``value`` as a float64 array of real numbers (a tracer: unchanged).

    **Arguments:** ``name``: the argument, for the messages; ``finite``: refuse NaN and
    infinities; ``ndim``: the allowed numbers of dimensions (default any).

    **Returns** the array.  ``TypeError`` for strings, complex numbers or other objects,
    ``ValueError`` for a ragged sequence, a wrong number of dimensions or (``finite``) a
    NaN or an infinity.
    """
    if is_traced(value):
        if ndim is not None and np.ndim(value) not in ndim:
            raise ValueError(f"{name} must have {_dims(ndim)}, got shape {np.shape(value)}")
        return value
    if value is None or isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a number or an array of numbers, got {_what(value)}")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or a regular array of numbers, got "
                         f"{_what(value)}") from None
    if a.dtype.kind not in "biuf":
        kind = "complex numbers" if a.dtype.kind == "c" else f"{a.dtype} values"
        raise TypeError(f"{name} must be real numbers, got {kind} ({_what(value)})")
    a = a.astype(np.float64)
    if ndim is not None and a.ndim not in ndim:
        raise ValueError(f"{name} must have {_dims(ndim)}, got shape {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)] if a.ndim else a
        raise ValueError(f"{name} must be finite, got {np.ravel(bad)[:3].tolist()}"
                         f"{' …' if np.size(bad) > 3 else ''}")
    return a


def _dims(ndim):
    words = {0: "a scalar", 1: "a 1-D array", 2: "a 2-D array"}
    return " or ".join(words.get(d, f"{d} dimensions") for d in ndim)


# ------------------------------------------------------------------ a model's inputs
def positive_int(name: str, v) -> int:
    """``v`` as an ``int``; ``ValueError`` naming ``name`` unless a positive integer (not a bool)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or int(v) < 1:
        raise ValueError(f"{name} must be a positive integer, got {v!r}")
    return int(v)


def batch_size(params) -> int | None:
    """Leading batch length of a parameter pytree (``None``: unbatched).  Leaves must be
    scalars or 1-D arrays of one common length."""
    sizes = set()
    for a in jax.tree.leaves(params):
        nd = np.ndim(a)
        if nd > 1:
            raise ValueError(f"params must be unbatched or have one leading batch axis; a field "
                             f"has shape {np.shape(a)}")
        if nd == 1:
            sizes.add(np.shape(a)[0])
    if len(sizes) > 1:
        raise ValueError(f"params fields have different batch lengths {sorted(sizes)}")
    if 0 in sizes:
        raise ValueError("params fields must not be empty arrays")
    return sizes.pop() if sizes else None


def broadcast_params(params, n: int):
    """A batch of ``n`` parameter sets: every leaf of ``params`` as float64 broadcast to
    ``(n,)`` (read-only views; a leaf already ``(n,)`` is kept)."""
    return jax.tree.map(lambda a: np.broadcast_to(np.asarray(a, np.float64), (n,)), params)


def pinned(model, value, *, batch: bool = True):
    """The pinned coordinate's value (``pinned_value``) of ``model``: real, finite, a scalar
    (or, with ``batch``, a non-empty 1-D array) inside ``model.pinned_range``; ``None``
    stays ``None``.  A tracer is checked for its shape only.  **Returns** the array."""
    if value is None:
        return None
    if model.pinned is None:
        raise ValueError(f"{type(model).__name__} has no pinned coordinate; pinned_value must "
                         "be None")
    name = model.pinned_name  # (the pinned_value of find_cycle, theta_ct of the runner's)
    a = real(name, value, finite=False, ndim=(0, 1) if batch else (0,))
    if is_traced(a):
        return a
    if a.size == 0:
        raise ValueError(f"{name} must not be empty")
    lo, hi = model.pinned_range
    if not np.all((a > lo) & (a < hi)):  # NaN too
        raise ValueError(f"{name} must lie in ({lo:g}, {hi:g}); got "
                         f"{np.ravel(a)[:5].tolist()}")
    return a


def model_params(model, params, name: str = "params"):
    """``model.validate(params)``, after checking that ``params`` is a pytree of numbers with
    the model's parameters (``TypeError`` naming ``name`` otherwise, instead of an
    ``AttributeError`` from deep inside).  **Returns** the validated parameters."""
    from jaxgait.gait import GaitModel

    if not isinstance(model, GaitModel):
        raise ValueError(f"model must be a GaitModel, got {type(model).__name__}")
    kind = f"{type(model).__name__}'s parameters ({', '.join(model.param_names)})"
    if params is None or isinstance(params, (str, bytes)):
        raise TypeError(f"{name} must be {kind}, got {_what(params)}")
    try:
        out = model.validate(params)
        for p in model.param_names:
            model.get_param(out, p)
    except (AttributeError, KeyError, TypeError, IndexError) as e:
        raise TypeError(f"{name} must be {kind}, got {_what(params)} "
                        f"({' '.join(str(e).split())})") from None
    import jax

    for path, leaf in jax.tree_util.tree_flatten_with_path(out)[0]:
        dtype = getattr(leaf, "dtype", None)
        if dtype is None and not isinstance(leaf, (str, bytes)):
            try:
                dtype = np.asarray(leaf).dtype
            except (TypeError, ValueError):
                pass
        if dtype is None or np.dtype(dtype).kind not in "biuf":
            raise TypeError(f"{name}{jax.tree_util.keystr(path)} must be real numbers, got "
                            f"{_what(leaf)}")
    return out


def cycle_inputs(model, params, pinned_value=None, guess=None, solved_guess=None):
    """The optional inputs of a cycle solve (``find_cycle``), checked together: each real and
    finite, the pinned value in range, ``guess`` ``(n,)`` or ``(B, n)``, ``solved_guess`` a
    scalar or ``(B,)``, and a batch of guesses only for a batch of problems (``params`` or
    ``pinned_value`` with the same batch ``B``): a batched guess for one parameter set does
    not silently become a batch.  ``params``: validated (:func:`model_params`).

    **Returns** ``(pinned_value, guess, solved_guess)`` as arrays (``None`` stays ``None``).
    """
    pv = pinned(model, pinned_value)
    problems = {}
    bp = batch_size(params)
    if bp is not None:
        problems["params"] = bp
    if pv is not None and np.ndim(pv) == 1:
        problems["pinned_value"] = np.shape(pv)[0]
    n = model.state_size
    g = None
    if guess is not None:
        g = real("guess", guess, ndim=(1, 2))
        if np.shape(g)[-1] != n:
            raise ValueError(f"guess must have shape ({n},) or (B, {n}) "
                             f"({', '.join(model.state_names)}), got {np.shape(g)}")
    sg = None
    if solved_guess is not None:
        if model.solved is None:
            raise ValueError(f"{type(model).__name__} solves no parameter; solved_guess must "
                             "be None")
        sg = real(f"{model.solved}_guess", solved_guess, ndim=(0, 1))
    for what, a in (("guess", g), ("solved_guess", sg)):
        if a is None or np.ndim(a) != (2 if what == "guess" else 1):
            continue
        b = np.shape(a)[0]
        if not problems and b != 1:
            raise ValueError(f"{what} holds a batch of {b} but params and pinned_value are one "
                             f"problem; to solve {b} problems give params (or pinned_value) "
                             f"with a leading batch axis of {b} (or give one {what})")
        if problems and b not in (1, *problems.values()):
            given = ", ".join(f"{k} {v}" for k, v in problems.items())
            raise ValueError(f"{what} holds a batch of {b}, the problems' batch is {given}")
    return pv, g, sg


# ------------------------------------------------------------------ output paths
def _probe(directory: str) -> str | None:
    """``None`` if a file can be created (and removed) in ``directory``, else why not: the
    only sure test (``os.access`` says yes to root on a read-only or virtual file system)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".jaxgait-probe-", dir=directory)
    except OSError as e:
        return e.strerror or str(e)
    os.close(fd)
    os.remove(tmp)
    return None


def _can_write_in(directory: str, name: str, path: str, shown: str = "") -> None:
    """``ValueError`` naming ``name`` unless a file can be created in ``directory``."""
    why = _probe(directory)
    if why is not None:
        raise ValueError(f"{name} {path}: cannot write in the directory{shown} ({why})")


def _parent(path: str, name: str) -> str:
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ValueError(f"{name} {path}: the directory {parent} does not exist")
    _can_write_in(parent, name, path, f" {parent}")
    return parent


def writable_dir(path, name: str = "path") -> str:
    """An output directory (e.g. a zarr store): an existing directory files can be created in,
    or a new one whose parent exists and is writable.  **Returns** the path as a string;
    ``ValueError`` otherwise (a file there, a parent missing or read-only)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{name} must be a file-system path, got {_what(path)}")
    path = os.fspath(path)
    if not path:
        raise ValueError(f"{name} must not be empty")
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise ValueError(f"{name} {path}: exists and is not a directory")
        _can_write_in(path, name, path)
        return path
    _parent(path, name)
    try:  # the parent takes files; does it take this directory?
        os.mkdir(path)
        os.rmdir(path)
    except OSError as e:
        raise ValueError(f"{name} {path}: cannot create the directory ({e.strerror})") \
            from None
    return path


def writable_files(base, suffixes=("",), name: str = "path") -> str:
    """Output files ``base + suffix`` for each suffix (written, or replaced through a
    temporary file beside them): the parent directory exists and takes new files, and none
    of them is a directory.  **Returns** ``base`` as a string; ``ValueError`` otherwise."""
    if not isinstance(base, (str, os.PathLike)):
        raise TypeError(f"{name} must be a file-system path, got {_what(base)}")
    base = os.fspath(base)
    if not base or base.endswith(os.sep):
        raise ValueError(f"{name} {base!r}: give a file name")
    _parent(base, name)
    for s in suffixes:
        if os.path.isdir(base + s):
            raise ValueError(f"{name} {base}: {base + s} is a directory; give a file name")
        if os.path.exists(base + s) and not os.access(base + s, os.W_OK):
            raise ValueError(f"{name} {base}: {base + s} exists and is not writable")
    return base


def npz_json(path, name: str = "path") -> str:
    """A result saved as ``BASE.npz`` + ``BASE.json`` (``path`` with or without ``.npz``):
    :func:`writable_files` on both.  **Returns** ``BASE``."""
    if isinstance(path, (str, os.PathLike)):
        path = os.fspath(path)
        path = path[:-4] if path.endswith(".npz") else path
    return writable_files(path, (".npz", ".json"), name)


# ------------------------------------------------------------------ memory
def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now (Linux ``MemAvailable``; else the
    physical memory), or ``None`` where it cannot be told."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(n: float) -> str:
    """``1.2 TiB``, ``74.5 GiB``, ``512 B``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def fits_in_memory(nbytes: float, what: str, hint: str = "", verb: str = "needs"):
    """Refuse (``ValueError``, with the numbers: "``what`` ``verb`` about … of memory, more
    than the … available; ``hint``") work whose arrays would need ``nbytes`` bytes, more than
    the memory available now (:func:`available_memory`)."""
    avail = available_memory()
    if avail is not None and nbytes > avail:
        raise ValueError(f"{what} {verb} about {format_bytes(nbytes)} of memory, more than the "
                         f"{format_bytes(avail)} available{'; ' + hint if hint else ''}")
