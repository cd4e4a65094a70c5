"""Study: the parameter-study families of McGeer 1989 (figures 3, 4, 7–13, 19, 20–23),
traced for the paper's Table 1 biped and stored for ``notebooks/running_parameters.ipynb``
(figure 19, the friction family of a damped biped, for ``notebooks/friction.ipynb``).

Each family is one ``running.trace_family`` call (pseudo-arclength continuation of the steady
cycle, eq 5, with the eigenvalues of ∇S, eq 6, along it), saved with ``GaitFamily.save`` under
``studies/results/running_figures/<name>/``; ``manifest.json`` beside them records, per
family, the figure, the parameter, its range, the base parameters, θ_CT, the step sizes, the
wall time, where and why the branch stopped (its ``end`` and special points), and quantities
derived from the stored cycles (the scissor frequency, eq 64; the stance-time approximation,
eq 38; the specific resistance, eq 7), plus the jaxgait version, the commit (``+modified``
when the library or this script differed from it) and the date.  The wall time includes the
compilation of the family's programs (the first family of each parameter in a process pays
it; the persistent compile cache, ``jaxgait.enable_compile_cache``, shortens it on reruns).

The figures' own parameter lists were printed on the lost figures.  Where the text gives a
value it is used (figure 4's θ_CT = 0.6, §12.1; figure 10's damping ratio ζ = 0.06, §7); the
rest is the Table 1 biped (``RunningParams()`` defaults), with the changes the captions ask for
("a softer stance spring", "a higher K_hip", offsets w backward) at values chosen here and
listed in ``FAMILIES`` (``chosen`` says which).

A family that stops early (the flight phase vanishes, a negative landing impulse trips the
cycle, the corrector fails at a fold) is a physical result: what was traced is stored and its
``end`` says where and why.

Usage (from the repository root)::

    python studies/running_figures.py                # every family not yet stored
    python studies/running_figures.py --only 4 7b    # figures 4 and 7b only (prefix match)
    python studies/running_figures.py --force --only 12   # trace again, replacing the stored
    python studies/running_figures.py --list         # the families and whether stored

Each family costs a compilation (shared by the families of one process: run several in one
call) plus its steps, seconds to a few minutes each on 2 cores.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import pathlib
import shutil
import subprocess
import sys
import time

import numpy as np

import jaxgait
from jaxgait import running
from jaxgait.gait import GaitFamily
from jaxgait.running import RunningParams

RESULTS = pathlib.Path(__file__).parent / "results" / "running_figures"
MANIFEST = RESULTS / "manifest.json"

#: figure 10: stance damping ratio of Raibert's hopper (§7), ζ = d_leg / sqrt(4 K_leg)
ZETA_FIG10 = 0.06
#: figure 10's biped: K_leg and K_hip "chosen for better totter-mode stability" (the values
#: are not in the text) and the damping ratio ζ = 0.06
FIG10_BASE = {"K_leg": 30.0, "K_hip": 0.4, "zeta": ZETA_FIG10}


@dataclasses.dataclass(frozen=True)
class Family:
    """One family to trace: ``trace_family(param, p_from, p_to, params, ...)``."""

    name: str  #: directory name; starts with the figure ("fig7b", "fig11_w-0.1")
    figures: str  #: the figures it serves ("7b", "11a, 11b")
    param: str
    p_from: float
    p_to: float
    base: dict  #: changes to the Table 1 biped (RunningParams.create keywords)
    chosen: str  #: which values were chosen here (not printed in the text), and why
    theta_ct: float = 0.45
    constant_scissor: bool = False
    max_steps: int = 30
    ds: float | None = None
    ds_max: float | None = None


def _hold_scissor(param, value, **base):
    """K_hip at ``param = value`` that gives the scissor frequency (eq 64) of the biped
    ``base`` (Table 1 when empty): the constant-scissor path then passes through it."""
    ref = RunningParams.create(**base)
    return float(running.constant_scissor_k_hip(ref, **{param: value}))


def families() -> list[Family]:
    """The families of the study, in the order they are traced."""
    out = [
        # figure 3's amplitude axis: the Table 1 biped's speed by θ_CT, both ways from 0.45
        Family("fig3", "3", "theta_ct", 0.45, 0.6, {}, max_steps=30, ds=0.05, ds_max=0.3,
               chosen="the θ_CT range (Table 1 otherwise)"),
        Family("fig3_low", "3", "theta_ct", 0.45, 0.3, {}, max_steps=30, ds=0.05, ds_max=0.3,
               chosen="as fig3, towards low speed"),
        # §12.1 says figure 4 has θ_CT = 0.6 (and R = 0.1 matched human data better), but
        # the Table 1 biped has no cycle at θ_CT = 0.6, K_leg = 20 (the swing foot touches
        # down before lift-off: trace_family refuses to start), so θ_CT is Table 1's 0.45
        Family("fig4_soft", "4, 6", "K_leg", 20.0, 6.0, {},
               chosen="θ_CT = 0.45, not the text's 0.6 (no cycle there at K_leg = 20 for the "
                      "Table 1 biped); R = 0 (Table 1); the K_leg range", max_steps=30),
        Family("fig4_stiff", "4, 6", "K_leg", 20.0, 40.0, {},
               chosen="as fig4_soft; K_leg up to 40", max_steps=20),
        Family("fig7a", "7a, 7c", "K_hip", 0.1, 0.5, {}, max_steps=30,
               chosen="the K_hip range (Table 1 otherwise, as notebooks/root_loci.ipynb)"),
        # K_leg = 12 loses the flight phase at K_hip ≈ 0.153, before neutral stability
        Family("fig7b", "7b", "K_hip", 0.1, 0.5, {"K_leg": 15.0}, max_steps=40,
               chosen="the softer stance spring K_leg = 15 (not in the text); the K_hip range"),
        # θ_CT = 0.3 has no cycle at K_hip = 0.5 (Newton from the default guess falls): the
        # family starts at Table 1's θ_CT = 0.45 and is traced both ways.  The speed is
        # steep in θ_CT here (dV/dθ_CT ≈ 20 at V = 2.5): long arclength steps
        Family("fig8", "8a, 8b", "theta_ct", 0.45, 0.55, {"K_hip": 0.5}, max_steps=30,
               ds=0.05, ds_max=0.3,
               chosen="K_hip = 0.5 (the text: 'substantially stiffer'); the θ_CT range"),
        Family("fig8_low", "8a, 8b", "theta_ct", 0.45, 0.3, {"K_hip": 0.5}, max_steps=30,
               ds=0.05, ds_max=0.3, chosen="as fig8, towards low speed"),
        Family("fig9", "9a, 9b", "d_leg", 0.0, 0.6, {"K_hip": 0.3}, max_steps=45,
               chosen="K_hip = 0.3 and the d_leg range (as notebooks/root_loci.ipynb)"),
        # no cycle found at θ_CT = 0.3 with these parameters: the family starts at 0.35
        Family("fig10", "10a, 10b", "theta_ct", 0.35, 0.45, FIG10_BASE, max_steps=40,
               ds=0.05, ds_max=0.3,
               chosen="K_leg = 30, K_hip = 0.4 ('chosen for better totter-mode stability', "
                      "values not in the text); ζ = 0.06 is the text's"),
        # V = 2.7 at θ_CT = 0.35 already: towards jogging speeds, θ_CT downwards
        Family("fig10_low", "10a, 10b", "theta_ct", 0.35, 0.15, FIG10_BASE, max_steps=40,
               ds=0.05, ds_max=0.3, chosen="as fig10, towards low speed"),
    ]
    for w in (0.0, -0.05, -0.1):
        # the cycle is very sensitive to d_hip (dΩ_F/dd_hip ≈ −150 at w = −0.05): a short
        # range (SR ≈ 3 d_hip, so 0.01 covers §7.3's "less than 0.01") and long arclength
        # steps, since the step is measured in (u, p) together
        out.append(Family(f"fig11_w{w:+.2f}", "11a, 11b", "d_hip", 0.0, 0.01, {"w": w},
                          max_steps=30, ds=0.02, ds_max=0.1,
                          chosen="the offsets w and the d_hip range"))
    out.append(Family("fig12", "12a, 12b", "T_T", -0.05, 0.05, {}, max_steps=20,
                      chosen="the T_T range"))
    # Table 1's symmetric cycle lands with zero impulse and T_T > 0 makes it negative (the
    # branch above ends just past T_T = 0).  §8.1 reads figure 12 as a dissipative biped
    # whose speed sets γ_P ("the higher the speed, the larger γ_P (figure 10)"): figure 10's
    # biped, whose stance damping gives a positive landing impulse, with T_T supplying the
    # energy from its γ_P down to level ground and beyond (eq 13)
    out.append(Family("fig12_damped", "12a, 12b", "T_T", -0.1, 0.4, FIG10_BASE,
                      max_steps=30, chosen="figure 10's biped (K_leg = 30, K_hip = 0.4, "
                                           "ζ = 0.06) at θ_CT = 0.45; the T_T range"))
    for w in (0.0, -0.05, -0.1):
        out.append(Family(f"fig13_w{w:+.2f}", "13", "l_theta", 0.0, 0.3, {"w": w},
                          max_steps=30, ds=0.02, ds_max=0.1,
                          chosen="the offsets w and the l_θ range"))
    # §11: figure 19 is figure 18's biped (Table 1, conservative; the stored friction family
    # of studies/friction_family.py) with stance damping.  Its ratio is not in the text:
    # figure 10's ζ = 0.06 (§7), d_leg = ζ sqrt(4 K_leg) = 0.537 at Table 1's K_leg = 20.
    # Traced from high friction towards the slippery surface.  Above μ ≈ 2.07 the zero-slip
    # cycle, landing impulse included, is inside the friction cone ("S"); below μ ≈ 1.76 the
    # impulse is precluded and the foot slides backward first ("B S F")
    out.append(Family("fig19", "19a, 19b", "mu", 2.3, 0.15, {"zeta": ZETA_FIG10},
                      max_steps=40, ds=0.05,
                      chosen="ζ = 0.06 (figure 10's, §7; not given for figure 19), Table 1 "
                             "otherwise as figure 18; the μ range"))
    out += [
        Family("fig20", "20a, 20b", "R", 0.0, 0.6, {}, max_steps=40, ds=0.02, ds_max=0.1,
               chosen="the R range (all else Table 1, θ_CT held, as the caption says)"),
        # point mass (r_gyr = 0) to the dumbbell of masses at foot and hip, r_gyr² = c (1 − c)
        Family("fig21", "21a, 21b", "r_gyr", 0.0, float(np.sqrt(0.7 * 0.3)),
               {"K_hip": _hold_scissor("r_gyr", 0.0)}, constant_scissor=True, max_steps=20,
               chosen="K_hip at the start set so that ω_sc is Table 1's all along"),
        Family("fig22", "22a, 22b", "c", 0.0, 1.0, {"K_hip": _hold_scissor("c", 0.0)},
               constant_scissor=True, max_steps=20,
               chosen="K_hip at the start set so that ω_sc is Table 1's all along"),
        Family("fig23", "23a, 23b", "m_T", 0.5, 0.95, {"K_hip": _hold_scissor("m_T", 0.5)},
               constant_scissor=True, max_steps=20,
               chosen="the m_T range; K_hip at the start set so that ω_sc is Table 1's"),
        # a higher cadence: the scissor frequency of K_hip = 0.4 instead of 0.2 (×√2)
        Family("fig23_fast", "23b", "m_T", 0.5, 0.95,
               {"K_hip": _hold_scissor("m_T", 0.5, K_hip=0.4)}, constant_scissor=True,
               max_steps=20, chosen="ω_sc of Table 1's biped with K_hip = 0.4 (×√2)"),
    ]
    return out


def _git(*args) -> str | None:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True,
                              cwd=pathlib.Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _git_commit() -> str:
    """The commit, with ``+modified`` when the library or this script differ from it."""
    commit = _git("rev-parse", "HEAD") or "unknown"
    top = _git("rev-parse", "--show-toplevel")
    if top and _git("status", "--porcelain", "--", f"{top}/jaxgait", f"{top}/continuation",
                    str(pathlib.Path(__file__).resolve())):
        commit += "+modified"
    return commit


def derived(fam: GaitFamily, spec: Family) -> dict:
    """Quantities of the stored cycles the captions name that are not family outputs: the
    scissor frequency (eq 64) with the K_hip of each point, the stance-time approximation
    (eq 38, from the take-off l̇_CT and Ω_C of the exact cycle, §12.1) and the specific
    resistance (eq 7)."""
    base = RunningParams.create(**spec.base)
    p = np.asarray(fam.p)
    k_hip = np.asarray(fam.outputs["K_hip"])
    changes = {"K_hip": k_hip}
    if spec.param != "theta_ct":
        changes[spec.param] = p
    pars = RunningParams.create(**{**base.as_dict(), **changes})
    x = np.asarray(fam.states)  # take-off state (θ_C, θ_F, Ω_C, Ω_F, l̇_C)
    ok = np.isfinite(x[:, 4]) & (x[:, 4] > 0)
    approx = np.full(len(p), np.nan)
    if ok.any():
        approx[ok] = np.asarray(running.stance_time_approximation(
            pars[np.flatnonzero(ok)], x[ok, 4], x[ok, 2]))
    gamma = np.asarray(fam.gamma)
    sr = np.where(np.isfinite(gamma), np.asarray(
        running.specific_resistance(np.nan_to_num(gamma))), np.nan)
    return {"omega_sc": np.asarray(running.scissor_frequency(pars)).tolist(),
            "stance_time_approximation": approx.tolist(),
            "specific_resistance": sr.tolist()}


def trace(spec: Family) -> tuple[GaitFamily, dict]:
    """Trace one family; returns it and its manifest entry."""
    params = RunningParams.create(**spec.base)
    t0 = time.perf_counter()
    fam = running.trace_family(spec.param, spec.p_from, spec.p_to, params,
                               theta_ct=spec.theta_ct, constant_scissor=spec.constant_scissor,
                               max_steps=spec.max_steps, ds=spec.ds, ds_max=spec.ds_max)
    wall = time.perf_counter() - t0
    entry = {
        **{k: v for k, v in dataclasses.asdict(spec).items() if k != "base"},
        "base_changes": spec.base,
        "params": RunningParams.create(**spec.base).as_dict(),
        "points": int(len(fam.p)), "p_reached": [float(np.min(fam.p)), float(np.max(fam.p))],
        "stop_reason": fam.stop_reason, "end": fam.end,
        "special_points": [{"kind": sp.kind, "p": float(sp.p)}
                           for sp in fam.branch.special_points],
        "wall_s": round(wall, 2),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "jaxgait": jaxgait.__version__, "commit": _git_commit(),
    }
    try:
        entry["derived"] = derived(fam, spec)
    except (ValueError, TypeError) as err:  # the family is stored all the same
        entry["derived_error"] = repr(err)
    return fam, entry


def _spec_fields(spec: Family) -> dict:
    return {k: v for k, v in dataclasses.asdict(spec).items() if k not in ("base", "chosen")}


def _stored(manifest: dict, spec: Family) -> bool:
    """Stored, and traced with the same specification (a changed range, base or step size
    traces it again)."""
    e = manifest["families"].get(spec.name)
    if e is None or not (RESULTS / spec.name).exists():
        return False
    same = all(e.get(k) == v for k, v in _spec_fields(spec).items())
    return same and e.get("base_changes") == spec.base


def load_manifest() -> dict:
    if MANIFEST.exists():
        return json.loads(MANIFEST.read_text())
    return {"study": "studies/running_figures.py", "families": {}}


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", metavar="FIG",
                    help="families whose figure starts with FIG (e.g. 4, 7b, 11, 23)")
    ap.add_argument("--force", action="store_true", help="trace again what is stored")
    ap.add_argument("--list", action="store_true", help="list the families and stop")
    args = ap.parse_args(argv)
    specs = families()
    if args.only:
        specs = [s for s in specs if any(s.name[3:].startswith(f) for f in args.only)]
        if not specs:
            ap.error(f"--only {args.only}: no family; names: "
                     f"{', '.join(s.name for s in families())}")
    manifest = load_manifest()
    if args.list:
        for s in specs:
            e = manifest["families"].get(s.name)
            state = (f"stored: {e['points']} points, {e['end']}" if _stored(manifest, s)
                     else "stored, but traced with another specification" if e
                     else "not stored")
            print(f"{s.name:14s} {s.param:9s} {s.p_from:g} → {s.p_to:g}  {state}")
        return 0
    jaxgait.enable_compile_cache()
    jaxgait.enable_fast_compile()
    RESULTS.mkdir(parents=True, exist_ok=True)
    for s in specs:
        if _stored(manifest, s) and not args.force:
            print(f"{s.name}: stored, skipped (--force to trace again)", flush=True)
            continue
        print(f"{s.name}: trace_family({s.param!r}, {s.p_from:g}, {s.p_to:g}, {s.base}) …",
              flush=True)
        try:
            fam, entry = trace(s)
        except ValueError as err:  # no cycle at the start: recorded, nothing stored
            print(f"{s.name}: FAILED to start: {err}", flush=True)
            manifest = load_manifest()
            manifest.setdefault("failed", {})[s.name] = str(err)
            MANIFEST.write_text(json.dumps(manifest, indent=1, default=_json_default))
            continue
        if (RESULTS / s.name).exists():
            shutil.rmtree(RESULTS / s.name)
        fam.save(str(RESULTS / s.name))
        manifest = load_manifest()  # another run may have added families meanwhile
        manifest.get("failed", {}).pop(s.name, None)
        manifest["families"][s.name] = entry
        MANIFEST.write_text(json.dumps(manifest, indent=1, default=_json_default))
        print(f"{s.name}: {entry['points']} points, p in {entry['p_reached']}, "
              f"{entry['end']}; {entry['wall_s']} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
