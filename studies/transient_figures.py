"""Study: the running paper's transients (McGeer 1989 §9, figures 15–16), the data of
``notebooks/transients.ipynb``.

- **16a**: the identified figure-2 biped (``identify_figure2.py``, stored), zero slip, under an
  LQR law on stance thrust l_θ (eq 26: McGeer's printed gain is withheld, so
  ``control.lqr(…, controls=("l_theta",))`` with Q = I, R = 1, "weighted equally", §9).  The
  perturbation is along the closed-loop mode of largest |z| (as the paper's), scaled to just
  below the stumbling limit found by ``control.stumbling_limits`` along it (the fraction
  ``BELOW_LIMIT``).  The landing impulse of every stride is kept: negative where the ground
  would have to pull (figure 16a's point).
- **16b**: the same biped, the same law (the gain's column for the slip state v_foot is zero,
  so the feedback is the same function of the five shared states) and the same perturbation,
  with μ = 0.6 (``running.FRICTION_OPTIONS``, chosen by ``find_cycle``/``running_model`` for a
  finite μ; the cycle solved from the zero-slip one, ``SLIP_GUESSES``: the default guess does
  not converge); its own stumbling limit along the same direction, beside 16a's ("almost no
  difference in the stumbling limit").
- **15a/b**: an open-loop transient with μ = 0.6 along the totter mode (its real part) of a
  cycle with a stable totter pair near the unit circle (the paper's cycle "similar to those
  of figure 14" has no printed parameters; ``FIG15_PARAMS`` is the Table 1 biped with a
  slightly stiffer hip and a little stance damping, chosen so: its pair, 0.966 e^{±2.60i}, is
  printed beside the paper's 0.96 e^{±2.7i}); 15b at just below the stumbling limit along that
  direction, 15a at half of it.  Exact strides beside the linear prediction ``Mᵏ Δx_0`` (the
  paper's lines are a best fit).

The stumbling limit is the bisection's bracket ``[amplitude, upper]`` along ±direction (unit
norm in the take-off state) over ``STRIDES`` strides: the first failure in words is stored
with it (for 15 it is a ``friction jam`` of the Coulomb contact, not a fall).

Usage: ``python studies/transient_figures.py [--only 16a|16b|15]``; writes
``studies/results/transients.json`` and ``transients.npz`` (a few tens of kB), which the
notebook loads.  Heavy: the friction stride programs compile for minutes on 2 cores (and the
bisection runs ``ITERATIONS + 1`` batched transients per figure).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax
import numpy as np

import jaxgait
from jaxgait import control, running

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "studies" / "results"
POST = "identify_figure2_no_6.0_post"
OUT = "transients"
STRIDES = 20
MU = 0.6
BELOW_LIMIT = 0.95
#: the bisection's bracket top and steps: 16a fails inside 0.4; the friction cycles survive
#: 0.4 along their directions, so 15 and 16b search up to 1.6
MAX_AMPLITUDE = {"16a": 0.4, "16b": 1.6, "15": 1.6}
ITERATIONS = {"16a": 6, "16b": 8, "15": 8}
#: figure 15's cycle (ours: its parameters are not in the text): Table 1 with a slightly
#: stiffer hip and stance damping ratio ζ = d_leg / sqrt(4 K_leg) = 0.03 (K_leg = 20), on the
#: downhill slope that then balances the energy
FIG15_PARAMS = dict(K_hip=0.23, d_leg=0.03 * np.sqrt(4 * 20.0), mu=MU)
FIG15_THETA_CT = None  # None: find_cycle's default take-off angle


def _figure2():
    info = json.loads((RESULTS / f"{POST}.json").read_text())
    return dict(info["trajectory_params"]), float(info["candidates"][0]["theta"]["theta_ct"])


def _cycle(values, theta_ct):
    params = running.RunningParams.create(**values)
    kw = {} if theta_ct is None else {"theta_ct": theta_ct}
    sol = running.find_cycle(params, progress=False, **kw)
    if int(sol.status) != 0:
        raise SystemExit(f"no cycle for {values}: {jaxgait.status_word(int(sol.status))}")
    model = running.running_model(params)
    return control.linearise(model, sol, params, controls=("l_theta",)), sol


def _limit(lin, direction, gain, key):
    lim = control.stumbling_limits(lin, np.stack([direction, -direction]), strides=STRIDES,
                                   max_amplitude=MAX_AMPLITUDE[key], gain=gain,
                                   iterations=ITERATIONS[key])
    return {"amplitude": lim.amplitude.tolist(), "upper": lim.upper.tolist(),
            "status": [jaxgait.status_word(int(s)) for s in lim.status],
            "failed_at": lim.failed_at.tolist(), "signs": [1, -1]}


#: the array fields of ``control.Transient``, stored as ``{key}_{field}`` (the notebook
#: rebuilds the Transient and draws it with ``control.plot_transient``)
TRANSIENT_ARRAYS = ("states", "linear", "controls", "linear_controls", "stride_status",
                    "status", "failed_at", "perturbation", "gain", "matrix", "state", "control")


def _transient_record(tr, key, arrays):
    for f in TRANSIENT_ARRAYS:
        arrays[f"{key}_{f}"] = np.asarray(getattr(tr, f))
    for name, v in tr.outputs.items():
        arrays[f"{key}_out_{name}"] = np.asarray(v)
    status = np.atleast_1d(tr.status)
    return {"state_names": list(tr.state_names), "control_names": list(tr.control_names),
            "status": [jaxgait.status_word(int(s)) for s in status],
            "survived": np.atleast_1d(tr.survived).tolist(), "closed_loop": bool(tr.closed_loop),
            "outputs": sorted(tr.outputs)}


def _slips(sol):
    seq = getattr(sol.stride, "slip_sequence", None)
    return None if seq is None else running.slip_sequence_string(seq)


def _modes(eigenvalues):
    z = np.asarray(eigenvalues)
    return {"abs": np.abs(z).tolist(), "phase": np.angle(z).tolist()}


def figure16a(arrays):
    values, theta_ct = _figure2()
    lin, sol = _cycle(values, theta_ct)
    gain = control.lqr(lin, controls=("l_theta",))
    direction, z = control.mode_direction(gain, 0)
    limit = _limit(lin, direction, gain, "16a")
    amplitude = BELOW_LIMIT * limit["amplitude"][0]
    tr = control.transient(lin, amplitude * direction, strides=STRIDES, gain=gain)
    arrays["16a_direction"] = direction
    arrays["16a_gain"] = gain.gain
    rec = _transient_record(tr, "16a", arrays)
    imp = np.asarray(tr.outputs["impulse"]).ravel()
    rec.update(params=values, theta_ct=theta_ct, mu="inf", open_modes=_modes(gain.open_eigenvalues),
               closed_modes=_modes(gain.eigenvalues), mode_z=[z.real, z.imag],
               limit=limit, amplitude=amplitude, below_limit=BELOW_LIMIT,
               negative_impulses=int(np.sum(imp < 0)),
               zero_slip_state=np.asarray(sol.state).tolist(),
               cycle_impulse=float(np.asarray(sol.stride.impulse)))
    return rec, gain, direction


#: guesses for the μ = 0.6 cycle of the figure-2 biped (the default guess does not converge):
#: the zero-slip cycle's take-off state with these take-off slip speeds and slopes
SLIP_GUESSES = (0.0, 0.0, -0.1, 0.1, -0.3, 0.3, 0.0, -0.2)
GAMMA_GUESSES = (0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.05, 0.02)


def _friction_cycle(values, theta_ct, zero_slip_state):
    """The finite-friction cycle, from the zero-slip one: one batched solve over the guesses,
    the first converged taken."""
    B = len(SLIP_GUESSES)
    batch = running.RunningParams.create(**{k: np.full(B, v) for k, v in values.items()})
    guess = np.column_stack([np.tile(zero_slip_state, (B, 1)), SLIP_GUESSES])
    sols = running.find_cycle(batch, theta_ct=np.full(B, theta_ct), guess=guess,
                              gamma_guess=np.asarray(GAMMA_GUESSES), progress=False)
    status = np.asarray(sols.status)
    print("mu = 0.6 guesses:", [jaxgait.status_word(int(v)) for v in status], flush=True)
    good = np.flatnonzero(status == 0)
    if good.size == 0:
        raise SystemExit("no mu = 0.6 cycle from any guess")
    i = int(good[0])
    sol = jax.tree_util.tree_map(lambda a: a[i] if getattr(a, "ndim", 0) else a, sols)
    params = running.RunningParams.create(**values)
    model = running.running_model(params)
    return control.linearise(model, sol, params, controls=("l_theta",)), sol


def _limit_matrix(lin, direction, K):
    lim = control.stumbling_limits(lin, np.stack([direction, -direction]), strides=STRIDES,
                                   max_amplitude=MAX_AMPLITUDE["16b"], gain=K,
                                   controls=("l_theta",), iterations=ITERATIONS["16b"])
    return {"amplitude": lim.amplitude.tolist(), "upper": lim.upper.tolist(),
            "status": [jaxgait.status_word(int(s)) for s in lim.status],
            "failed_at": lim.failed_at.tolist(), "signs": [1, -1]}


def figure15(arrays):
    lin, sol = _cycle(FIG15_PARAMS, FIG15_THETA_CT)
    direction, z = control.mode_direction(lin, "totter")
    limit = _limit(lin, direction, None, "15")
    big = BELOW_LIMIT * limit["amplitude"][0]
    tr = control.transient(lin, np.stack([0.5 * big * direction, big * direction]),
                           strides=STRIDES)
    arrays["15_direction"] = direction
    rec = _transient_record(tr, "15", arrays)
    rec.update(params=FIG15_PARAMS, theta_ct=float(sol.state[0]), mu=MU,
               gamma=float(sol.gamma), open_modes=_modes(lin.modes.eigenvalues),
               mode_names=[str(m) for m in np.atleast_1d(getattr(lin.modes, "names", []))],
               totter_z=[z.real, z.imag], limit=limit, amplitudes=[0.5 * big, big],
               below_limit=BELOW_LIMIT,
               slip_sequence=_slips(sol))
    return rec


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("16a", "16b", "15"), default=None)
    args = ap.parse_args(argv)
    jaxgait.enable_compile_cache()
    jaxgait.enable_fast_compile()
    json_path, npz_path = RESULTS / f"{OUT}.json", RESULTS / f"{OUT}.npz"
    summary, arrays = {}, {}  # this run's figures only

    def save():  # merged into what is stored (another run, --only, may have stored since)
        disk = json.loads(json_path.read_text()) if json_path.exists() else {}
        disk_arrays = dict(np.load(npz_path)) if npz_path.exists() else {}
        json_path.write_text(json.dumps({**disk, **summary}, indent=1) + "\n")
        np.savez_compressed(npz_path, **{**disk_arrays, **arrays})

    if args.only in (None, "16a", "16b"):
        t0 = time.perf_counter()
        rec, gain, direction = figure16a(arrays)
        rec["wall_s"] = round(time.perf_counter() - t0, 1)
        print("16a", {k: rec[k] for k in ("closed_modes", "limit", "amplitude",
                                           "negative_impulses", "status", "wall_s")}, flush=True)
        if args.only in (None, "16a"):
            summary["16a"] = rec
            save()
    if args.only in (None, "16b"):
        t0 = time.perf_counter()
        values, theta_ct = _figure2()
        values = {**values, "mu": MU}
        lin, sol = _friction_cycle(values, theta_ct, np.asarray(rec["zero_slip_state"]))
        n = lin.A.shape[0]
        K = np.zeros((1, n))
        K[0, :5] = gain.gain[0]
        closed = np.linalg.eigvals(lin.A - lin.B @ K)
        closed = closed[np.argsort(-np.abs(closed))]
        d = np.zeros(n)
        d[:5] = direction
        limit = _limit_matrix(lin, d, K)
        amplitude = rec["amplitude"]
        tr = control.transient(lin, amplitude * d, strides=STRIDES, gain=K,
                               controls=("l_theta",))
        rec_b = _transient_record(tr, "16b", arrays)
        imp = np.asarray(tr.outputs["impulse"]).ravel()
        rec_b.update(params=values, theta_ct=theta_ct, mu=MU, open_modes=_modes(lin.modes.eigenvalues),
                     closed_modes=_modes(closed), limit=limit, amplitude=amplitude,
                     negative_impulses=int(np.sum(imp < -1e-12)),
                     slip_sequence=_slips(sol),
                     wall_s=round(time.perf_counter() - t0, 1))
        summary["16a"] = rec
        summary["16b"] = rec_b
        print("16b", {k: rec_b[k] for k in ("closed_modes", "limit", "negative_impulses",
                                             "status", "slip_sequence", "wall_s")}, flush=True)
        save()
    if args.only in (None, "15"):
        t0 = time.perf_counter()
        rec = figure15(arrays)
        rec["wall_s"] = round(time.perf_counter() - t0, 1)
        summary["15"] = rec
        print("15", {k: rec[k] for k in ("open_modes", "totter_z", "limit", "amplitudes",
                                          "status", "wall_s")}, flush=True)
        save()


if __name__ == "__main__":
    main()
