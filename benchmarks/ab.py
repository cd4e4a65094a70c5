"""Same-run A/B of the steady-cycle batch against another git revision, in one command.

``python benchmarks/ab.py REV`` checks ``REV`` (default ``main``) out into a temporary
``git worktree``, then times ``jaxgait.running.find_cycle`` of the same random bipeds with this
checkout (A) and that revision (B), each in its own worker process, alternating A B A B … (see
``bench_running.compare_cycles``), prints both medians and the A/B time ratio (< 1: this
checkout is faster) and writes them as JSON (``--out``).  The worktree is removed afterwards.

This is the guard for changes to ``hybrid/``, ``gait/``, ``running/`` and ``walking/``: run it
against the previous main before such a change lands and quote the ratio.

Usage: ``python benchmarks/ab.py [REV] [--cycles N] [--rounds R] [--seed S]
[--use-compile-cache] [--out FILE]``.
"""
from __future__ import annotations

import pathlib
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from _harness import parser, write_result  # noqa: E402


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("rev", nargs="?", default="main", help="git revision B (default: main)")
    ap.add_argument("--cycles", type=int, default=2000, help="bipeds per timed call")
    ap.add_argument("--rounds", type=int, default=3, help="timed calls per side")
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0, help="NumPy seed of the random bipeds")
    ap.add_argument("--use-compile-cache", action="store_true",
                    help="both sides with jaxgait's persistent compilation cache on (and so "
                    "the store of lowered programs, where a side has it)")
    a = ap.parse_args()
    for name in ("cycles", "rounds", "chunk_size"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be a positive integer")
    try:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify",
                              a.rev + "^{commit}"], capture_output=True, text=True,
                             check=True).stdout.strip()
    except subprocess.CalledProcessError:
        ap.error(f"rev {a.rev!r}: not a git revision of this repository")
    if a.out is not None:
        out = pathlib.Path(a.out)
        if out.is_dir() or not out.parent.is_dir():
            ap.error(f"--out {a.out}: not a file in an existing folder")

    from bench_running import compare_cycles  # imports jax: after the checks

    with tempfile.TemporaryDirectory(prefix="jaxgait-ab-") as tmp:
        wt = pathlib.Path(tmp) / "B"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet",
                        str(wt), sha], check=True)
        try:
            print(f"A: this checkout; B: {a.rev} ({sha[:10]}); {a.cycles} bipeds, seed "
                  f"{a.seed}, {a.rounds} rounds", flush=True)
            res = compare_cycles(wt, a.cycles, a.chunk_size, a.rounds, a.use_compile_cache,
                                 population=a.cycles, seed=a.seed)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                           check=False)
    res["other"]["rev"] = a.rev
    # no machine paths in what is written: the sides by their revisions
    res["this"]["root"], res["other"]["root"] = "(this checkout)", f"(git worktree of {a.rev})"
    for side in ("this", "other"):
        res[side].pop("jaxgait_file", None)
    print(f"median A {res['this']['median_s']:.2f} s, B {res['other']['median_s']:.2f} s: "
          f"A/B time ratio {res['time_ratio']:.3f}; converged A {res['this']['converged']}, "
          f"B {res['other']['converged']}; max |dx| {res['max_state_diff']} over "
          f"{res['converged_in_both']} lanes converged in both", flush=True)
    write_result(a.out, res, indent=1)


if __name__ == "__main__":
    main()
