"""The registry of models by name: the built-ins, those registered by a call, and those of
installed packages through the ``jaxgait.models`` entry-point group (loaded lazily, once)."""
from __future__ import annotations

import threading
import warnings

from ._spec import ModelSpec

#: the model the command line uses when none is named
DEFAULT_MODEL = "running"

#: the entry-point group third-party models register under
ENTRY_POINT_GROUP = "jaxgait.models"

_MODELS: dict[str, ModelSpec] = {}
_LOCK = threading.RLock()
_LOADED = {"builtins": False, "entry_points": False}


def register_model(spec: ModelSpec, *, replace: bool = False) -> ModelSpec:
    """Register ``spec`` under ``spec.name``; **returns** it.  A second model of the same
    name is refused (``ValueError``) unless ``replace=True``."""
    if not isinstance(spec, ModelSpec):
        raise TypeError(f"register_model expects a ModelSpec, got {type(spec).__name__}")
    with _LOCK:
        old = _MODELS.get(spec.name)
        if old is not None and old is not spec and not replace:
            raise ValueError(f"a model named {spec.name!r} is registered already "
                             "(replace=True to replace it)")
        _MODELS[spec.name] = spec
    return spec


def _load_builtins():
    if _LOADED["builtins"]:
        return
    _LOADED["builtins"] = True
    from ._running import SPEC as running
    from ._slip import SPEC as slip
    from ._walking import SPEC as walking

    for spec in (running, walking, slip):
        _MODELS.setdefault(spec.name, spec)


def _from_entry_point(ep) -> ModelSpec:
    obj = ep.load()
    if not isinstance(obj, ModelSpec) and callable(obj):
        obj = obj()
    if not isinstance(obj, ModelSpec):
        raise TypeError(f"entry point {ep.name!r} ({ep.value}) of group {ENTRY_POINT_GROUP!r} "
                        f"gives {type(obj).__name__}, not a ModelSpec (or a zero-argument "
                        "callable returning one)")
    return obj


def _load_entry_points():
    if _LOADED["entry_points"]:
        return
    _LOADED["entry_points"] = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        # a broken or clashing third-party model is left out with a warning: the others
        # (the built-ins first) stay usable
        try:
            spec = _from_entry_point(ep)
        except Exception as e:  # noqa: BLE001 - any failure of a third party's import
            warnings.warn(f"{ENTRY_POINT_GROUP} entry point {ep.name!r} ({ep.value}) could "
                          f"not be loaded and is left out: {type(e).__name__}: {e}",
                          RuntimeWarning, stacklevel=3)
            continue
        if spec.name in _MODELS and _MODELS[spec.name] is not spec:
            warnings.warn(f"{ENTRY_POINT_GROUP} entry point {ep.name!r} ({ep.value}) "
                          f"registers a model named {spec.name!r}, which is registered "
                          "already; it is left out", RuntimeWarning, stacklevel=3)
            continue
        _MODELS[spec.name] = spec


def _load():
    with _LOCK:
        _load_builtins()
        _load_entry_points()


def model_names() -> tuple[str, ...]:
    """The registered models' names: the default first, then in registration order."""
    _load()
    names = list(_MODELS)
    if DEFAULT_MODEL in names:
        names.remove(DEFAULT_MODEL)
        names.insert(0, DEFAULT_MODEL)
    return tuple(names)


def get_model(name: str) -> ModelSpec:
    """The :class:`ModelSpec` registered as ``name``; ``ValueError`` listing the registered
    names otherwise."""
    _load()
    try:
        return _MODELS[name]
    except KeyError:
        raise ValueError(f"model must be one of {', '.join(model_names())}, got "
                         f"{name!r}") from None
