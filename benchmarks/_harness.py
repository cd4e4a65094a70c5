"""What every benchmark script shares: its arguments' common part, the machine it ran on, and
the JSON file it writes.

    from _harness import parser, write_result

    ap = parser(__doc__, out="locus.json")      # --out FILE.json (default results/locus.json)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    ...
    write_result(a.out, {"branches": ...})      # + "meta": machine, versions, git, date

The scripts are run as ``python benchmarks/NAME.py`` (their folder first on ``sys.path``), so
they import this module as ``_harness``.  It imports nothing of jaxgait at import time, so a
script's ``--help`` stays fast.
"""
from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import pathlib
import platform
import subprocess
import sys

#: where the benchmarks' results live (``--out``'s default folder)
RESULTS = pathlib.Path(__file__).resolve().parent / "results"
ROOT = RESULTS.parents[1]


def parser(doc: str | None, *, out: str | None = None, out_help: str | None = None,
           **kwargs) -> argparse.ArgumentParser:
    """An :class:`argparse.ArgumentParser` described by the first line of ``doc`` (the
    script's docstring), with ``--out FILE`` (JSON; default ``results/<out>``, or none when
    ``out`` is None; ``out_help`` replaces the default's description)."""
    lines = (doc or "").strip().splitlines()
    ap = argparse.ArgumentParser(description=lines[0] if lines else None, **kwargs)
    default = str(RESULTS / out) if out is not None else None
    what = out_help or (f"default: results/{out}" if out else "default: print only")
    ap.add_argument("--out", default=default, metavar="FILE",
                    help=f"JSON file written at the end ({what})")
    return ap


def _git(*args) -> str | None:
    try:
        r = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                           timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def machine() -> dict:
    """Where and when the numbers were measured: CPU count, platform, processor, Python, the
    jax / jaxlib / jaxgait versions, the accelerator kind, the git revision (with ``dirty``:
    uncommitted changes) and the UTC date."""
    meta = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "cpu_count": os.cpu_count(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version()}
    try:
        meta["load_average_1_5_15"] = list(os.getloadavg())
    except OSError:
        pass
    for name in ("jax", "jaxlib", "jaxgait"):  # (the installed versions; nothing imported)
        try:
            meta[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            meta[name] = None
    if "jaxgait" in sys.modules:  # the one imported (a checkout on PYTHONPATH, say)
        meta["jaxgait"] = sys.modules["jaxgait"].__version__
    if "jax" in sys.modules:  # the accelerator, where the script has started jax
        meta["device"] = sys.modules["jax"].devices()[0].device_kind
    rev = _git("rev-parse", "HEAD")
    if rev is not None:
        meta["git"] = rev
        meta["dirty"] = bool(_git("status", "--porcelain", "--untracked-files=no"))
    return meta


def _plain(v):
    """JSON for complex numbers (``[re, im]``), numpy scalars and arrays, sets and tuples (and
    anything else by ``str``)."""
    if isinstance(v, complex):
        return [v.real, v.imag]
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, (set, tuple)):
        return list(v)
    return str(v)


def write_result(path, result: dict, *, indent: int = 2, quiet: bool = False) -> dict:
    """Write ``result`` with its ``meta`` (:func:`machine`) as JSON to ``path`` (its folder
    created; nothing written when ``path`` is None) and say where (unless ``quiet``: a long
    run saving what it has measured so far); **returns** what was written.  A ``meta`` the
    script already put in ``result`` is kept, the machine's keys added to it."""
    out = dict(result)
    out["meta"] = {**machine(), **dict(result.get("meta") or {})}
    if path is None:
        return out
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=indent, default=_plain) + "\n")
    if not quiet:
        print(f"wrote {path}", flush=True)
    return out
