"""The store of lowered programs (``jaxgait._exported``): a warm process skips tracing.

Each check runs ``find_cycle`` of a cheap toy model (``tests/toy_models.py`` ``Bent``, a
nonlinear contraction: a few Newton trials) in fresh processes that share one temporary
compilation cache.  The Newton pieces the work queue compiles (``newton_init``, ``newton_step``,
``newton_finish``) are wrapped in counters: their Python bodies run only while a program is
traced, so the counts say which process traced.  Independent references: a process with the
store off (``JAXGAIT_NO_EXPORT_CACHE=1``) traces and compiles the programs itself; the warm
process's cycles, eigenvalues and Jacobians must equal it bit for bit (the stored program is
the same StableHLO, compiled with the same options), and the cycles must be fixed points of
the toy map evaluated in NumPy (to 1e-9: Newton stops once max|S(x) − x| < 1e-10, and the
map is a contraction, so the fixed-point error is of that order).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
TESTS = os.path.dirname(HERE)

SCRIPT = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import jaxgait
    jaxgait.enable_compile_cache(sys.argv[1], min_compile_time_secs=0)
    import jaxgait._exported as E
    E.STORABLE_MODULES.append("toy_models")  # the toys' source is fixed while the test runs
    import jaxgait.gait._queue as Q
    from jaxgait.gait import find_cycle
    from toy_models import B, Bent
    calls = {}
    def counted(name, f):
        def g(*a, **k):
            calls[name] = calls.get(name, 0) + 1
            return f(*a, **k)
        return g
    for name in ("newton_init", "newton_step", "newton_finish"):
        setattr(Q, name, counted(name, getattr(Q, name)))
    p = B(a=np.array([0.1, -0.3, 0.35]), b=np.array([0.2, 0.5, -0.4]))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        c = find_cycle(Bent(), p, progress=False)
    print(json.dumps({"calls": calls, "warnings": [str(x.message) for x in w],
                      "state": np.asarray(c.state).tolist(),
                      "status": np.asarray(c.status).tolist(),
                      "jac": np.asarray(c.jacobian).tolist(),
                      "eig": np.asarray(c.modes.eigenvalues).real.tolist()}))
""")


def _run(cache, _script=SCRIPT, **env_extra):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [TESTS] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    env.pop("JAXGAIT_NO_EXPORT_CACHE", None)
    env.pop("JAXGAIT_NO_COMPILE_CACHE", None)
    env.update(env_extra)
    r = subprocess.run([sys.executable, "-c", _script, str(cache)], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def _exports(cache):
    d = os.path.join(cache, "jaxgait-exports")
    return sorted(os.listdir(d)) if os.path.isdir(d) else []


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    cache = tmp_path_factory.mktemp("xla")
    off = _run(tmp_path_factory.mktemp("xla_off"), JAXGAIT_NO_EXPORT_CACHE="1")
    cold = _run(cache)
    files = _exports(cache)
    warm = _run(cache)
    return cache, off, cold, files, warm


def test_a_warm_process_traces_nothing_and_agrees_bit_for_bit(runs):
    cache, off, cold, files, warm = runs
    # the counters work: without stored programs every piece is traced
    assert set(off["calls"]) == set(cold["calls"]) == {"newton_init", "newton_step",
                                                        "newton_finish"}
    assert len(files) == 3  # init, step, finish (Bent has no phases)
    assert warm["calls"] == {} and warm["warnings"] == []
    for key in ("state", "status", "jac", "eig"):
        assert warm[key] == off[key] == cold[key], key
    # and the cycles are the toy map's fixed points (NumPy)
    x = np.array(warm["state"])
    a, b = np.array([0.1, -0.3, 0.35]), np.array([0.2, 0.5, -0.4])
    xn = np.stack([0.5 * x[:, 0] + a * np.sin(x[:, 1]) + b,
                   0.3 * x[:, 1] + 0.4 * np.tanh(x[:, 0]) + a * b], axis=1)
    assert warm["status"] == [0, 0, 0]
    np.testing.assert_allclose(xn, x, rtol=0, atol=1e-9)


def test_a_damaged_program_is_reported_and_traced_again(runs):
    cache, off, cold, files, warm = runs
    path = os.path.join(cache, "jaxgait-exports", files[0])
    with open(path, "r+b") as f:
        f.seek(-20, os.SEEK_END)
        f.write(b"\x00" * 20)
    again = _run(cache)
    assert any("ignoring the stored program" in w and "checksum" in w
               for w in again["warnings"]), again["warnings"]
    assert sum(again["calls"].values()) == 1  # only the damaged one was traced again
    for key in ("state", "status", "jac", "eig"):
        assert again[key] == off[key], key
    assert _exports(cache) == files  # and stored again, intact
    assert _run(cache)["calls"] == {}


def test_the_key_follows_the_library_source_and_refuses_addresses(monkeypatch):
    from jaxgait import _exported

    k = _exported.program_key("step", 8, (1.0, "a"))
    assert k == _exported.program_key("step", 8, (1.0, "a"))
    assert k != _exported.program_key("step", 64, (1.0, "a"))
    monkeypatch.setattr(_exported, "_library_digest", lambda: "edited")
    assert k != _exported.program_key("step", 8, (1.0, "a"))
    assert _exported.program_key("step", lambda x: x) is None


def test_only_models_of_the_library_key_a_stored_program():
    """A model class defined outside jaxgait (a user's file, a notebook cell) could be edited
    under the same name: its programs are never stored.  Two built-in models that differ only
    in a static field (the iteration variant's energy ledger off) have different keys."""
    from toy_models import Bent

    from jaxgait import _exported
    from jaxgait.running import RunningModel

    assert _exported.model_part(Bent()) is None
    m = RunningModel()
    assert _exported.model_part(m) is not None
    assert _exported.model_part(m) == _exported.model_part(RunningModel())
    assert _exported.model_part(m) != _exported.model_part(m.for_iterations())


FAMILY_SCRIPT = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import jaxgait
    jaxgait.enable_compile_cache(sys.argv[1], min_compile_time_secs=0)
    import jaxgait._exported as E
    E.STORABLE_MODULES.append("toy_models")
    import continuation._palc as C
    from jaxgait.gait import trace_family
    from toy_models import Affine, P
    calls = []
    impl = C._correct_impl
    def counted(*a, **k):
        calls.append(1)
        return impl(*a, **k)
    C._correct_impl = counted
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        fam = trace_family(Affine(), "a", 0.0, -1.5, P(a=0.2, q=0.5, b0=1.0, b1=-2.0),
                           ds=0.1, max_steps=40)
    print(json.dumps({"traced": len(calls), "warnings": [str(x.message) for x in w],
                      "p": fam.p.tolist(), "states": fam.states.tolist(),
                      "eig": np.abs(fam.eigenvalues).tolist(),
                      "special": [(s.kind, s.p) for s in fam.branch.special_points]}))
""")


def test_a_warm_process_does_not_trace_a_family_corrector_again(tmp_path):
    """The continuation corrector of a family (``jit_program`` hook of the gait layer's
    residual) goes through the store: a warm process traces it no more (its Python body,
    ``continuation._palc._correct_impl``, counted) and the family — points, cycles,
    multipliers, located special points — equals, bit for bit, a process's with the store off;
    the flip is where the affine map's multiplier ``a`` is −1 (to the locator's 1e-9)."""
    def run(cache, **env):
        return _run(cache, _script=FAMILY_SCRIPT, **env)

    off = run(tmp_path / "off", JAXGAIT_NO_EXPORT_CACHE="1")
    cold = run(tmp_path / "on")
    warm = run(tmp_path / "on")
    assert off["traced"] >= 1 and cold["traced"] >= 1
    assert warm["traced"] == 0 and warm["warnings"] == []
    for key in ("p", "states", "eig", "special"):
        assert warm[key] == off[key] == cold[key], key
    flips = [p for kind, p in warm["special"] if kind == "flip"]
    assert len(flips) == 1 and abs(flips[0] + 1.0) < 1e-9
