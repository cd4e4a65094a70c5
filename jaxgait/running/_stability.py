"""Stride-to-stride stability of a running cycle (McGeer 1989 §6, eq 6).

Eigenvalues and Table-2-normalised eigenvectors of ∇S come from the gait layer
(:func:`jaxgait.gait.modes`); the labels (speed / swing / totter, and slip with friction) are
:meth:`RunningModel.label_modes`: the speed mode's eigenvector is the one most parallel to the
cycle family's tangent ``dx*/dθ_CT`` (for a conservative cycle its eigenvalue is exactly 1);
of the rest the two of largest modulus are totter (the broad outer arc of figures 5–8) and the
others swing (the small inner arc).  Along a branch labels are tracked by eigenvector overlap
(:func:`jaxgait.gait.track_modes`).
"""
from __future__ import annotations

from ..gait import Modes
from ..gait import modes as _gait_modes
from ._model import MODE_NAMES, RunningModel
from ._stride import DEFAULT_OPTIONS, FRICTION_OPTIONS

__all__ = ["MODE_NAMES", "Modes", "modes"]


def modes(jacobian, dS_dgamma) -> Modes:
    """Eigenvalues/vectors of ∇S (5×5, or 6×6 with friction) with speed / swing / totter
    (/ slip) labels (one cycle; vmappable)."""
    opts = FRICTION_OPTIONS if jacobian.shape[-1] == 6 else DEFAULT_OPTIONS
    return _gait_modes(RunningModel(opts), jacobian, dS_dgamma)
