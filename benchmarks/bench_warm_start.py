"""Cold and warm `jaxgait cycle`, with and without the store of lowered programs (issue 27.3).

Each run is a fresh process (``python -m jaxgait.cli cycle --json [ARGS]``) with its own
persistent compilation cache in a temporary directory: per round, the store off
(``JAXGAIT_NO_EXPORT_CACHE=1``: what the library did before, trace + lower + cache lookup)
cold then warm, and the store on cold then warm, alternating so that the machine's drift falls
on both.  The outputs of every run must be identical (the JSON report, byte for byte).
Prints a table of wall seconds and writes JSON (``--out``).

    python benchmarks/bench_warm_start.py --rounds 2 --out benchmarks/results/warm_start.json
    python benchmarks/bench_warm_start.py --args "--set mu=0.6"
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(cache, store, args):
    env = dict(os.environ, JAXGAIT_COMPILE_CACHE=cache,
               PYTHONPATH=os.pathsep.join([ROOT] + [p for p in os.environ.get(
                   "PYTHONPATH", "").split(os.pathsep) if p]))
    env.pop("JAXGAIT_NO_COMPILE_CACHE", None)
    env.pop("JAXGAIT_NO_EXPORT_CACHE", None)
    if not store:
        env["JAXGAIT_NO_EXPORT_CACHE"] = "1"
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "jaxgait.cli", "cycle", "--json", *args],
                       env=env, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"jaxgait cycle failed ({r.returncode}): {r.stderr[-2000:]}")
    return wall, r.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--warm", type=int, default=2, help="warm runs per cold one")
    ap.add_argument("--args", default="", help="extra arguments of `jaxgait cycle`")
    ap.add_argument("--out", default=None, help="JSON file to write")
    a = ap.parse_args(argv)
    extra = shlex.split(a.args)
    times = {(s, k): [] for s in ("off", "on") for k in ("cold", "warm")}
    outputs = set()
    for rnd in range(a.rounds):
        for store in (False, True):
            name = "on" if store else "off"
            with tempfile.TemporaryDirectory(prefix="jaxgait-warm-") as cache:
                wall, out = _run(cache, store, extra)
                times[name, "cold"].append(wall)
                outputs.add(out)
                print(f"round {rnd + 1} store {name:3s} cold {wall:7.1f} s", flush=True)
                for _ in range(a.warm):
                    wall, out = _run(cache, store, extra)
                    times[name, "warm"].append(wall)
                    outputs.add(out)
                    print(f"round {rnd + 1} store {name:3s} warm {wall:7.1f} s", flush=True)
    med = {f"{s}_{k}": statistics.median(v) for (s, k), v in times.items()}
    print(f"\n`jaxgait cycle --json {a.args}` wall seconds (medians), fresh processes")
    print(f"{'':12s}{'store off':>12s}{'store on':>12s}{'on / off':>10s}")
    for k in ("cold", "warm"):
        print(f"{k:12s}{med['off_' + k]:12.1f}{med['on_' + k]:12.1f}"
              f"{med['on_' + k] / med['off_' + k]:10.2f}")
    print(f"outputs identical across all runs: {len(outputs) == 1}")
    record = {"benchmark": "warm_start", "date": datetime.date.today().isoformat(),
              "args": a.args, "rounds": a.rounds, "warm_per_cold": a.warm,
              "times_s": {f"{s}_{k}": v for (s, k), v in times.items()}, "medians_s": med,
              "outputs_identical": len(outputs) == 1, "cpus": os.cpu_count(),
              "platform": platform.platform(), "python": platform.python_version()}
    if a.out:
        with open(a.out, "w") as f:
            json.dump(record, f, indent=1)
    if len(outputs) != 1:
        raise SystemExit("the runs' outputs differ")


if __name__ == "__main__":
    main()
