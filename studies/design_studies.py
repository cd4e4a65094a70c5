"""Worked designs of issue 14, by gradient through the steady cycle (``jaxgait.design``).

(a) ``stable-runner``: the most passively stable zero-slip runner at V = 2 with no damping,
    within K_leg 5–60, K_hip 0–2, m_T 0–0.95, r_gyr 0.1–0.6, c 0–1, w −0.2–0.2, R 0–0.5 and
    θ_CT 0.25–0.75 (the speed target V = 2 is an equality of the augmented Lagrangian, θ_CT a
    design variable), with the landing impulse ≥ ``--impulse-margin`` (default 10⁻³).
    Objective: the smooth upper bound ρ_32 of max |z| over the non-speed modes
    (``design.soft_spectral_radius``); the true max |z| is reported beside it.
(b) ``efficient-runner``: the least specific resistance at V = 2 with ρ_32 ≤ 0.95 and the same
    impulse limit, with d_leg 0–1, d_hip 0–1, T_T ±0.2 and l_θ ±0.3 free as well.  The
    objective is the energy *supplied* per weight and distance, (gravity + thrust + torso-torque
    work)/s from the stride's energy ledger (:func:`net_specific_resistance`): sin γ (eq 7)
    when l_θ = T_T = 0, and with the actuators free it still counts their work (γ alone could
    be driven below zero by l_θ's thrust).  On a cycle it equals the energy dissipated per
    distance (dampers, landing impulse, spring energy lost at take-off), so it is ≥ 0.
    Starts: ``--from-study stable-runner`` (no start has a cycle from the default guess with
    dampers on): the verified (a) cycles near V = 2 continued in the dampers by warm-started
    solves in geometric steps (:func:`homotopy_starts`), passed to ``design.optimise`` as the
    first cycles' guesses; ``--continue-from`` carries a saved history's final designs on.
(c1) ``stable-walker``: the most stable exact walker at step angle α0 = 0.3 (R, r_gyr, c, w,
    m_H free).
(c2) ``toe-off-walker``: the least toe-off energy per weight and step length of the exact
    walker on level ground powered by constant-energy toe-off pulses (:class:`ToeOffWalker`,
    McGeer 1988 §13–16), at V = 0.25 with ρ_32 ≤ 0.95; R, r_gyr, c, w, m_H, α0 and the pulse
    angle ε free.

Why the impulse limit, and its margin.  A zero-slip runner without dampers loses energy only
in the landing impulse; its symmetric cycles (time-reversal symmetry: w = 0) land with zero
impulse and are conservative (γ = 0).  An offset w ≠ 0 breaks the symmetry: the cycle then
lands with an impulse whose sign follows w's and is dissipative (γ ∝ impulse² > 0) — with
w > 0 the ground would have to pull (status *negative impulse*, refused).  Without a limit in
the loss, the gradient pointed across impulse = 0 and the lanes stalled at the symmetric
designs (every trial refused).  The margin 10⁻³ (units m √(g l0)) keeps the accepted designs
on the pushing side by far more than the stride's own allowance (−10⁻⁶) and by about three
typical steps' change of the impulse (in the 32-start run: median 3.8·10⁻⁴ per accepted step,
90th percentile 1.8·10⁻³; 18 of ~1000 trials were still refused as negative impulse, against
every trial of three lanes without the limit), while costing almost nothing: an impulse of 10⁻³ dissipates
~10⁻⁵ per stride (γ ~ 10⁻⁵), so a design at the margin is a conservative runner for every
practical purpose.  The limit is imposed on impulse/0.01 so that its penalty weighs like the
O(1) objective and speed target under one ρ.

Usage: ``python studies/design_studies.py <study> [--starts 8] [--near-default F]
[--box-starts N] [--steps 60] [--seed 0] [--lr 0.05] [--impulse-margin 1e-3]``.  Writes
``studies/results/design_<study>.npz`` / ``.json`` (the :class:`jaxgait.design.DesignResult`,
readable with ``DesignResult.load``) and prints a table of the starts' final designs.
``python studies/design_studies.py verify <study>`` re-solves every final design from the
model's default guess (not warm; ``gait.find_cycle``), traces the analysed start's root locus
in the pinned coordinate, records its cycle and a nonlinear simulation from a perturbed state:
``design_<study>_verify.json`` / ``.npz`` (what ``notebooks/design.ipynb`` plots).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgait import design, enable_compile_cache, gait, running, status_word, walking

RESULTS = pathlib.Path(__file__).parent / "results"

RUNNER_BOX = {"K_leg": (5.0, 60.0), "K_hip": (0.0, 2.0), "m_T": (0.0, 0.95),
              "r_gyr": (0.1, 0.6), "c": (0.0, 1.0), "w": (-0.2, 0.2), "R": (0.0, 0.5),
              "theta_ct": (0.25, 0.75)}
ACTIVE_BOX = dict(RUNNER_BOX, d_leg=(0.0, 1.0), d_hip=(0.0, 1.0), T_T=(-0.2, 0.2),
                  l_theta=(-0.3, 0.3))
WALKER_BOX = {"R": (0.0, 0.8), "r_gyr": (0.05, 0.5), "c": (0.1, 0.9), "w": (-0.1, 0.1),
              "m_H": (0.1, 0.9)}
TOE_OFF_BOX = dict(WALKER_BOX, alpha0=(0.1, 0.5), epsilon=(-0.3, 0.3))
#: the toe-off walker's speed target (units √(g l)): the default walker at α0 = 0.3 with
#: ε = 0 walks at 0.232 on level ground
WALKER_SPEED = 0.25
STUDIES = ("stable-runner", "efficient-runner", "stable-walker", "toe-off-walker")


def speed(sol, p):
    return sol.stride.speed


#: the landing-impulse limit is imposed in units of IMPULSE_SCALE (m √(g l0)), so that its
#: penalty weighs like the O(1) objective and speed target under one ρ
IMPULSE_SCALE = 0.01
#: default margin of ``impulse ≥ margin`` (units m √(g l0)); see the module docstring
IMPULSE_MARGIN = 1e-3


def impulse_limit(margin: float):
    """``impulse ≥ margin`` (the landing impulse of the stride, signed: negative = the ground
    would pull), scaled by IMPULSE_SCALE."""
    return design.at_least(lambda s, p: s.stride.impulse / IMPULSE_SCALE,
                           margin / IMPULSE_SCALE, f"impulse/{IMPULSE_SCALE:g}")


def net_specific_resistance(sol, p):
    """Energy supplied per unit weight and distance: (gravity + thrust + torso-torque work) / s
    from the stride's energy ledger; on a cycle it equals the energy dissipated (dampers,
    landing impulse, the leg spring's energy lost at take-off) per distance, and it is sin γ
    (eq 7) when l_θ = T_T = 0."""
    e = sol.stride.energy
    return (e["gravity"] + e["thrust"] + e["torso_torque"]) / sol.stride.s


class ToeOffParams(eqx.Module):
    """Parameters of :class:`ToeOffWalker`: the machine ``walker``, the toe-off energy per
    step ``energy`` (solved for) and the impulse's angle ``epsilon`` to the trailing leg
    (McGeer 1988 eq 120)."""

    walker: walking.WalkerParams = walking.WalkerParams()
    energy: jax.Array | float = 0.0
    epsilon: jax.Array | float = 0.0


class ToeOffStep(eqx.Module):
    """Outputs of one toe-off-powered step: next ``state``, period ``tau``, pre-transfer
    ``x_minus``, the toe-off impulse ``P`` ([normal, forward]), ``status``."""

    state: jax.Array
    tau: jax.Array
    x_minus: jax.Array
    P: jax.Array
    status: jax.Array


class ToeOffWalker(walking.ExactWalker):
    """The exact walker on level ground powered by *constant-energy* toe-off pulsing (McGeer
    1988 §13–16): at the start of each step (after support transfer, before the impulse: the
    reference point of eq 40) the trailing foot's centre of curvature receives the impulse of
    energy ``energy`` at angle ``epsilon`` to the trailing leg (eqs 32, 118–120:
    :func:`jaxgait.walking.impulse_from_energy`, so its magnitude varies with the leg speeds —
    the "strongly stabilising" spring-piston actuator of §13), then the exact stance of
    :func:`jaxgait.walking.exact_step` on γ = 0.  α0 pinned (step angle), the energy solved
    (the cycle equations: three in (Ω_C, Ω_F, E)).  A study model of this script (the library's
    walkers solve the slope)."""

    solved = "energy"
    param_names = walking.ExactWalker.param_names + ("epsilon",)

    def validate(self, params):
        if not isinstance(params, ToeOffParams):
            raise ValueError(f"params must be ToeOffParams, got {type(params).__name__}")
        dl = params.walker.delta_l
        if not isinstance(dl, jax.core.Tracer) and np.any(np.asarray(dl) != 0.0):
            raise ValueError("the exact walker does not model delta_l; it must be 0")
        return params

    def get_param(self, params, name):
        if name in ("energy", "epsilon"):
            return getattr(params, name)
        return getattr(params.walker, name)

    def set_param(self, params, name, value):
        if name in ("energy", "epsilon"):
            return eqx.tree_at(lambda q: getattr(q, name), params, value)
        return eqx.tree_at(lambda q: getattr(q.walker, name), params, value)

    def stride(self, x, params):
        p = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), params.walker)
        alpha, omega = x[0], x[1:]
        Gamma, G_a = walking.impulse_coupling(p, alpha, None, "stabilised")
        P = walking.impulse_from_energy(jnp.asarray(params.energy, float),
                                        jnp.asarray(params.epsilon, float),
                                        walking.trailing_angle(p, alpha), G_a, Gamma, omega)
        out = walking.exact_step(params.walker, x, 0.0, impulse=P, options=self.options)
        return out.state, ToeOffStep(out.state, out.tau, out.x_minus, P, out.status), out.status

    def default_guess(self, params, pinned_value=0.3):
        # the passive cycle at α0 (linearised) and its slope γ: the energy guess is the
        # gravity work per step there, γ·d (d the step length)
        x0, gamma = walking.ExactWalker.default_guess(self, params, pinned_value)
        return x0, gamma * step_length(params.walker, x0[0])


def step_length(w, alpha):
    """Distance the hip travels in a step: the foot centre rolls 2Rα, the hip swings
    2(1 − R) sin α about it."""
    return 2.0 * w.R * alpha + 2.0 * (1.0 - w.R) * jnp.sin(alpha)


def walker_speed(sol, p):
    return step_length(p.walker, sol.state[0]) / sol.stride.tau


def toe_off_resistance(sol, p):
    """Specific resistance of toe-off pulsing: energy per step / (weight × step length)."""
    return sol.solved / step_length(p.walker, sol.state[0])


def study(name: str, margin: float = IMPULSE_MARGIN):
    if name == "stable-runner":
        space = design.DesignSpace(running.running_model(), running.RunningParams.create(),
                                   RUNNER_BOX)
        return space, (lambda s, p: design.soft_spectral_radius(s)), \
            [design.equal(speed, 2.0, "V"), impulse_limit(margin)]
    if name == "efficient-runner":
        space = design.DesignSpace(running.running_model(), running.RunningParams.create(),
                                   ACTIVE_BOX)
        return space, net_specific_resistance, \
            [design.equal(speed, 2.0, "V"),
             design.at_most(lambda s, p: design.soft_spectral_radius(s), 0.95, "rho_32"),
             impulse_limit(margin)]
    if name == "stable-walker":
        space = design.DesignSpace(walking.ExactWalker(),
                                   walking.ExactWalkerParams(walker=walking.WalkerParams()),
                                   WALKER_BOX, pinned_value=0.3)
        return space, (lambda s, p: design.soft_spectral_radius(s)), []
    if name == "toe-off-walker":
        space = design.DesignSpace(ToeOffWalker(), ToeOffParams(), TOE_OFF_BOX)
        return space, toe_off_resistance, \
            [design.equal(walker_speed, WALKER_SPEED, "V"),
             design.at_most(lambda s, p: design.soft_spectral_radius(s), 0.95, "rho_32")]
    raise SystemExit(f"unknown study {name!r}")


#: the designs of the (b) study's homotopy starts: the new variables' values at the starts
#: (d_leg, d_hip, T_T, l_θ); d_leg = d_hip = 0 (the passive runner) is on the box's edge and
#: cannot be a start
#: cannot be a start.  Small: continued in geometric steps from 10⁻⁵ of these, every cycle near
#: V = 2 of the stable-runner study was lost between d_leg = d_hip ≈ 5·10⁻⁴ and 10⁻³ (its
#: speed moved by ~0.03 at 5·10⁻⁴ already: the cycle is very sensitive to damping there)
HOMOTOPY_VARIANTS = ((2e-4, 2e-4, 0.0, 0.0), (4e-4, 1e-4, 0.0, 0.0))


def _stack(trees):
    return jax.tree.map(lambda *a: jnp.stack([jnp.asarray(x, jnp.float64) for x in a]), *trees)


def homotopy_starts(space, source="stable-runner", speed_window=0.1, steps=8,
                    variants=HOMOTOPY_VARIANTS, first=1e-2, newton=None):
    """Starts of the (b) study by homotopy from converged passive cycles: the verified final
    designs of ``source`` (``design_<source>_verify.json`` / ``.npz``: re-solved cold) whose
    speed is within ``speed_window`` of 2 are continued in (d_leg, d_hip, T_T, l_θ) from 0
    (the passive runner) to each of ``variants`` in ``steps`` geometric steps (fractions
    ``first`` … 1 of the variant's values: the cycle is very sensitive to small damping — e.g.
    dV/dd_hip ≈ 87 at Table 1 — and equal steps of 1/8 lost every cycle), each step one
    batched ``gait.find_cycle`` warm from the previous step's cycles (the default guess finds
    no cycle there).  **Returns** ``(theta (N, d), state (N, n), solved (N,), log)``, only
    the continuations that kept a clean cycle at every step."""
    model = space.model
    with open(RESULTS / f"design_{source}_verify.json") as fh:
        ver = json.load(fh)
    cold = np.load(RESULTS / f"design_{source}_verify.npz")
    new = ("d_leg", "d_hip", "T_T", "l_theta")
    lanes = [d for d in ver["lanes"] if d["status"] == "converged"
             and abs(d["speed"] - 2.0) <= speed_window]
    theta0, x, g, src = [], [], [], []
    for d in lanes:
        for v in variants:
            base = dict(d["design"], **dict(zip(new, v)))
            theta0.append([base[n] for n in space.names])
            x.append(cold["cold_state"][d["start"]])
            g.append(cold["cold_solved"][d["start"]])
            src.append((d["start"], v))
    theta0, x, g = np.array(theta0), np.array(x), np.array(g)
    idx = [space.names.index(n) for n in new]
    ok = np.ones(len(theta0), bool)
    log = []
    newton = gait.NewtonOptions(max_iterations=50) if newton is None else newton
    for k, frac in enumerate(np.geomspace(first, 1.0, steps), start=1):
        th = theta0.copy()
        th[:, idx] *= frac
        prm, pin = zip(*(space.at(t) for t in th))
        sol = gait.find_cycle(model, _stack(prm), np.array(pin), guess=x, solved_guess=g,
                              driver="while", progress=False, newton=newton)
        st = np.asarray(sol.status)
        ok &= st == 0
        x = np.where(ok[:, None], np.asarray(sol.state), x)
        g = np.where(ok, np.asarray(sol.solved), g)
        log.append({"step": k, "fraction": float(frac),
                    "residual": np.asarray(sol.residual).tolist(),
                    "status": [status_word(int(v)) for v in st],
                    "max_abs_z": np.asarray(sol.modes.max_magnitude).tolist(),
                    "speed": np.asarray(sol.stride.speed).tolist(),
                    "gamma": np.asarray(sol.solved).tolist()})
        print(f"homotopy step {k}/{steps}: {ok.sum()}/{len(ok)} clean; max|z| "
              + " ".join(f"{v:.4f}" for v in log[-1]["max_abs_z"]), flush=True)
    meta = {"source": source, "lanes": [{"source_start": s_, "variant": list(v)}
                                        for s_, v in src], "kept": ok.tolist(), "steps": log}
    return theta0[ok], x[ok], g[ok], meta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    if argv is None:
        argv = sys.argv[1:]
    if argv and argv[0] == "verify":
        return verify(argv[1:])
    ap.add_argument("study", choices=STUDIES)
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--impulse-margin", type=float, default=IMPULSE_MARGIN)
    ap.add_argument("--newton-iterations", type=int, default=25,
                    help="max stride evaluations of each cycle solve (NewtonOptions)")
    ap.add_argument("--edge", type=float, default=0.01,
                    help="the default design is moved this fraction of the width inside the "
                         "box (a parameter at a bound, e.g. d_leg = 0, cannot be a start)")
    ap.add_argument("--box-starts", type=int, default=0,
                    help="further Latin-hypercube starts from the whole box (seed + 1)")
    ap.add_argument("--from-study", default=None, choices=STUDIES, metavar="STUDY",
                    help="starts by homotopy from STUDY's verified cycles near V = 2 "
                         "(homotopy_starts; for efficient-runner from stable-runner)")
    ap.add_argument("--continue-from", default=None, metavar="HISTORY",
                    help="start from the final designs and cycles of a saved history "
                         "(design.DesignResult .npz: its theta[-1], state, solved; the "
                         "optimiser's moments and multipliers start afresh)")
    ap.add_argument("--near-default", type=float, default=None, metavar="FRACTION",
                    help="start from the model's default design and Latin-hypercube samples "
                         "within ±FRACTION of the box width around it (random designs in the "
                         "whole box mostly have no cycle from the default guess)")
    a = ap.parse_args(argv)
    # the persistent compilation cache, as every other run (the order-2 executables reload
    # correctly: benchmarks/upstream/jax-persistent-cache-orc-recursion.md,
    # tests/compile/test_persistent_cache.py); before anything is compiled
    enable_compile_cache()
    space, objective, constraints = study(a.study, a.impulse_margin)
    RESULTS.mkdir(exist_ok=True)
    path = str(RESULTS / f"design_{a.study}")
    starts = a.starts
    guess = solved_guess = homotopy = None
    if a.from_study is not None:
        starts, guess, solved_guess, homotopy = homotopy_starts(space, a.from_study)
        with open(RESULTS / f"design_{a.study}_homotopy.json", "w") as fh:
            json.dump(dict(homotopy, starts=starts.tolist(), names=list(space.names)), fh,
                      indent=1)
        if not len(starts):
            raise SystemExit("no homotopy start kept its cycle")
    if a.continue_from is not None:
        prev = design.DesignResult.load(a.continue_from)
        if tuple(prev.names) != tuple(space.names):
            raise SystemExit(f"{a.continue_from} has the variables {prev.names}")
        starts, guess, solved_guess = prev.theta[-1], prev.state, prev.solved
        homotopy = dict(prev.meta.get("homotopy") or {}, continued_from=dict(
            path=a.continue_from, command=prev.meta.get("command"),
            steps_done=prev.meta.get("steps_done")))
    if a.near_default is not None:
        m = space.model
        d0 = np.array([space.pinned_value if n == m.pinned_name and space.pinned_value is not None
                       else (m.default_pinned if n == m.pinned_name
                             else float(m.get_param(space.base, n))) for n in space.names])
        lo = np.array([b[0] for b in space.bounds.values()])
        hi = np.array([b[1] for b in space.bounds.values()])
        half = a.near_default * (hi - lo)
        d0 = np.clip(d0, lo + a.edge * (hi - lo), hi - a.edge * (hi - lo))
        near = design.DesignSpace(m, space.base, {n: (max(lo[j] + 1e-3 * (hi[j] - lo[j]),
                                                          d0[j] - half[j]),
                                                      min(hi[j] - 1e-3 * (hi[j] - lo[j]),
                                                          d0[j] + half[j]))
                                                  for j, n in enumerate(space.names)},
                                  pinned_value=space.pinned_value)
        starts = np.concatenate([d0[None], near.sample(a.starts - 1, a.seed)])
    if a.box_starts:
        base = (space.sample(a.starts, a.seed) if isinstance(starts, int) else starts)
        starts = np.concatenate([base, space.sample(a.box_starts, a.seed + 1)])
    t0 = time.perf_counter()
    res = design.optimise(space, objective, constraints=constraints, starts=starts,
                          seed=a.seed, steps=a.steps, optimizer=optax.adam(a.lr), rho=20.0,
                          multiplier_every=10, order=2, history=path,
                          newton=gait.NewtonOptions(max_iterations=a.newton_iterations),
                          guess=guess, solved_guess=solved_guess)
    wall = time.perf_counter() - t0
    res.meta["wall_s"] = wall
    res.meta["command"] = " ".join(["python studies/design_studies.py"] + list(
        sys.argv[1:] if argv is None else argv))
    res.meta["impulse_margin"] = a.impulse_margin
    res.meta["lr"] = a.lr
    res.meta["newton_iterations"] = a.newton_iterations
    if homotopy is not None:
        res.meta["homotopy"] = homotopy
    res.save(path)
    names = list(res.names)
    head = " ".join(f"{n:>8}" for n in names)
    print(f"{a.study}: {res.theta.shape[1]} starts with a cycle "
          f"({len(res.meta['dropped_starts'])} dropped), {res.meta['steps_done']} steps, "
          f"{wall:.0f} s (compilation included)")
    print(f"{'start':>5} {head} {'objective':>10} {'max|z|':>8} "
          + " ".join(f"{c:>8}" for c in res.constraint_names) + "  status")
    for i in range(res.theta.shape[1]):
        vals = " ".join(f"{v:8.4f}" for v in res.theta[-1, i])
        cons = " ".join(f"{v:8.1e}" for v in res.constraints[-1, i])
        print(f"{i:>5} {vals} {res.objective[-1, i]:10.5f} {res.max_abs_z[-1, i]:8.4f} "
              f"{cons}  {status_word(int(res.status[i]))}")
    try:
        b = res.best()
        print(f"best feasible start {b}: objective {res.objective[-1, b]:.5f}, true max|z| "
              f"{res.max_abs_z[-1, b]:.5f}; design {res.design(b)}")
    except ValueError as e:
        print(f"no feasible start: {e}")
    print(f"history: {path}.npz / .json")
    return 0


def _model_params(space, theta):
    """Batched (params, pinned) of the designs θ (N, d)."""
    u = jnp.asarray(space.unconstrained(theta))
    return jax.vmap(space.params)(u)


def _lane(tree, i):
    return jax.tree.map(lambda a: a[i] if getattr(a, "ndim", 0) else a, tree)


def verify(argv) -> int:
    """``verify <study>``: re-solve every start's final design from the model's default guess
    (not warm, :func:`jaxgait.gait.find_cycle`), compare with the optimiser's warm cycle, and
    for the best start trace the root locus in the pinned coordinate (θ_CT / α0) and record
    its cycle (runner: one stride's trajectory) and an N-stride nonlinear simulation from a
    perturbed state; writes ``design_<study>_verify.json`` / ``.npz``."""
    ap = argparse.ArgumentParser(prog="design_studies.py verify")
    ap.add_argument("studies", nargs="+", choices=STUDIES)
    ap.add_argument("--locus-half-width", type=float, default=0.05)
    ap.add_argument("--locus-steps", type=int, default=24)
    ap.add_argument("--strides", type=int, default=200)
    ap.add_argument("--perturbation", type=float, default=1e-4)
    ap.add_argument("--skip", nargs="*", default=[],
                    choices=["simulation", "locus", "cycle", "design-verify"],
                    help="parts of the analysis to leave out (they compile their own programs)")
    ap.add_argument("--start", type=int, default=None, help="the start to analyse (default: "
                    "the best feasible one, else the one with the lowest final max|z|)")
    ap.add_argument("--history", nargs="*", default=None, metavar="PATH",
                    help="histories to verify (without .npz; default "
                         "studies/results/design_<study>); each writes PATH_verify.*")
    a = ap.parse_args(argv)
    for name in a.studies:
        for path in (a.history or [str(RESULTS / f"design_{name}")]):
            _verify_one(name, a, path[:-4] if path.endswith(".npz") else path)
    return 0


def _verify_one(name, a, path):
    t0 = time.perf_counter()
    a.study = name
    space, _, _ = study(a.study)
    res = design.DesignResult.load(path + ".npz")
    model = space.model
    theta = res.theta[-1]
    prm, pin = _model_params(space, theta)
    sol = gait.find_cycle(model, prm, pin if model.pinned is not None else None,
                          driver="while", progress=False)
    st = np.asarray(sol.status)
    z = np.asarray(sol.modes.eigenvalues)
    lab = np.asarray(sol.modes.labels)
    neutral = np.asarray(sol.modes.neutral)
    lanes = []
    for i in range(theta.shape[0]):
        speed_z = np.abs(z[i][lab[i] == 0]).tolist()
        d = {"start": i, "design": res.design(i), "status": status_word(int(st[i])),
             "warm_status": status_word(int(res.status[i])),
             "state_difference": float(np.max(np.abs(np.asarray(sol.state[i]) - res.state[i]))),
             "solved": float(sol.solved[i]), "solved_warm": float(res.solved[i]),
             "max_abs_z": float(sol.modes.max_magnitude[i]),
             "max_abs_z_warm": float(res.max_abs_z[-1, i]),
             "objective": float(res.objective[-1, i]),
             "constraints": dict(zip(res.constraint_names, map(float, res.constraints[-1, i]))),
             "eigenvalues": [[float(v.real), float(v.imag)] for v in z[i]],
             "labels": [model.mode_names[k] for k in lab[i]],
             "speed_mode_abs_z": speed_z,
             "neutral": neutral[i].tolist()}
        if isinstance(model, running.RunningModel):
            d.update(speed=float(sol.stride.speed[i]), impulse=float(sol.stride.impulse[i]),
                     gamma=float(sol.solved[i]))
        else:
            p_i = _lane(prm, i)
            d.update(speed=float(step_length(p_i.walker, sol.state[i][0]) / sol.stride.tau[i]),
                     solved=float(sol.solved[i]))
            if isinstance(model, ToeOffWalker):
                d.update(energy=float(sol.solved[i]), P=np.asarray(sol.stride.P[i]).tolist())
        lanes.append(d)
    ok = st == 0
    if "design-verify" not in a.skip:
        # the library's check (design.verify): re-solved from the default guess, and 200
        # strides from perturbations along the counting modes, the deviation measured
        # without the neutral speed mode (the simulation below measures |x_k − x*|)
        for i, d in enumerate(lanes):
            if int(res.status[i]) != 0:
                continue
            try:
                v = res.verify(i, space=space, strides=a.strides)
                d["design_verify"] = v.summary()
            except ValueError as e:
                d["design_verify"] = {"error": str(e)}
            keys = ("passed", "resolved_from_default_guess", "same_cycle",
                    "predicted_max_abs_z", "observed_rate", "observed", "error")
            brief = {k: d["design_verify"][k] for k in keys if k in d["design_verify"]}
            print(f"design.verify start {i}: {json.dumps(brief)}", flush=True)
    if a.start is not None:
        best = a.start
    else:
        try:
            best = res.best()
        except ValueError:
            best = int(np.argmin(np.where(ok, np.asarray(sol.modes.max_magnitude), np.inf)))
    out = {"study": a.study, "lanes": lanes, "analysed_start": best,
           "analysed_is_feasible": bool(res.feasible()[best])}
    arrays = {"cold_state": np.asarray(sol.state), "cold_solved": np.asarray(sol.solved),
              "warm_state": np.asarray(res.state), "warm_solved": np.asarray(res.solved)}

    def save():
        out["wall_s"] = time.perf_counter() - t0
        with open(path + "_verify.json", "w") as fh:
            json.dump(out, fh, indent=2)
        np.savez(path + "_verify.npz", **arrays)

    save()
    p_b, pin_b = _lane(prm, best), float(pin[best])
    if ok[best] and "simulation" not in a.skip:
        # nonlinear simulation from a perturbed cycle state: the deviation's decay per stride
        # against the largest |z| that counts
        x_star = np.asarray(sol.state[best])
        p_sim = (p_b if model.solved is None else
                 model.set_param(p_b, model.solved, jnp.asarray(float(sol.solved[best]))))

        @jax.jit
        def step(x):
            xn, _, st_ = model.stride(x, p_sim)
            return xn, st_

        rng = np.random.default_rng(0)
        dx = rng.normal(size=x_star.shape)
        if model.pinned is not None:
            dx[model.pinned] = 0.0
        x = x_star + a.perturbation * dx / np.linalg.norm(dx)
        dev, sts = [], []
        for _ in range(a.strides):
            xn, s_ = step(jnp.asarray(x))
            x = np.asarray(xn)
            sts.append(int(s_))
            dev.append(float(np.linalg.norm(x - x_star)))
            if int(s_) != 0 or not np.isfinite(dev[-1]):
                break
        dev = np.asarray(dev)
        arrays["simulation_deviation"] = dev
        k = len(dev)
        # decay rate: a straight line through log|Δx| over the strides above the rounding
        # floor (1e-12), skipping the first 5 (the faster modes' transient)
        sel = np.flatnonzero(dev > 1e-12)
        sel = sel[sel >= min(5, max(len(sel) - 5, 0))]
        rate = float(np.exp(np.polyfit(sel, np.log(dev[sel]), 1)[0])) if len(sel) >= 5 \
            else float("nan")
        out["simulation"] = {"strides": k, "last_status": status_word(sts[-1]),
                             "perturbation": a.perturbation,
                             "final_deviation": float(dev[-1]),
                             "rate_per_stride_fit": rate,
                             "max_abs_z_all_modes": float(np.max(np.abs(z[best]))),
                             "max_abs_z": float(sol.modes.max_magnitude[best])}
        save()
    if ok[best] and "locus" not in a.skip:
        try:
            pv = pin_b
            fam = gait.trace_family(model, model.pinned_name, pv - a.locus_half_width,
                                    pv + a.locus_half_width, p_b,
                                    max_steps=a.locus_steps)
            arrays.update(locus_p=np.asarray(fam.p), locus_eigenvalues=np.asarray(
                fam.eigenvalues), locus_labels=np.asarray(fam.labels),
                locus_neutral=np.asarray(fam.neutral), locus_solved=np.asarray(fam.solved))
            out["locus"] = {"param": model.pinned_name, "points": int(len(fam.p)),
                            "end": fam.end}
        except (ValueError, RuntimeError) as e:
            out["locus"] = {"error": str(e)}
        save()
    if ok[best] and "cycle" not in a.skip and isinstance(model, running.RunningModel):
            x_star = np.asarray(sol.state[best])
            traj = running.stride_trajectory(x_star, p_b.replace(gamma=float(sol.solved[best])))
            for key in ("t", "theta_c", "theta_f", "l_c", "hip", "stance_theta",
                        "swing_theta"):
                arrays[f"cycle_{key}"] = np.asarray(getattr(traj, key))
            arrays["cycle_phase"] = np.asarray(traj.phase == "stance")
            arrays["cycle_tau"] = np.array([traj.tau_b, traj.tau0])
            arrays["cycle_R"] = np.array(float(p_b.R))
    save()
    print(json.dumps({k: v for k, v in out.items() if k != "lanes"}, indent=1))
    print(f"{'start':>5} {'status':>10} {'|Δx|':>9} {'max|z|':>8} {'warm':>8} {'|z_speed|':>9}")
    for d in lanes:
        print(f"{d['start']:>5} {d['status']:>10} {d['state_difference']:9.1e} "
              f"{d['max_abs_z']:8.4f} {d['max_abs_z_warm']:8.4f} "
              f"{max(d['speed_mode_abs_z'] or [np.nan]):9.4f}")


if __name__ == "__main__":
    sys.exit(main())
