"""``jaxgait optimise`` (in-process, as tests/cli/test_cli.py): one tiny walker problem (2
starts, 3 steps) run through the command with its verification; usage errors exit 2 before
any computing; a ``--spec`` file (TOML or JSON) gives the same problem as the same flags."""
from __future__ import annotations

import contextlib
import io
import json
import os

import numpy as np
import pytest

from jaxgait import design
from jaxgait.cli import build_parser, main
from jaxgait.cli._optimise import problem

FLAGS = ["optimise", "--model", "walking", "--minimise", "gamma", "--bound", "alpha0=0.25:0.35",
         "--at-most", "gamma=0.2", "--set", "m_H=0.6", "--starts", "2", "--steps", "3",
         "--seed", "1", "--rho", "100", "--learning-rate", "0.1"]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def walker(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("optimise") / "history")
    rc, out, err = _run(FLAGS + ["--out", path, "--json"])
    return rc, json.loads(out), path


def test_walker_problem_json_and_history(walker):
    """The best design lies in the box, its recorded γ is the cycle's at that design (the
    verification re-solved it from the default guess and simulated it: statuses in words),
    and the history on disk is the run's."""
    rc, r, path = walker
    assert {"model", "objective", "constraints", "best", "verification", "starts",
            "steps_done", "statuses", "dropped_starts", "history"} <= set(r)
    b, v = r["best"], r["verification"]
    assert r["model"] == "walking" and r["steps_done"] == 3 and r["starts"] == 2
    assert 0.25 < b["design"]["alpha0"] < 0.35 and b["status"] == "converged"
    assert r["statuses"] == {"converged": 2}
    assert r["objective"] == {"name": "gamma", "sense": "minimise",
                              "value": pytest.approx(b["solved"]["gamma"], abs=1e-12)}
    assert r["constraints"][0]["met"] and r["constraints"][0]["kind"] == "le"
    assert v["resolved_from_default_guess"] == "converged" and v["same_cycle"]
    assert v["observed"] == ("decays" if v["claimed"] == "stable" else "grows")
    assert abs(v["observed_rate"] - v["predicted_max_abs_z"]) < 1e-2
    assert rc == (0 if b["feasible"] and v["passed"] else 1)
    res = design.DesignResult.load(path)
    assert res.theta.shape == (4, 2, 1) and res.meta["seed"] == 1
    np.testing.assert_allclose(res.theta[-1, b["start"], 0], b["design"]["alpha0"], rtol=1e-15)


def test_sigterm_keeps_the_history(tmp_path, monkeypatch, sigterm_self):
    """A SIGTERM after the first step (as ``kill`` or a batch scheduler sends it): the
    optimiser's history so far is kept at --out, one line says so, exit 143.  The walker
    fixture's problem, so that its compilations serve."""
    from jaxgait.design import _optimise

    real = _optimise.progress_bar

    class Bar:  # the steps' progress bar, with the signal sent before the second step
        def __init__(self, it, **kw):
            self.bar = real(it, **kw)

        def __iter__(self):
            for i, k in enumerate(self.bar):
                if i == 1:
                    sigterm_self()
                yield k

        def __getattr__(self, name):
            return getattr(self.bar, name)

    monkeypatch.setattr(_optimise, "progress_bar", Bar)
    path = str(tmp_path / "history")
    rc, out, err = _run(FLAGS + ["--out", path, "--json"])
    assert rc == 143 and out == "", err[-2000:]
    lines = [ln for ln in err.splitlines() if "interrupted" in ln]
    assert lines == [f"jaxgait optimise: interrupted (SIGTERM) — 1 of 3 steps; the history is "
                     f"in {path}.npz"], err[-2000:]
    res = design.DesignResult.load(path)
    assert res.meta["steps_done"] == 1 and res.theta.shape == (2, 2, 1)


@pytest.mark.parametrize("argv, words", [
    (["--bound", "alpha0=0.2:1.5"], ["alpha0", "(0, 1)"]),  # outside the allowed range
    (["--bound", "alpha0=0.4:0.3"], ["alpha0", "LOW must be < HIGH"]),
    (["--bound", "K_leg=1:2"], ["K_leg", "m_H"]),  # not a walker parameter: lists them
    (["--bound", "delta_l=0:0.1"], ["delta_l", "alpha0"]),  # not modelled by the exact walker
    (["--at-most", "speedy=1"], ["speedy", "soft_radius"]),  # unknown quantity: lists them
    (["--starts", "0"], ["--starts", ">= 1"]),
    (["--theta-ct", "0.4"], ["--theta-ct", "alpha0"]),
    (["--set", "m_H=2"], ["m_H"]),
    (["--out", "no_such_dir/h"], ["no_such_dir", "does not exist"]),
])
def test_usage_errors_exit_2(argv, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(FLAGS + argv)
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("argv, words", [
    (["optimise", "--minimise", "gamma", "--bound", "K_leg=-5:60"], ["K_leg", "(0, inf)"]),
    (["optimise", "--minimise", "gamma", "--bound", "gamma=0:1"], ["gamma", "solved"]),
    (["optimise", "--minimise", "gamma", "--bound", "mu=0.1:1"], ["mu", "K_leg"]),
    (["optimise", "--minimise", "gamma"], ["--bound"]),
    (["optimise", "--bound", "K_leg=5:60"], ["--minimise"]),
])
def test_running_usage_errors_exit_2(argv, words):
    rc, out, err = _run(argv)
    assert rc == 2 and out == "" and all(w in err for w in words), err


_TOML = """model = "walking"
minimise = "gamma"
starts = 2
steps = 3
seed = 1
rho = 100
learning_rate = 0.1
[bounds]
alpha0 = [0.25, 0.35]
[set]
m_H = 0.6
[at_most]
gamma = 0.2
"""


def test_spec_file_gives_the_same_problem_as_the_flags(tmp_path):
    """TOML and JSON spec files with the keys of FLAGS parse to the same problem; a flag given
    beside a file overrides it."""
    ap = build_parser("walking")
    flags = problem(ap.parse_args(FLAGS))
    toml = tmp_path / "p.toml"
    toml.write_text(_TOML)
    js = tmp_path / "p.json"
    js.write_text(json.dumps({"model": "walking", "minimise": "gamma", "starts": 2, "steps": 3,
                              "seed": 1, "rho": 100, "learning_rate": 0.1,
                              "bounds": {"alpha0": [0.25, 0.35]}, "set": {"m_H": 0.6},
                              "at_most": {"gamma": 0.2}}))
    for f in (toml, js):
        assert problem(ap.parse_args(["optimise", "--spec", str(f)])) == flags
    over = problem(ap.parse_args(["optimise", "--spec", str(toml), "--steps", "7"]))
    assert over.steps == 7 and over.bounds == flags.bounds
    bad = tmp_path / "bad.toml"
    bad.write_text(_TOML + "stepz = 3\n")
    rc, out, err = _run(["optimise", "--spec", str(bad)])
    assert rc == 2 and "stepz" in err
