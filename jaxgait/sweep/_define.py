"""Sweep definitions: a grid over named parameters, a Latin hypercube or a random sample.

A definition is a small frozen value (JSON round trip: :meth:`SweepDefinition.to_json` /
:meth:`SweepDefinition.from_json`); its points are a deterministic function of it (samples
from ``numpy.random.default_rng(seed)``), so a sweep started again from the same definition
computes the same points in the same order.
"""
from __future__ import annotations

import dataclasses
import json
import math
import numbers

import numpy as np

from .. import _validate

KINDS = ("grid", "latin_hypercube", "random")


@dataclasses.dataclass(frozen=True)
class SweepDefinition:
    """What a sweep varies.

    - ``kind``: ``"grid"`` (every combination of ``axes``, the first axis slowest),
      ``"latin_hypercube"`` or ``"random"`` (``n`` points in the box ``bounds``, ``seed``);
    - ``names``: the swept parameters, in order (model parameters or the model's pinned
      coordinate, e.g. ``"theta_ct"``);
    - ``axes``: grid values per name; ``bounds``: ``(low, high)`` per name for samples.
    """

    kind: str
    names: tuple
    axes: tuple = ()
    bounds: tuple = ()
    n: int = 0
    seed: int = 0

    @property
    def shape(self) -> tuple:
        """Grid shape ``(len(axis), …)``, or ``(n,)`` for samples."""
        if self.kind == "grid":
            return tuple(len(a) for a in self.axes)
        return (self.n,)

    @property
    def size(self) -> int:
        return math.prod(self.shape)  # (exact: np.prod wraps around past 2**63)

    def points(self) -> np.ndarray:
        """``(size, len(names))`` parameter values, in solve order (C order for a grid);
        ``ValueError`` (with the numbers) where they would not fit in the memory available."""
        d = len(self.names)
        _validate.fits_in_memory(16 * self.size * d, f"the {self.size:,} points of this "
                                 f"{self.kind.replace('_', ' ')}", "define fewer points",
                                 verb="need")
        if self.kind == "grid":
            mesh = np.meshgrid(*[np.asarray(a, np.float64) for a in self.axes], indexing="ij")
            return np.stack([m.ravel() for m in mesh], axis=1)
        rng = np.random.default_rng(self.seed)
        if self.kind == "latin_hypercube":
            u = (np.stack([rng.permutation(self.n) for _ in range(d)], axis=1)
                 + rng.random((self.n, d))) / self.n
        else:
            u = rng.random((self.n, d))
        lo = np.array([b[0] for b in self.bounds])
        hi = np.array([b[1] for b in self.bounds])
        return lo + u * (hi - lo)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "SweepDefinition":
        d = json.loads(text)
        return cls(kind=d["kind"], names=tuple(d["names"]),
                   axes=tuple(tuple(a) for a in d["axes"]),
                   bounds=tuple(tuple(b) for b in d["bounds"]), n=d["n"], seed=d["seed"])


def _named(args, kwargs, what):
    items = dict(args[0]) if args else {}
    if len(args) > 1:
        raise TypeError(f"{what} takes one mapping or keyword arguments")
    dup = set(items) & set(kwargs)
    if dup:
        raise ValueError(f"parameter {sorted(dup)[0]!r} given twice")
    items.update(kwargs)
    if not items:
        raise ValueError(f"{what} needs at least one parameter")
    return items


def grid(*mapping, **axes) -> SweepDefinition:
    """A grid: ``grid(K_hip=np.linspace(0.05, 0.5, 20), theta_ct=np.linspace(0.3, 0.7, 20))``
    (or one mapping ``{name: values}``).  The first axis is the slowest in the solve order
    (and the one a warm-started grid steps along)."""
    items = _named(mapping, axes, "grid")
    out = []
    for name, values in items.items():
        try:
            a = np.asarray(values, np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"grid axis {name!r} must be numbers, got {values!r:.60}") from None
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"grid axis {name!r} must be a non-empty 1-D array of values, got "
                             f"shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"grid axis {name!r} must be finite")
        if len(np.unique(a)) != a.size:
            raise ValueError(f"grid axis {name!r} has repeated values")
        out.append(tuple(float(v) for v in a))
    return SweepDefinition("grid", tuple(items), axes=tuple(out))


def _sample(kind, n, seed, items):
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"the number of points must be a positive integer, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    bounds = []
    for name, b in items.items():
        try:
            lo, hi = (float(v) for v in b)
        except (TypeError, ValueError):
            raise ValueError(f"range of {name!r} must be (low, high), got {b!r:.60}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"range of {name!r} must be finite with low < high, got "
                             f"({lo:g}, {hi:g})")
        bounds.append((lo, hi))
    return SweepDefinition(kind, tuple(items), bounds=tuple(bounds), n=int(n), seed=int(seed))


def latin_hypercube(n: int, *mapping, seed: int = 0, **bounds) -> SweepDefinition:
    """``n`` points of a Latin hypercube in the box ``name=(low, high)``: each parameter's
    range cut into ``n`` equal bins, one point in each."""
    return _sample("latin_hypercube", n, seed, _named(mapping, bounds, "latin_hypercube"))


def random_sample(n: int, *mapping, seed: int = 0, **bounds) -> SweepDefinition:
    """``n`` uniform random points in the box ``name=(low, high)``."""
    return _sample("random", n, seed, _named(mapping, bounds, "random_sample"))
