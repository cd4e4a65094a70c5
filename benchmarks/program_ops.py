"""What the compiler is given: StableHLO operations of the runner's stride programs, by source.

For ``jit(stride)`` and ``jit(stride_and_jacobian)`` of the Table 1 biped, and the same
vmapped over 64 lanes, it lowers the program (no XLA compile), counts its StableHLO operations
and attributes each to the innermost ``jaxgait`` / ``continuation`` source line of its MLIR
location, reported as ``file:function`` (the phases' RK loops, event location, landing,
``_small``'s unrolled algebra, …), with trace + lower seconds.  Operation counts are
deterministic for a given JAX version; ``tests/running/test_program_size.py`` bounds them.

    python benchmarks/program_ops.py [--top 25] [--out FILE]
"""
from __future__ import annotations

import ast
import collections
import functools
import pathlib
import re
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import jaxgait  # noqa: E402,F401  (float64)
from jaxgait.running import default_params, stride, stride_and_jacobian  # noqa: E402
from _harness import parser, write_result  # noqa: E402

X_CYCLE = [0.45, 2.63587, 1.64802, -1.21773, 0.89712]
_OP = re.compile(r'^\s*(?:%[\w#:, %]+ = )?"?([a-z_]+\.[a-z_0-9.]+)"?[ (<{].*loc\((#loc\d+)\)\s*$')
_LOCDEF = re.compile(r"^(#loc\d+) = loc\((.*)\)\s*$")
_FILE = re.compile(r'"([^"]+\.py)":(\d+)')
_REF = re.compile(r"#loc\d+")


@functools.lru_cache(maxsize=None)
def _functions(path):
    """``[(first line, last line, qualified name)]`` of the functions in a source file."""
    tree = ast.parse(pathlib.Path(path).read_text())
    out = []

    def walk(node, prefix):
        for ch in ast.iter_child_nodes(node):
            if isinstance(ch, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = prefix + ch.name
                if not isinstance(ch, ast.ClassDef):
                    out.append((ch.lineno, ch.end_lineno, name))
                walk(ch, name + ".")
    walk(tree, "")
    return out


def _where(path, line):
    hits = [(b - a, n) for a, b, n in _functions(path) if a <= line <= b]
    return min(hits)[1] if hits else "<module>"


def op_counts(lowered):
    """``(total, Counter{"file:function": ops})`` of a lowered program."""
    txt = lowered.as_text(debug_info=True)
    defs = {}
    for line in txt.splitlines():
        m = _LOCDEF.match(line)
        if m:
            defs[m.group(1)] = m.group(2)

    @functools.lru_cache(maxsize=None)
    def source(ref, depth=0):
        body = defs.get(ref, "")
        for f, ln in _FILE.findall(body):
            p = pathlib.Path(f)
            if ROOT in p.parents and p.parts[-2] != "benchmarks":
                return f"{p.relative_to(ROOT)}:{_where(f, int(ln))}"
        if depth < 50:
            for r in _REF.findall(body):
                s = source(r, depth + 1)
                if s != "(outside jaxgait)":
                    return s
        return "(outside jaxgait)"

    counts = collections.Counter()
    total = 0
    for line in txt.splitlines():
        m = _OP.match(line)
        if not m or m.group(1).startswith(("func.", "builtin.")):
            continue
        total += 1
        counts[source(m.group(2))] += 1
    return total, counts


def programs():
    p = default_params()
    x = jnp.asarray(X_CYCLE)
    pb = jax.tree.map(lambda a: jnp.broadcast_to(a, (64,)), p)
    xb = jnp.broadcast_to(x, (64, 5))
    return {
        "jit(stride)": (jax.jit(stride), (x, p)),
        "jit(stride_and_jacobian)": (jax.jit(stride_and_jacobian), (x, p)),
        "jit(vmap(stride_and_jacobian)) 64 lanes": (jax.jit(jax.vmap(stride_and_jacobian)),
                                                    (xb, pb)),
    }


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--top", type=int, default=20, help="sources listed per program")
    a = ap.parse_args()
    res = {}
    for name, (f, args) in programs().items():
        t0 = time.perf_counter()
        low = f.lower(*args)
        dt = time.perf_counter() - t0
        total, counts = op_counts(low)
        res[name] = dict(ops=total, trace_lower_s=dt, by_source=dict(counts.most_common()))
        print(f"{name}: {total:,} StableHLO ops (trace + lower {dt:.1f} s)")
        for src, n in counts.most_common(a.top):
            print(f"  {n:7,d}  {100 * n / total:5.1f} %  {src}")
    write_result(a.out, res, indent=1)


if __name__ == "__main__":
    main()
