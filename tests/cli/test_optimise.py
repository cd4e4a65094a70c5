"""``jaxgait optimise`` (in-process, as tests/cli/test_cli.py): one tiny walker problem (3
starts, one dropped; 3 steps) run through the command with its verification; usage errors exit
2 before any computing; a ``--spec`` file (TOML or JSON) gives the same problem as the same
flags."""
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

#: the problem of tests/gait/test_design.py's ``run`` fixture (the default walker, α0 in
#: (0.05, 0.95), minimise γ subject to γ = 0.1, ρ = 1e3, first order, 3 starts): the same
#: compiled loss-and-gradient program, which the suite's persistent compilation cache serves
#: here (a problem of its own compiled its own, ~40 s); 3 steps, Adam (the command's).  Of
#: seed 7's three starts one has no cycle from the default guess (dropped, reported), and 3
#: steps do not reach the target (the AL's penalty alone leaves |γ − 0.1| ≈ 1/ρ): the report
#: of an unmet equality is checked against its definition
FLAGS = ["optimise", "--model", "walking", "--minimise", "gamma", "--bound", "alpha0=0.05:0.95",
         "--equal", "gamma=0.1", "--starts", "3", "--steps", "3", "--seed", "7", "--rho",
         "1000", "--learning-rate", "0.1"]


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
    # 3 starts asked for, one dropped with its status (in the box), 2 run
    assert r["model"] == "walking" and r["steps_done"] == 3 and r["starts"] == 2
    (drop,) = r["dropped_starts"]
    assert 0.05 < drop["theta"]["alpha0"] < 0.95 and drop["status"] != "converged"
    assert 0.05 < b["design"]["alpha0"] < 0.95 and b["status"] == "converged"
    assert r["statuses"] == {"converged": 2}
    assert r["objective"] == {"name": "gamma", "sense": "minimise",
                              "value": pytest.approx(b["solved"]["gamma"], abs=1e-12)}
    # the equality's residual is the best design's recorded γ minus the target, "met" and
    # "feasible" the 1e-3 rule on it
    (c,) = r["constraints"]
    assert c["kind"] == "eq" and c["name"] == "gamma = 0.1"
    assert c["residual"] == pytest.approx(b["solved"]["gamma"] - 0.1, abs=1e-12)
    assert c["met"] == (abs(c["residual"]) <= 1e-3) == b["feasible"]
    assert v["resolved_from_default_guess"] == "converged" and v["same_cycle"]
    assert v["observed"] == ("decays" if v["claimed"] == "stable" else "grows")
    assert abs(v["observed_rate"] - v["predicted_max_abs_z"]) < 1e-2
    assert rc == (0 if b["feasible"] and v["passed"] else 1)
    res = design.DesignResult.load(path)
    assert res.theta.shape == (4, 2, 1) and res.meta["seed"] == 7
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
starts = 3
steps = 3
seed = 7
rho = 1000
learning_rate = 0.1
[bounds]
alpha0 = [0.05, 0.95]
[equal]
gamma = 0.1
"""


def test_spec_file_gives_the_same_problem_as_the_flags(tmp_path):
    """TOML and JSON spec files with the keys of FLAGS parse to the same problem; a flag given
    beside a file overrides it."""
    ap = build_parser("walking")
    flags = problem(ap.parse_args(FLAGS))
    toml = tmp_path / "p.toml"
    toml.write_text(_TOML)
    js = tmp_path / "p.json"
    js.write_text(json.dumps({"model": "walking", "minimise": "gamma", "starts": 3, "steps": 3,
                              "seed": 7, "rho": 1000, "learning_rate": 0.1,
                              "bounds": {"alpha0": [0.05, 0.95]}, "equal": {"gamma": 0.1}}))
    for f in (toml, js):
        assert problem(ap.parse_args(["optimise", "--spec", str(f)])) == flags
    over = problem(ap.parse_args(["optimise", "--spec", str(toml), "--steps", "7"]))
    assert over.steps == 7 and over.bounds == flags.bounds
    bad = tmp_path / "bad.toml"
    bad.write_text(_TOML + "stepz = 3\n")
    rc, out, err = _run(["optimise", "--spec", str(bad)])
    assert rc == 2 and "stepz" in err
