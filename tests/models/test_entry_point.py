"""A user's model through a ``jaxgait.models`` entry point, on the command line with no change
to ``jaxgait/cli/`` (issue 29): a throw-away installed package (a module and a
``*.dist-info`` with ``entry_points.txt``) in ``tmp_path``, put on the ``PYTHONPATH`` of a
subprocess that runs the command line (``jaxgait.cli.main``, as ``python -m jaxgait.cli``
does), registers the SLIP runner (the library's
:class:`jaxgait.slip.SlipModel`) under a name of its own, ``slip_ep``; ``cycle``, ``locus``
and ``sweep`` then run on it and are checked against the gait layer called directly
(:func:`jaxgait.gait.find_cycle`, :func:`jaxgait.gait.trace_family` on
:class:`~jaxgait.slip.SlipModel`, in the same process after the commands, so that one set of
compilations serves): the same Newton iterations and continuation steps, so equal to 1e-10
(the same programs on the same inputs)."""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

MODULE = '''
"""A user's package registering the SLIP runner as ``slip_ep`` (an entry point)."""
import math

from jaxgait.models import ModelSpec, Parameter
from jaxgait.slip import SlipModel, SlipParams

DEFAULTS = {"k": 20.0, "alpha0": 1.15, "E": 2.0}


def make(values):
    model = SlipModel()
    return model, model.validate(SlipParams(**{**DEFAULTS, **values}))


def spec():
    return ModelSpec(
        name="slip_ep", title="entry-point SLIP runner", citation="Seyfarth et al. 2002",
        parameters=(Parameter("k", "k", 20.0, 0.0, math.inf, False, False, "leg stiffness"),
                    Parameter("alpha0", "α0", 1.15, 0.0, math.pi / 2, False, False,
                              "touchdown angle"),
                    Parameter("E", "E", 2.0, 0.0, math.inf, False, False, "energy")),
        make=make)
'''


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A directory holding the package ``slip_ep_pkg`` and its distribution metadata."""
    d = tmp_path_factory.mktemp("site")
    (d / "slip_ep_pkg").mkdir()
    (d / "slip_ep_pkg" / "__init__.py").write_text(textwrap.dedent(MODULE))
    info = d / "slip_ep_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: slip-ep-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[jaxgait.models]\nslip_ep = slip_ep_pkg:spec\n")
    return d


#: one process: the three commands through the command line's ``main`` (its entry-point
#: discovery included), then the same computations by the gait layer directly, saved for
#: the test (one JAX start and one set of compilations instead of four)
SCRIPT = """
import json, sys
import numpy as np
from jaxgait.cli import main
from jaxgait.gait import find_cycle, trace_family
from jaxgait.slip import SlipModel, SlipParams

argvs, ref = json.loads(sys.argv[1]), sys.argv[2]
for argv in argvs:
    code = main(argv)
    print(json.dumps({"exit": code}), flush=True)
model = SlipModel()
c = find_cycle(model, SlipParams(21.0, 1.15, 2.0))
f = trace_family(model, "alpha0", 1.15, 1.16, SlipParams(21.0, 1.15, 2.0), max_steps=4)
k, a = np.meshgrid([19.0, 21.0], [1.14, 1.15], indexing="ij")
g = find_cycle(model, SlipParams(k.ravel(), a.ravel(), 2.0))
np.savez(ref, y=np.asarray(c.state), z=np.asarray(c.modes.eigenvalues), p=f.p,
         states=f.states, eig=f.eigenvalues, k=k.ravel(), a=a.ravel(),
         g_status=np.asarray(g.status), g_state=np.asarray(g.state),
         g_max=np.asarray(g.modes.max_magnitude))
"""


def _cli(site, argvs, cwd):
    """Run ``argvs`` (command lines) in one process; **returns** ``(their JSON outputs,
    the direct computations)``."""
    path = os.pathsep.join([str(ROOT), str(site)] + [p for p in os.environ.get(
        "PYTHONPATH", "").split(os.pathsep) if p])
    env = dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg")
    ref = pathlib.Path(cwd) / "ref.npz"
    p = subprocess.run([sys.executable, "-c", SCRIPT, json.dumps(argvs), str(ref)],
                       capture_output=True, text=True, env=env, cwd=cwd, timeout=900)
    assert p.returncode == 0, (p.stdout[-2000:], p.stderr[-3000:])
    lines = [json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith("{")]
    outs = lines[0::2]
    assert [ln["exit"] for ln in lines[1::2]] == [0] * len(argvs), p.stderr[-3000:]
    return outs, np.load(ref)


def test_cycle_locus_sweep_of_an_entry_point_model(site, tmp_path):
    from jaxgait.sweep import open_sweep

    out, store = tmp_path / "locus", tmp_path / "s.zarr"
    (r_cycle, r_locus, r_sweep), ref = _cli(site, [
        ["cycle", "--model", "slip_ep", "--set", "k=21", "--json"],
        ["locus", "--model", "slip_ep", "--param", "alpha0", "--from", "1.15", "--to", "1.16",
         "--steps", "4", "--set", "k=21", "--out", str(out), "--json"],
        ["sweep", "--model", "slip_ep", "--grid", "k=19:21:2", "--grid", "alpha0=1.14:1.15:2",
         "--cold", "--out", str(store), "--json"]], tmp_path)
    # cycle
    r = r_cycle
    assert r["model"] == "slip_ep" and r["status"] == "converged"
    assert abs(r["state"]["y_apex"] - float(ref["y"][0])) < 1e-10
    lam = complex(ref["z"][0])
    assert abs(complex(*r["eigenvalues"][0]) - lam) < 1e-10 and r["modes"] == ["height"]
    assert r["stable"] == (abs(lam) < 1)
    # locus: a few steps in the touchdown angle
    saved = np.load(out / "family.npz")
    assert r_locus["points"] == len(ref["p"]) == len(saved["p"]) >= 3
    np.testing.assert_allclose(saved["p"], ref["p"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(saved["states"], ref["states"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(saved["eigenvalues"], ref["eig"], rtol=0, atol=1e-10)
    assert {"root_locus.png", "cycle_outputs.png", "branch.npz"} <= set(r_locus["files"])
    # sweep: a 2 × 2 grid, every point from the default guess
    r = r_sweep
    assert r["complete"] and r["points"] == 4 and r["dimensions"] == {"k": 2, "alpha0": 2}
    ds = open_sweep(str(store))
    k, a = np.meshgrid(ds.k.values, ds.alpha0.values, indexing="ij")
    np.testing.assert_allclose(k.ravel(), ref["k"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.ravel(), ref["a"], rtol=0, atol=1e-15)
    # the same statuses (a failed point is data too: its state NaN in both) and cycles
    np.testing.assert_array_equal(ds.status.values.ravel(), ref["g_status"])
    assert np.sum(ref["g_status"] == 0) >= 3
    np.testing.assert_allclose(ds.state.values.reshape(4, -1), ref["g_state"], rtol=0,
                               atol=1e-10)
    np.testing.assert_allclose(ds.max_magnitude.values.ravel(), ref["g_max"], rtol=0,
                               atol=1e-10)
