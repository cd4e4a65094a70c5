"""Discrete linear-quadratic regulator on the stride-to-stride equations (McGeer 1989 §9).

For ``Δx_{n+1} = A Δx_n + B Δc_n`` (eq 23, ``A = ∇S``, ``B = ∇_c S``) the control law
``Δc_n = −K Δx_n`` minimising ``Σ_n (Δx_nᵀ Q Δx_n + Δc_nᵀ R Δc_n)`` has

    K = (R + BᵀPB)⁻¹ BᵀPA

with ``P`` the stabilising solution of the discrete algebraic Riccati equation

    AᵀPA − P − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q = 0

([Bryson 75]; McGeer weighs state and control "equally": ``Q = I``, ``R = I``).  The gain is
eq 26's form; the closed-loop stride-to-stride modes are the eigenvalues and eigenvectors of
``A − BK`` (Table 4).

``P`` comes from :func:`scipy.linalg.solve_discrete_are` (a QZ / ordered generalised Schur
method), host-side in float64.  Why SciPy and not a JAX solve: the regulator is designed once
per cycle, on a small (n ≤ 6) matrix pair, away from any ``jit``/``vmap`` hot path, and no
result of this package is differentiated through the gain; a well-kept Schur solver is more
robust near the stabilisability boundary (eigenvalues on or near the unit circle, such as the
runner's neutral speed mode at exactly 1) than a hand-written doubling or Newton–Kleinman
iteration would be.  Where a differentiable gain is needed (design optimisation through the
closed loop) a JAX fixed-point solve with the implicit-function theorem would be the way.
"""
from __future__ import annotations

import equinox as eqx
import numpy as np

from ..gait import normalise_eigenvectors
from ._derivatives import Linearisation


def _normalise(vecs, index):
    """Table 2/Table 4 normalisation (:func:`jaxgait.gait.normalise_eigenvectors`), as NumPy."""
    return np.asarray(normalise_eigenvectors(np.asarray(vecs, np.complex128), index))


def eigen_table(matrix, reference: int = 0):
    """Eigenvalues ``(n,)`` and normalised eigenvectors ``(n, n)`` (column ``i`` for
    eigenvalue ``i``) of a real matrix, ordered by decreasing |z| and, within a complex pair,
    the positive phase first (Table 2/Table 4 order: a pair reported once as "mag., ± phase").
    """
    z, v = np.linalg.eig(np.asarray(matrix, np.float64))
    order = np.lexsort((-np.angle(z), -np.round(np.abs(z), 12)))
    return z[order], _normalise(v[:, order], reference)


class LQRResult(eqx.Module):
    """A discrete LQR design (eqs 23, 26; Table 4).  Host-side (NumPy arrays).

    - ``gain`` K ``(m, n)``: the law ``Δc = −K Δx`` (eq 26), rows in the order of
      ``control_names``; ``riccati`` P ``(n, n)``, the stabilising DARE solution;
    - ``riccati_residual``: max-abs entry of ``AᵀPA − P − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q``;
      ``relative_residual``: that over max|P|;
    - ``eigenvalues`` ``(n,)`` and ``eigenvectors`` ``(n, n)`` of ``A − BK`` (Table 4:
      decreasing |z|, pairs positive phase first; columns of unit norm with the ``reference``
      component real and non-negative); ``magnitude``, ``phase``, ``vector_magnitude`` and
      ``vector_phase`` as Table 4 prints them;
    - ``open_eigenvalues`` of ``A`` (same order convention);
    - ``unit_open``/``unit_closed``: whether ``A`` / ``A − BK`` has an eigenvalue within
      ``1e-6`` of 1 (the runner's neutral speed mode: LQR with a weight on the pinned
      coordinate moves it inside the unit circle, so the closed loop holds the speed too);
    - ``A``, ``B``, ``Q``, ``R``; ``state_names``, ``control_names``.
    """

    gain: np.ndarray
    riccati: np.ndarray
    riccati_residual: float
    relative_residual: float
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    open_eigenvalues: np.ndarray
    unit_open: bool
    unit_closed: bool
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    reference: int = eqx.field(static=True)
    state_names: tuple = eqx.field(static=True)
    control_names: tuple = eqx.field(static=True)

    @property
    def closed_loop(self) -> np.ndarray:
        """``A − BK``."""
        return self.A - self.B @ self.gain

    @property
    def magnitude(self):
        return np.abs(self.eigenvalues)

    @property
    def phase(self):
        return np.angle(self.eigenvalues)

    @property
    def vector_magnitude(self):
        return np.abs(self.eigenvectors)

    @property
    def vector_phase(self):
        return np.angle(self.eigenvectors)

    @property
    def max_magnitude(self) -> float:
        """Largest closed-loop |z| (below 1: the linearised closed loop is stable)."""
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        return self.max_magnitude < 1.0


def _weight(name, w, k):
    if w is None:
        return np.eye(k)
    from .._validate import real

    w = real(name, w, finite=False)
    if w.ndim == 0:
        w = w * np.eye(k)
    elif w.ndim == 1:
        w = np.diag(w)
    if w.shape != (k, k):
        raise ValueError(f"{name} must be a scalar, a ({k},) diagonal or a ({k}, {k}) matrix, "
                         f"got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(w, w.T, rtol=1e-12, atol=1e-14):
        raise ValueError(f"{name} must be symmetric")
    return 0.5 * (w + w.T)


def riccati_residual(A, B, Q, R, P):
    """The DARE residual matrix ``AᵀPA − P − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q``."""
    bpa = B.T @ P @ A
    return A.T @ P @ A - P - bpa.T @ np.linalg.solve(R + B.T @ P @ B, bpa) + Q


def _unstabilisable_modes(A, B, tol=1e-9):
    """Eigenvalues with |z| ≥ 1 that the controls cannot reach (PBH rank test)."""
    n = A.shape[0]
    z = np.linalg.eigvals(A)
    bad = []
    for lam in z:
        if abs(lam) >= 1.0 - 1e-12:
            mat = np.concatenate([A - lam * np.eye(n), B.astype(complex)], axis=1)
            s = np.linalg.svd(mat, compute_uv=False)
            if s[-1] <= tol * max(1.0, s[0]):
                bad.append(lam)
    return bad


def _system(system, reference, state_names, control_names):
    """``(A, B, control names, state names, reference)`` of a Linearisation or a pair of
    matrices, checked (``ValueError``)."""
    if isinstance(system, Linearisation):
        A, B = np.asarray(system.A, np.float64), np.asarray(system.B, np.float64)
        names = tuple(system.control_names)
        snames = tuple(system.state_names)
        ref = system.reference if reference is None else int(reference)
    else:
        try:
            A, B = system
        except (TypeError, ValueError):
            raise ValueError("system must be a Linearisation or a pair (A, B) of matrices") \
                from None
        from .._validate import real

        A, B = real("A", A, finite=False), real("B", B, finite=False)
        if B.ndim == 1:
            B = B[:, None]
        n = A.shape[0] if A.ndim == 2 else 0
        names = tuple(control_names) if control_names is not None else tuple(
            f"c{i}" for i in range(B.shape[-1] if B.ndim == 2 else 0))
        snames = tuple(state_names) if state_names is not None else tuple(
            f"x{i}" for i in range(n))
        ref = 0 if reference is None else int(reference)
    _check_system(A, B, names, snames, ref)
    return A, B, names, snames, ref


def _check_system(A, B, names, snames, ref) -> None:
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A must be a square (n, n) matrix, got shape {A.shape}")
    n = A.shape[0]
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise ValueError(f"B must have shape ({n}, m) with m ≥ 1 to match A ({n}, {n}), got "
                         f"shape {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("A and B must be finite")
    if len(names) != B.shape[1]:
        raise ValueError(f"control_names must name the {B.shape[1]} columns of B, got {names!r}")
    if len(snames) != n:
        raise ValueError(f"state_names must name the {n} states, got {snames!r}")
    if not (0 <= ref < n):
        raise ValueError(f"reference must index the state (0 ≤ reference < {n}), got {ref}")


def _select_controls(B, names, controls):
    """The columns of ``B`` and their names for ``controls`` (names or indices; ``None``:
    all)."""
    if controls is None:
        return B, names
    controls = (controls,) if isinstance(controls, (str, int)) else tuple(controls)
    try:
        idx = [c if isinstance(c, (int, np.integer)) else names.index(c) for c in controls]
    except ValueError:
        raise ValueError(f"controls must be among {names} (or column indices), got "
                         f"{controls!r}") from None
    if not idx or len(set(idx)) != len(idx) or any(not (0 <= i < B.shape[1]) for i in idx):
        raise ValueError(f"controls must be distinct names among {names} or column "
                         f"indices in [0, {B.shape[1]}), got {controls!r}")
    return B[:, idx], tuple(names[i] for i in idx)


def _weights(Q, R, n: int, m: int):
    """The weight matrices ``(Q (n, n), R (m, m))``, checked semi-definite and definite."""
    Qm = _weight("Q", Q, n)
    Rm = _weight("R", R, m)
    if np.min(np.linalg.eigvalsh(Qm)) < -1e-12 * max(1.0, np.max(np.abs(Qm))):
        raise ValueError("Q must be positive semi-definite")
    if np.min(np.linalg.eigvalsh(Rm)) <= 0.0:
        raise ValueError("R must be positive definite")
    return Qm, Rm


def _riccati(A, B, Qm, Rm, names):
    """The discrete Riccati solution ``P``; ``ValueError`` where (A, B) is not stabilisable
    (naming the modes out of reach) or SciPy's solver fails."""
    bad = _unstabilisable_modes(A, B)
    if bad:
        zs = ", ".join(f"{z.real:.4g}{z.imag:+.4g}j (|z| = {abs(z):.4g})" for z in bad)
        raise ValueError(f"(A, B) is not stabilisable with controls {names}: the mode(s) "
                         f"with eigenvalue {zs} lie on or outside the unit circle and no "
                         "control reaches them, so no gain can make the closed loop stable "
                         "(add a control that acts on them)")
    import scipy.linalg  # here: importing SciPy's linear algebra is ~0.5 s of every start

    try:
        return scipy.linalg.solve_discrete_are(A, B, Qm, Rm)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise ValueError(
            f"no stabilising solution of the discrete Riccati equation with controls {names} "
            f"(SciPy: {e}): either (A, B) is not stabilisable — a mode with |z| ≥ 1 is "
            "(nearly) out of the controls' reach — or a mode on the unit circle is not "
            "weighted by Q; try other controls or a positive-definite Q") from None


def lqr(system, *, Q=None, R=None, controls=None, reference: int | None = None,
        state_names=None, control_names=None) -> LQRResult:
    """The discrete LQR gain for the stride-to-stride equations (eq 23), and the closed-loop
    modes (Table 4).

    **Arguments:**

    - ``system``: a :class:`~jaxgait.control.Linearisation` (from
      :func:`~jaxgait.control.linearise`: a model's own exact ∇S and ∇_c S at a cycle) or a
      pair ``(A, B)`` of given matrices, ``A`` ``(n, n)``, ``B`` ``(n, m)`` (e.g. the printed
      eqs 24–25, :data:`~jaxgait.control.EQ24_GRADIENT`,
      :data:`~jaxgait.control.EQ25_CONTROL_GRADIENT`);
    - ``Q``, ``R``: state and control weights (scalar, diagonal ``(k,)`` or symmetric
      ``(k, k)``; default identity, as McGeer's "weighted equally", §9). ``Q`` positive
      semi-definite, ``R`` positive definite;
    - ``controls``: the controls to use (names of a Linearisation's ``control_names``, or
      column indices of ``B``); default all.  McGeer's "l_θ only" design is
      ``controls=("l_theta",)``;
    - ``reference``: the eigenvector component normalised real ≥ 0 (default: the model's
      pinned coordinate, 0 for given matrices); ``state_names``, ``control_names``: labels
      for given matrices.

    **Returns:** :class:`LQRResult`.

    Raises ``ValueError`` for bad shapes or weights, and where no stabilising gain exists:
    an eigenvalue of ``A`` on or outside the unit circle that the controls cannot reach (the
    pair is not stabilisable; the message names it), or SciPy's solver failing (which then
    means the same, or a mode on the unit circle that ``Q`` does not see).
    """
    A, B, names, snames, ref = _system(system, reference, state_names, control_names)
    B, names = _select_controls(B, names, controls)
    Qm, Rm = _weights(Q, R, A.shape[0], B.shape[1])
    P = _riccati(A, B, Qm, Rm, names)
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(Rm + B.T @ P @ B, B.T @ P @ A)
    res = riccati_residual(A, B, Qm, Rm, P)
    z_cl, v_cl = eigen_table(A - B @ K, ref)
    z_ol, _ = eigen_table(A, ref)
    absres = float(np.max(np.abs(res)))
    return LQRResult(
        gain=K, riccati=P, riccati_residual=absres,
        relative_residual=absres / max(float(np.max(np.abs(P))), 1e-300),
        eigenvalues=z_cl, eigenvectors=v_cl, open_eigenvalues=z_ol,
        unit_open=bool(np.any(np.abs(z_ol - 1.0) < 1e-6)),
        unit_closed=bool(np.any(np.abs(z_cl - 1.0) < 1e-6)),
        A=A, B=B, Q=Qm, R=Rm, reference=ref, state_names=snames, control_names=names)
