"""Result containers (:class:`SpecialPoint`, :class:`Branch`), file round trip and plotting."""
from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, Callable

import numpy as np

_FORMAT = "continuation.Branch/1"


@dataclasses.dataclass(frozen=True, eq=False)
class SpecialPoint:
    """A located special point on a branch.

    **Arguments / fields:**

    - `kind`: ``"fold"``, ``"branch_point"``, ``"flip"``, ``"neimark_sacker"`` or the name of a
      user test function.
    - `p`: parameter value at the located point.
    - `u`: state at the located point, shape ``(n,)``.
    - `index`: the special point lies on the branch between points ``index`` and ``index + 1``
      (it is not inserted into the branch arrays).
    - `test_value`: value of the test function at the located point.
    - `extras`: the ``extras_fn`` output at the located point (``None`` without ``extras_fn``).
    - `tangent`: unit tangent ``(du, dp)`` at the located point, shape ``(n + 1,)``.
    - `bracket`: arclength width of the final sign-change bracket; the true zero of the test
      function lies within ``bracket`` (in arclength) of the located point, which itself solves
      ``F = 0`` to the corrector tolerance.
    """

    kind: str
    p: float
    u: np.ndarray
    index: int
    test_value: float
    extras: Any = None
    tangent: np.ndarray | None = None
    bracket: float = 0.0


@dataclasses.dataclass(frozen=True, eq=False)
class Branch:
    """A traced solution branch of ``F(u, p) = 0``.

    **Fields:**

    - `u`: states, shape ``(N, n)``.
    - `p`: parameter values, shape ``(N,)``.
    - `tangents`: unit tangents ``(du, dp)``, shape ``(N, n + 1)``, consistently oriented along the
      branch (``t[k] . t[k+1] > 0``).
    - `ds`: arclength step that produced each point, shape ``(N,)`` (``0`` for the start point).
    - `newton_iterations`: corrector iterations for each point, shape ``(N,)``.
    - `extras`: ``extras_fn`` outputs stacked along a leading axis of length ``N`` (same pytree
      structure as one ``extras_fn`` output), or ``None``.
    - `test_values`: ``{name: (N,) array}`` of every monitored test function (``"fold"`` is the
      ``p``-component of the tangent).
    - `special_points`: list of :class:`SpecialPoint`, in branch order.
    - `stop_reason`: one of ``"p_max"``, ``"p_min"``, ``"max_steps"``, ``"corrector_failed"``,
      ``"left_domain"``, ``"interrupted"``, ``"initial_correction_failed"`` (batched runs only).
    - `message`: human-readable detail on the stop.
    """

    u: np.ndarray
    p: np.ndarray
    tangents: np.ndarray
    ds: np.ndarray
    newton_iterations: np.ndarray
    extras: Any
    test_values: dict
    special_points: list
    stop_reason: str
    message: str = ""

    def __len__(self) -> int:
        return int(self.p.shape[0])

    @property
    def x(self) -> np.ndarray:
        """The points as ``(u, p)`` rows, shape ``(N, n + 1)``."""
        return np.concatenate([self.u, self.p[:, None]], axis=1)

    def special(self, kind: str) -> list:
        """**Returns:** the special points of the given `kind`, in branch order."""
        return [sp for sp in self.special_points if sp.kind == kind]

    def save(self, path: str | os.PathLike) -> None:
        """Write the branch to one ``.npz`` file (arrays) with embedded JSON metadata.

        **Arguments:**

        - `path`: file name, used exactly as given.

        The round trip through :meth:`load` is exact.  ``extras`` may be ``None``, an array or
        nested ``dict``/``list``/``tuple`` of arrays (string keys).
        """
        arrays: dict[str, np.ndarray] = {
            "u": self.u,
            "p": self.p,
            "tangents": self.tangents,
            "ds": self.ds,
            "newton_iterations": self.newton_iterations,
        }
        meta = {
            "format": _FORMAT,
            "stop_reason": self.stop_reason,
            "message": self.message,
            "extras": _encode(self.extras, arrays),
            "test_values": _encode(dict(self.test_values), arrays),
            "special_points": [
                {
                    "kind": sp.kind,
                    "p": _encode(np.float64(sp.p), arrays),
                    "u": _encode(sp.u, arrays),
                    "index": int(sp.index),
                    "test_value": _encode(np.float64(sp.test_value), arrays),
                    "extras": _encode(sp.extras, arrays),
                    "tangent": _encode(sp.tangent, arrays),
                    "bracket": _encode(np.float64(sp.bracket), arrays),
                }
                for sp in self.special_points
            ],
        }
        arrays["__meta__"] = np.array(json.dumps(meta))
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Branch":
        """Read a branch written by :meth:`save`.

        **Arguments:**

        - `path`: the file name.

        **Returns:** the :class:`Branch`.
        """
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays.pop("__meta__")))
        if meta.get("format") != _FORMAT:
            raise ValueError(f"path {path!s} is not a continuation.Branch file")
        sps = [
            SpecialPoint(
                kind=m["kind"],
                p=float(_decode(m["p"], arrays)),
                u=_decode(m["u"], arrays),
                index=int(m["index"]),
                test_value=float(_decode(m["test_value"], arrays)),
                extras=_decode(m["extras"], arrays),
                tangent=_decode(m["tangent"], arrays),
                bracket=float(_decode(m["bracket"], arrays)),
            )
            for m in meta["special_points"]
        ]
        return cls(
            u=arrays["u"],
            p=arrays["p"],
            tangents=arrays["tangents"],
            ds=arrays["ds"],
            newton_iterations=arrays["newton_iterations"],
            extras=_decode(meta["extras"], arrays),
            test_values=_decode(meta["test_values"], arrays),
            special_points=sps,
            stop_reason=meta["stop_reason"],
            message=meta["message"],
        )


def _encode(tree: Any, arrays: dict) -> Any:
    if tree is None:
        return {"t": "none"}
    if isinstance(tree, dict):
        for k in tree:
            if not isinstance(k, str):
                raise ValueError(f"Branch.save: extras dict keys must be str, got {k!r}")
        return {"t": "dict", "items": [[k, _encode(v, arrays)] for k, v in tree.items()]}
    if isinstance(tree, (list, tuple)) and not hasattr(tree, "_fields"):
        return {"t": type(tree).__name__, "items": [_encode(v, arrays) for v in tree]}
    arr = np.asarray(tree)
    if arr.dtype == object:
        raise ValueError(f"Branch.save: cannot store a leaf of type {type(tree).__name__}")
    name = f"leaf_{len(arrays)}"
    arrays[name] = arr
    return {"t": "array", "name": name}


def _decode(spec: Any, arrays: dict) -> Any:
    t = spec["t"]
    if t == "none":
        return None
    if t == "dict":
        return {k: _decode(v, arrays) for k, v in spec["items"]}
    if t == "list":
        return [_decode(v, arrays) for v in spec["items"]]
    if t == "tuple":
        return tuple(_decode(v, arrays) for v in spec["items"])
    return arrays[spec["name"]]


def plot_branch(
    branch: Branch,
    y: int | Callable[[np.ndarray, float], float] = 0,
    ax=None,
    *,
    label: str | None = None,
    annotate: bool = True,
    **plot_kwargs,
):
    """Plot a branch in the ``(p, y)`` plane with markers at the special points.

    **Arguments:**

    - `branch`: the :class:`Branch`.
    - `y`: what to plot against ``p``: an index into ``u`` (default ``0``) or a callable
      ``y(u, p) -> float`` applied to each point (and to each special point).
    - `ax`: a matplotlib ``Axes``; a new figure is made if ``None``.
    - `label`: legend label of the branch line.
    - `annotate`: write each special point's kind next to its marker.
    - `plot_kwargs`: passed to ``ax.plot`` for the branch line.

    **Returns:** the ``Axes``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    if callable(y):
        ys = np.array([float(y(u, p)) for u, p in zip(branch.u, branch.p)])
        sp_y = [float(y(sp.u, sp.p)) for sp in branch.special_points]
        ylabel = getattr(y, "__name__", "y")
    else:
        index = int(y)
        ys = branch.u[:, index]
        sp_y = [float(sp.u[index]) for sp in branch.special_points]
        ylabel = f"u[{index}]"
    (line,) = ax.plot(branch.p, ys, label=label, **plot_kwargs)
    markers = {"fold": "o", "branch_point": "s", "flip": "^", "neimark_sacker": "D"}
    for sp, yv in zip(branch.special_points, sp_y):
        ax.plot([sp.p], [yv], linestyle="none", marker=markers.get(sp.kind, "*"), color="k")
        if annotate:
            ax.annotate(sp.kind, (sp.p, yv), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel("p")
    ax.set_ylabel(ylabel)
    return ax
