"""Lowered programs kept on disk, so that a warm process skips tracing and lowering.

JAX's persistent compilation cache (:func:`jaxgait.enable_compile_cache`) stores XLA's
*compiled* executables, keyed on the lowered program: a later process still traces and lowers
every program before it can look one up — for the work queue's three programs of a running
biped that is ~13 s of a warm `jaxgait cycle`'s ~15 s (issue 27, item 3).  This module keeps
the lowered programs too: the first process serialises each one with :mod:`jax.export` next to
the compilation cache (``<cache dir>/jaxgait-exports``); a later process reads it back, wraps it
in a one-operation program (``jax.jit(exported.call)``, which traces in milliseconds) and
compiles that — the same StableHLO, so XLA's cache is hit and the results are those of the
first process, bit for bit.

A stored program is found by a key over everything that determines it: the program's name,
lane count, the model's and the solver options' ``repr`` (a model whose ``repr`` names an
object address, e.g. a lambda, is never stored), the compiler options, the input structure and
shapes, the versions of jax, jaxlib, equinox and numpy, and a digest of jaxgait's own source
files (an edited library never meets a stale program).  Each file carries the SHA-256 of its
content and is checked when read: a damaged or unreadable file is reported (a warning), removed
and the program traced again, so damage costs time, never a wrong result.  Writes are atomic
(a temporary file renamed), so two processes filling the store at once do not corrupt it.

The store is on exactly when the persistent compilation cache is (a directory set with
``jax_compilation_cache_dir``) and ``JAXGAIT_NO_EXPORT_CACHE`` is unset or empty.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import pickle
import tempfile
import threading
import types
import warnings

import jax
import numpy as np

#: the file format; a file of another version is ignored (and replaced)
FORMAT = 1
_MAGIC = b"jaxgait-export\n"


def store_dir() -> str | None:
    """The directory of the stored programs, or ``None`` when the store is off."""
    if os.environ.get("JAXGAIT_NO_EXPORT_CACHE"):
        return None
    cache = jax.config.jax_compilation_cache_dir
    return os.path.join(cache, "jaxgait-exports") if cache else None


@functools.cache
def _library_digest() -> str:
    """SHA-256 over jaxgait's source files and the versions of what its programs are built
    from."""
    h = hashlib.sha256()
    for dist in ("jax", "jaxlib", "equinox", "numpy"):
        try:
            h.update(f"{dist}={importlib.metadata.version(dist)};".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{dist}=?;".encode())
    import continuation  # the continuation layer's programs are stored too (its correctors)

    for root in (os.path.dirname(os.path.abspath(__file__)),
                 os.path.dirname(os.path.abspath(continuation.__file__))):
        h.update(os.path.basename(root).encode())
        for base, dirs, files in os.walk(root):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if name.endswith(".py"):
                    path = os.path.join(base, name)
                    h.update(os.path.relpath(path, root).encode())
                    with open(path, "rb") as f:
                        h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


#: modules whose classes and functions may key a stored program: jaxgait's and the
#: continuation layer's, whose sources the key's digest covers.  A model defined elsewhere (a user's file, a notebook cell) is traced in
#: every process: its class could be edited under the same name, and the key would not see
#: it.  (The tests add their toy models' module here, in the subprocess that checks the store.)
STORABLE_MODULES = ["jaxgait", "continuation"]


def _storable(module) -> bool:
    return isinstance(module, str) and any(module == m or module.startswith(m + ".")
                                           for m in STORABLE_MODULES)


def model_part(model):
    """What identifies ``model``'s programs in a key — its class (module and name), its pytree
    structure (static fields included) and the bytes of its array fields — or ``None`` if its
    class is not defined in one of :data:`STORABLE_MODULES`."""
    cls = type(model)
    if not _storable(cls.__module__):
        return None
    leaves, tdef = jax.tree.flatten(model)
    arrays = tuple((np.shape(a), str(np.result_type(a)),
                    hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest())
                   for a in leaves)
    return (f"{cls.__module__}.{cls.__qualname__}", str(tdef), arrays)


_UNSTORABLE = object()


def model_key(model):
    """``model_part(model)``, or a marker that keeps :func:`compile_program` from storing."""
    part = model_part(model)
    return _UNSTORABLE if part is None else part


def callable_key(fn):
    """What identifies a callable that a program traces, for a key: ``None`` for ``None``; a
    module-level function of :data:`STORABLE_MODULES` by its module and qualified name; an
    object of a class defined there by its :func:`model_part` (class, structure, array bytes);
    anything else (a lambda, a closure, a user's function) a marker that keeps
    :func:`compile_program` from storing — its code could change under the same name."""
    if fn is None:
        return None
    if isinstance(fn, types.FunctionType):
        if not _storable(fn.__module__) or "<" in fn.__qualname__:
            return _UNSTORABLE
        return f"{fn.__module__}.{fn.__qualname__}"
    if not _storable(type(fn).__module__):
        return _UNSTORABLE
    try:
        return model_part(fn)
    except Exception:  # noqa: BLE001 - not a pytree of arrays: its repr, if it names no address
        text = repr(fn)
        return _UNSTORABLE if " at 0x" in text else (type(fn).__qualname__, text)


class StoredJit:
    """``jax.jit(fn, compiler_options=...)`` whose programs go through :func:`compile_program`:
    one compiled program per argument structure and shapes, stored under ``key_parts`` (plus
    the structure and shapes).  Python scalars among the arguments are passed as NumPy
    scalars (float64, int64, bool), as ``jit`` passes them in float64 mode."""

    def __init__(self, fn, compiler_options=None, key_parts=None):
        self._fn, self._options, self._parts = fn, compiler_options, key_parts
        self._programs = {}

    def __call__(self, *args):
        leaves, in_def = jax.tree.flatten(args)
        leaves = [np.asarray(a) if isinstance(a, (bool, int, float)) else a for a in leaves]
        args = jax.tree.unflatten(in_def, leaves)
        sig = (in_def, _avals(leaves))
        program = self._programs.get(sig)
        if program is None:
            program = self._programs[sig] = compile_program(self._fn, args, self._options,
                                                            self._parts)
        return program(*args)


def program_key(*parts) -> str | None:
    """The store key of a program determined by ``parts`` (strings, numbers, tuples, objects
    whose ``repr`` is their content), or ``None`` if a part's ``repr`` names an address."""
    text = repr(parts)
    if " at 0x" in text or "object at" in text:
        return None
    return hashlib.sha256((_library_digest() + text).encode()).hexdigest()[:40]


def _avals(leaves):
    return tuple((tuple(np.shape(a)), str(np.asarray(a).dtype if not hasattr(a, "dtype")
                                           else a.dtype)) for a in leaves)


class _FlatProgram:
    """A compiled program of flat leaves, called with the original pytrees."""

    def __init__(self, compiled, in_def, out_def):
        self._compiled, self._in_def, self._out_def = compiled, in_def, out_def

    def __call__(self, *args):
        leaves, in_def = jax.tree.flatten(args)
        if in_def != self._in_def:
            raise ValueError(f"arguments of structure {in_def}, compiled for {self._in_def}")
        return jax.tree.unflatten(self._out_def, self._compiled(*leaves))


def _read(path):
    """(exported, out_def) from ``path``, ``None`` if absent; a damaged file warns, is removed
    and gives ``None``."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        return None
    try:
        head, digest, payload = data[: len(_MAGIC)], data[len(_MAGIC): len(_MAGIC) + 64], \
            data[len(_MAGIC) + 64:]
        if head != _MAGIC or hashlib.sha256(payload).hexdigest().encode() != digest:
            raise ValueError("its checksum does not match its content")
        record = pickle.loads(payload)
        if record.get("format") != FORMAT:
            raise ValueError(f"format {record.get('format')!r}, not {FORMAT}")
        exported = jax.export.deserialize(bytearray(record["exported"]))
        out_def = jax.tree.structure(pickle.loads(record["out_skeleton"]))
        return exported, out_def
    except Exception as e:  # noqa: BLE001 - any damage: trace again
        warnings.warn(f"jaxgait: ignoring the stored program {os.path.basename(path)} ({e}); "
                      "tracing it again", RuntimeWarning, stacklevel=3)
        try:
            os.remove(path)
        except OSError:
            pass
        return None


def _write(path, exported, out_def):
    skeleton = jax.tree.unflatten(out_def, [0] * out_def.num_leaves)
    try:
        payload = pickle.dumps({"format": FORMAT, "exported": bytes(exported.serialize()),
                                "out_skeleton": pickle.dumps(skeleton)})
    except Exception:  # noqa: BLE001 - an output structure that does not pickle: not stored
        return
    data = _MAGIC + hashlib.sha256(payload).hexdigest().encode() + payload
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as e:
        warnings.warn(f"jaxgait: could not store a lowered program in {os.path.dirname(path)} "
                      f"({e})", RuntimeWarning, stacklevel=3)


def compile_program(fn, example, compiler_options=None, key_parts=None):
    """``jax.jit(fn).lower(*example).compile(compiler_options=...)``, through the store.

    ``fn`` takes and returns pytrees; ``example``: a tuple of arguments (arrays or
    ``ShapeDtypeStruct`` s); ``key_parts``: what determines ``fn`` besides the shapes (see
    :func:`program_key`; ``None``: never stored).  Returns a callable taking the same pytrees.
    With the store off (or an unstorable key) this is plain ``jax.jit`` compilation.
    """
    directory = store_dir()
    in_leaves, in_def = jax.tree.flatten(tuple(example))
    key = None
    if directory is not None and key_parts is not None and not any(
            p is _UNSTORABLE for p in key_parts):
        key = program_key(tuple(key_parts), str(in_def), _avals(in_leaves),
                          tuple(sorted((compiler_options or {}).items())))
    if key is None:
        with _TRACING:
            lowered = jax.jit(fn).lower(*example)
        return lowered.compile(compiler_options=compiler_options)
    path = os.path.join(directory, key + ".bin")
    specs = [jax.ShapeDtypeStruct(np.shape(a), a.dtype) for a in in_leaves]
    found = _read(path)
    if found is None:
        box = {}

        def flat(*leaves):
            out = fn(*jax.tree.unflatten(in_def, leaves))
            leaves_out, box["out_def"] = jax.tree.flatten(out)
            return leaves_out

        with _TRACING:
            try:
                exported = jax.export.export(jax.jit(flat))(*specs)
            except Exception:  # noqa: BLE001 - e.g. a host callback: not exportable
                lowered = jax.jit(fn).lower(*example)
                exported = None
        if exported is None:  # not stored
            return lowered.compile(compiler_options=compiler_options)
        out_def = box["out_def"]
        _write(path, exported, out_def)
    else:
        exported, out_def = found
    compiled = jax.jit(exported.call).lower(*specs).compile(compiler_options=compiler_options)
    return _FlatProgram(compiled, in_def, out_def)


#: held while a new program is traced and lowered, not while XLA compiles it, nor while a
#: stored one is read back (those load side by side).  Tracing and lowering are Python,
#: under the GIL: programs traced in threads side by side (the work queue's prefetch,
#: :func:`jaxgait.gait._queue._prefetch`) only take turns at the GIL and all finish late,
#: so that none can start compiling early.  Measured on a first solve of the default biped
#: (2 cores): its three programs traced side by side finished tracing 9.6, 11.4 and 14.0 s
#: after they started, against 2.8, 2.9 and 3.8 s each alone.  One at a time, the first
#: compiles (XLA releases the GIL) while the next is traced.  Reentrant: a trace may itself
#: compile a program through here.
_TRACING = threading.RLock()
