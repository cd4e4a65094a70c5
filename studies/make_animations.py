"""The gallery's animations (issue 30 item 4), written to ``docs/assets/``:

- ``figure2_biped.gif``: three strides of the figure-2 runner's cycle (McGeer 1989 fig 2, the
  biped identified in ``identify_figure2.py``), from the trajectory stored by
  ``identify_figure2_post.py`` (nothing to compile);
- ``figure16_transient.gif``: a closed-loop transient of that biped (figure 16: the l_θ LQR
  law of eq 26, the state measured at take-off), from a perturbation along the closed-loop
  mode of largest |z|: cycle, linearisation, LQR and the nonlinear strides are computed
  here (a few minutes, mostly compiling).

Sizes, frame counts and timings go to ``docs/assets/animations.json``.  Run from the
repository root: ``python studies/make_animations.py [--only figure2|figure16]``.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import time

import numpy as np

import jaxgait
from jaxgait import control, running
from jaxgait.models import running_stick_figure
from jaxgait.plotting import animate

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "studies" / "results"
ASSETS = ROOT / "docs" / "assets"
POST = "identify_figure2_no_6.0_post"
DPI = 60


def _stored():
    """The figure-2 biped's stored trajectory, parameters and take-off angle."""
    post = dict(np.load(RESULTS / f"{POST}.npz"))
    info = json.loads((RESULTS / f"{POST}.json").read_text())
    params = running.RunningParams.create(**info["trajectory_params"])
    traj = running.CycleTrajectory(
        **{k[5:]: v for k, v in post.items() if k.startswith("traj_")},
        tau_b=info["traj_tau_b"], tau0=info["traj_tau0"], params=params)
    theta_ct = float(info["candidates"][0]["theta"]["theta_ct"])
    return traj, params, theta_ct


def _record(name, anim, t0, **extra):
    path = ASSETS / f"{name}.gif"
    return {"file": f"docs/assets/{path.name}", "bytes": os.path.getsize(path),
            "frames": len(anim.frames_data), "strides": anim.frames_data.strides,
            "period": anim.frames_data.period, "wall_s": round(time.perf_counter() - t0, 1),
            **extra}


def figure2(traj):
    t0 = time.perf_counter()
    anim = animate(figures=running_stick_figure(traj), strides=3, frames_per_stride=16,
                   fps=16, dpi=DPI, out=ASSETS / "figure2_biped.gif",
                   title="McGeer 1989 fig. 2 biped (identified)")
    return _record("figure2_biped", anim, t0, source=f"studies/results/{POST}.npz")


def figure16(params, theta_ct, strides=8, amplitude=0.15):
    t0 = time.perf_counter()
    model = running.running_model(params)
    sol = running.find_cycle(params, theta_ct=theta_ct, progress=False)
    if int(sol.status) != 0:
        raise SystemExit(f"no cycle: {jaxgait.status_word(int(sol.status))}")
    lin = control.linearise(model, sol, params)
    gain = control.lqr(lin, controls=("l_theta",))
    direction, z = control.mode_direction(gain, 0)
    tr = control.transient(lin, amplitude * direction, strides=strides, gain=gain)
    solved = time.perf_counter() - t0
    anim = animate("running", lin.params, tr, frames_per_stride=12, fps=12, dpi=DPI,
                   out=ASSETS / "figure16_transient.gif",
                   title=f"fig. 16: closed loop (l_θ), |z| = {abs(z):.2f}")
    return _record("figure16_transient", anim, t0, solve_s=round(solved, 1),
                   mode="closed-loop mode 0 (largest |z|)", eigenvalue=[z.real, z.imag],
                   amplitude=amplitude, status=jaxgait.status_word(int(tr.status))
                   if int(tr.status) else "ok",
                   max_deviation=[float(v) for v in
                                  np.max(np.abs(tr.deviations), axis=-1)])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("figure2", "figure16"), default=None)
    args = ap.parse_args(argv)
    jaxgait.enable_compile_cache()
    ASSETS.mkdir(parents=True, exist_ok=True)
    summary_path = ASSETS / "animations.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    traj, params, theta_ct = _stored()
    if args.only in (None, "figure2"):
        summary["figure2_biped"] = figure2(traj)
        print(summary["figure2_biped"])
    if args.only in (None, "figure16"):
        summary["figure16_transient"] = figure16(params, theta_ct)
        print(summary["figure16_transient"])
    summary_path.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
