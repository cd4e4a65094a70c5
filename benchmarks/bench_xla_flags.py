"""XLA:CPU options against compile time and run time of the runner's stride programs.

Each setting is a fresh Python process (``XLA_FLAGS`` is read once per process) with the
persistent compilation cache off (``JAXGAIT_NO_COMPILE_CACHE=1``), settings alternating over
``--repeat`` rounds.  Per run, in process CPU time (what a 2-core CI pays) and wall time:

- ``jit(stride_and_jacobian)`` of the Table 1 biped: trace + lower, XLA compile, run time
  (median of 20 calls);
- ``jit(vmap(stride_and_jacobian))`` of 256 bipeds: compile, run time (median of 5 calls);
- the results of both, compared with the first setting's (they must agree to rounding).

Every setting includes ``--xla_cpu_use_fusion_emitters=false`` (:func:`jaxgait.enable_fast_compile`).
Prints a table of medians and ratios to the first setting; writes JSON.

    python benchmarks/bench_xla_flags.py --repeat 2
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from _harness import parser, write_result

BASE = "--xla_cpu_use_fusion_emitters=false"

SETTINGS = {
    "fast_compile": "",
    "opt_level_0": "--xla_backend_optimization_level=0",
    "opt_level_1": "--xla_backend_optimization_level=1",
    "no_expensive_llvm": "--xla_llvm_disable_expensive_passes=true",
    "split_1": "--xla_cpu_parallel_codegen_split_count=1",
    "no_region_analysis": "--xla_cpu_copy_insertion_use_region_analysis=false",
    "opt0_no_expensive": ("--xla_backend_optimization_level=0 "
                          "--xla_llvm_disable_expensive_passes=true"),
}

_WORKER = r"""
import json, sys, time
import jax, jax.numpy as jnp
import numpy as np
from jaxgait import running as R

cpu, wall = time.process_time, time.perf_counter
p = R.default_params()
x = jnp.array([0.45, 2.63587, 1.64802, -1.21773, 0.89712])
t, w = cpu(), wall(); lowered = jax.jit(R.stride_and_jacobian).trace(x, p).lower()
t_lower = cpu() - t
t, w = cpu(), wall(); compiled = lowered.compile(); t_compile, w_compile = cpu() - t, wall() - w
out = jax.block_until_ready(compiled(x, p))
runs = []
for _ in range(20):
    t = wall(); jax.block_until_ready(compiled(x, p)); runs.append(wall() - t)
rng = np.random.default_rng(0)
B = 256
ps = R.RunningParams.create(K_hip=rng.uniform(0.15, 0.25, B), K_leg=rng.uniform(18.0, 22.0, B))
xs = jnp.tile(x, (B, 1)) + 1e-3 * jnp.asarray(rng.standard_normal((B, 5)))
fb = jax.jit(jax.vmap(R.stride_and_jacobian))
t, w = cpu(), wall(); cb = fb.trace(xs, ps).lower().compile(); tb_compile, wb_compile = cpu() - t, wall() - w
outb = jax.block_until_ready(cb(xs, ps))
brun = []
for _ in range(5):
    t = wall(); jax.block_until_ready(cb(xs, ps)); brun.append(wall() - t)
flat = lambda o: np.concatenate([np.ravel(np.asarray(l, float)) for l in jax.tree.leaves(o)])
print(json.dumps({"sj_lower_cpu_s": t_lower, "sj_compile_cpu_s": t_compile,
                  "sj_compile_wall_s": w_compile, "sj_run_ms": 1e3 * float(np.median(runs)),
                  "batch_compile_cpu_s": tb_compile, "batch_compile_wall_s": wb_compile,
                  "batch_run_ms": 1e3 * float(np.median(brun)),
                  "one": flat(out).tolist(), "batch": flat(outb).tolist()}))
"""

KEYS = ("sj_lower_cpu_s", "sj_compile_cpu_s", "sj_compile_wall_s", "sj_run_ms",
        "batch_compile_cpu_s", "batch_compile_wall_s", "batch_run_ms")


def _run(name):
    flags = f"{BASE} {SETTINGS[name]}".strip()
    env = dict(os.environ, JAXGAIT_NO_COMPILE_CACHE="1", XLA_FLAGS=flags, JAX_ENABLE_X64="1")
    load = os.getloadavg()[0]
    proc = subprocess.run([sys.executable, "-c", _WORKER], env=env, capture_output=True,
                          text=True)
    if proc.returncode != 0:
        return {"setting": name, "flags": flags, "error": proc.stderr.strip()[-400:]}
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    r.update(setting=name, flags=flags, load=load)
    return r


def main():
    ap = parser(__doc__, out="xla_flags.json")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None, help="settings to run (default: all)")
    a = ap.parse_args()
    names = a.only or list(SETTINGS)
    runs = []
    for i in range(a.repeat):
        for name in names:
            r = _run(name)
            runs.append(r)
            if "error" in r:
                print(f"[{i + 1}/{a.repeat}] {name:20s} failed: {r['error']}", flush=True)
                continue
            print(f"[{i + 1}/{a.repeat}] {name:20s} load {r['load']:4.1f}  "
                  f"S+J compile {r['sj_compile_cpu_s']:6.1f} s CPU  run {r['sj_run_ms']:6.2f} ms  "
                  f"batch compile {r['batch_compile_cpu_s']:6.1f} s  run {r['batch_run_ms']:7.1f} ms",
                  flush=True)
    ok = [n for n in names if any(r["setting"] == n and "error" not in r for r in runs)]
    med = {n: {k: float(np.median([r[k] for r in runs if r["setting"] == n and "error" not in r]))
               for k in KEYS} for n in ok}
    ref = ok[0]
    first = {n: next(r for r in runs if r["setting"] == n and "error" not in r) for n in ok}
    diff = {n: {"one": float(np.nanmax(np.abs(np.subtract(first[n]["one"], first[ref]["one"])))),
                "batch": float(np.nanmax(np.abs(np.subtract(first[n]["batch"],
                                                            first[ref]["batch"]))))}
            for n in ok}
    print(f"\nmedians; ratio to {ref} in brackets")
    print(f"{'setting':20s} " + " ".join(f"{k:>22s}" for k in KEYS) + f" {'max|Δ| one/batch':>20s}")
    for n in ok:
        cells = [f"{med[n][k]:9.2f} ({med[n][k] / med[ref][k]:5.2f})".rjust(22) for k in KEYS]
        print(f"{n:20s} " + " ".join(cells) + f" {diff[n]['one']:9.1e}/{diff[n]['batch']:8.1e}")
    for r in runs:
        r.pop("one", None), r.pop("batch", None)
    res = {"base_flags": BASE, "settings": SETTINGS, "runs": runs, "median": med,
           "ratio_to_first": {n: {k: med[n][k] / med[ref][k] for k in KEYS} for n in ok},
           "max_abs_difference_to_first": diff}
    write_result(a.out, res, indent=1)


if __name__ == "__main__":
    main()
