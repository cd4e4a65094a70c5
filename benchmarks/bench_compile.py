"""Compile cost with and without :func:`jaxgait.enable_fast_compile` (XLA's CPU fusion emitters off).

Each run is a fresh Python process with the persistent compilation cache disabled
(``JAXGAIT_NO_COMPILE_CACHE=1``), so every program is compiled from scratch; runs alternate
between the two settings (``--repeat`` pairs) so that a change of machine load hits both alike.
Per run it measures, in **process CPU time** (all threads; steadier than wall time on a shared
machine, and what a 2-core CI pays):

- ``jit(stride_and_jacobian)`` of the Table 1 biped: trace + lower, and XLA compile;
- the compiled stride + Jacobian's run time (median of 20 calls);
- a first ``find_cycle`` of 8 bipeds (its Newton and finishing programs compiled), and a second
  call (run time only);

and it keeps the converged cycle so that the two settings' results can be compared (they must
agree to rounding).  Prints a table and writes ``benchmarks/results/compile.json`` with the
ratios (fast / default) and the machine's load average beside each run.

    python benchmarks/bench_compile.py --repeat 2
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from _harness import parser, write_result

_WORKER = r"""
import json, sys, time
import jaxgait
fast = jaxgait.enable_fast_compile() if sys.argv[1] == "fast" else False
import jax, jax.numpy as jnp
import numpy as np
from jaxgait import running as R

cpu = time.process_time
p = R.default_params()
x = jnp.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])
t = cpu(); lowered = jax.jit(R.stride_and_jacobian).trace(x, p).lower(); t_lower = cpu() - t
t = cpu(); compiled = lowered.compile(); t_compile = cpu() - t
jax.block_until_ready(compiled(x, p))
runs = []
for _ in range(20):
    t = time.perf_counter(); jax.block_until_ready(compiled(x, p)); runs.append(time.perf_counter() - t)
ps = jax.tree.map(lambda a: jnp.full((8,), a), p)
theta = jnp.full((8,), 0.45)
t = cpu(); sol = R.find_cycle(ps, theta, progress=False); jax.block_until_ready(sol.state)
t_first = cpu() - t
t = time.perf_counter(); sol = R.find_cycle(ps, theta, progress=False)
jax.block_until_ready(sol.state); t_second = time.perf_counter() - t
print(json.dumps({"fast": fast, "sj_lower_cpu_s": t_lower, "sj_compile_cpu_s": t_compile,
                  "sj_run_ms": 1e3 * float(np.median(runs)), "find_cycle_first_cpu_s": t_first,
                  "find_cycle_second_s": t_second,
                  "cycle": np.asarray(sol.state[0]).tolist(), "gamma": float(sol.gamma[0]),
                  "status": int(sol.status[0])}))
"""


def _run(setting):
    env = dict(os.environ, JAXGAIT_NO_COMPILE_CACHE="1")
    env.pop("JAXGAIT_NO_FAST_COMPILE", None)
    if "xla_cpu_use_fusion_emitters" in env.get("XLA_FLAGS", ""):
        raise SystemExit("unset XLA_FLAGS' xla_cpu_use_fusion_emitters to compare the settings")
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", _WORKER, setting], env=env, check=True,
                         capture_output=True, text=True).stdout.strip().splitlines()[-1]
    r = json.loads(out)
    r["setting"], r["load"] = setting, load
    return r


def main():
    ap = parser(__doc__, out="compile.json")
    ap.add_argument("--repeat", type=int, default=2, help="pairs of runs (default, fast)")
    a = ap.parse_args()
    runs = []
    for i in range(a.repeat):
        for setting in ("default", "fast"):
            r = _run(setting)
            runs.append(r)
            print(f"[{i + 1}/{a.repeat}] {setting:7s} load {r['load']:4.1f}  "
                  f"stride+Jac compile {r['sj_compile_cpu_s']:6.1f} s CPU  run {r['sj_run_ms']:5.2f} ms  "
                  f"first find_cycle {r['find_cycle_first_cpu_s']:6.1f} s CPU", flush=True)
    keys = ("sj_lower_cpu_s", "sj_compile_cpu_s", "sj_run_ms", "find_cycle_first_cpu_s",
            "find_cycle_second_s")
    med = {s: {k: float(np.median([r[k] for r in runs if r["setting"] == s])) for k in keys}
           for s in ("default", "fast")}
    d = [np.r_[r["cycle"], r["gamma"]] for r in runs if r["setting"] == "default"][0]
    f = [np.r_[r["cycle"], r["gamma"]] for r in runs if r["setting"] == "fast"][0]
    diff = float(np.max(np.abs(d - f)))
    print(f"\n{'median':28s} {'default':>10s} {'fast':>10s} {'fast/default':>13s}")
    for k in keys:
        print(f"{k:28s} {med['default'][k]:10.3f} {med['fast'][k]:10.3f} "
              f"{med['fast'][k] / med['default'][k]:13.2f}")
    print(f"cycle (state, γ) fast − default: max |Δ| = {diff:.1e}")
    res = {"runs": runs, "median": med,
           "ratio_fast_over_default": {k: med["fast"][k] / med["default"][k] for k in keys},
           "cycle_max_abs_difference": diff, "flag": "--xla_cpu_use_fusion_emitters=false"}
    write_result(a.out, res, indent=1)


if __name__ == "__main__":
    main()
