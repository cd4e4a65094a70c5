"""Input validation for the public entry points (``ValueError`` naming the argument)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def finite_float(name: str, value: Any) -> float:
    """Return ``value`` as a finite Python float, or raise ``ValueError`` naming ``name``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be a finite real number, got {out!r}")
    return out


def positive_float(name: str, value: Any) -> float:
    """Return ``value`` as a float in (0, inf), or raise ``ValueError``."""
    out = finite_float(name, value)
    if out <= 0.0:
        raise ValueError(f"{name} must be > 0 (allowed range: 0 < {name} < inf), got {out!r}")
    return out


def positive_int(name: str, value: Any) -> int:
    """Return ``value`` as an int >= 1, or raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def bound(name: str, value: Any) -> float:
    """A parameter bound: a real number, ``inf`` allowed, ``nan`` not."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number (inf allowed), got {value!r}") from None
    if math.isnan(out):
        raise ValueError(f"{name} must be a real number (inf allowed), got nan")
    return out


def bounds(p_min: Any, p_max: Any, p0: float,
           names=("p_min", "p_max", "p0")) -> tuple[float, float]:
    """Check ``p_min < p_max`` and ``p_min <= p0 <= p_max``."""
    lo = bound(names[0], p_min)
    hi = bound(names[1], p_max)
    if not lo < hi:
        raise ValueError(
            f"{names[0]} must be < {names[1]}, got {names[0]}={lo!r}, {names[1]}={hi!r}"
        )
    if not lo <= p0 <= hi:
        raise ValueError(
            f"{names[2]} must lie in [{names[0]}, {names[1]}] = [{lo!r}, {hi!r}], got {p0!r}"
        )
    return lo, hi


def direction(value: Any, name: str = "direction") -> int:
    """``+1`` or ``-1``."""
    if isinstance(value, bool) or value not in (1, -1):
        raise ValueError(f"{name} must be +1 or -1, got {value!r}")
    return int(value)


def vector(name: str, value: Any) -> np.ndarray:
    """A finite, non-empty 1-D float64 array."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1 or arr.shape[0] < 1:
        raise ValueError(
            f"{name} must be a non-empty 1-D array of shape (n,), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no nan/inf), got {arr}")
    return arr


def step_limits(ds: float, ds_min: Any, ds_max: Any) -> tuple[float, float]:
    """Defaults ``ds_min = 1e-4 ds``, ``ds_max = 10 ds``; check ``0 < ds_min <= ds <= ds_max``."""
    lo = ds * 1e-4 if ds_min is None else positive_float("ds_min", ds_min)
    hi = ds * 10.0 if ds_max is None else positive_float("ds_max", ds_max)
    if lo > ds:
        raise ValueError(f"ds_min must satisfy 0 < ds_min <= ds = {ds!r}, got {lo!r}")
    if hi < ds:
        raise ValueError(f"ds_max must satisfy ds_max >= ds = {ds!r}, got {hi!r}")
    return lo, hi


def workers(value: Any, branches: int) -> int:
    """``trace_batch``'s threads: ``None`` gives 2 where there are at least 16 branches and
    2 cores, else 1; otherwise an integer ``>= 1`` (at most `branches` are used)."""
    if value is None:
        import os

        return max(1, min(2, os.cpu_count() or 1, branches // 8))
    return min(positive_int("workers", value), branches)
