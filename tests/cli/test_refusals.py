"""Every bad request refused before the work (issue 28, part 3): the command line (in-process,
``jaxgait.cli.main``) with exit 2, one line on stderr naming the argument, no "compiling …"
line, nothing written and no JAX program traced or compiled; the Python front doors with a
``TypeError`` or ``ValueError`` naming the argument, before any JAX program either.

Nothing here computes a cycle: each case takes milliseconds.
"""
from __future__ import annotations

import contextlib
import io
import json
import os

import jax
import numpy as np
import pytest

import jaxgait
import jaxgait.walking  # noqa: F401  (imported lazily by the walker's commands; its import
#                         builds a few constants with JAX, which is not a refusal's work)
from jaxgait import control, design, gait, running, sweep
from jaxgait.cli import main

PROC = os.path.isdir("/proc")  # a directory that takes no new files, even from root
needs_proc = pytest.mark.skipif(not PROC, reason="no /proc: its read-only directory is the case")
WALKER = ["optimise", "--model", "walking", "--minimise", "gamma", "--bound",
          "alpha0=0.25:0.35", "--starts", "2", "--steps", "3"]
GIB = 1024 ** 3


@contextlib.contextmanager
def no_jax_programs():
    """Fails if any JAX program is traced, lowered or compiled inside (the persistent cache's
    loads count too)."""
    events = []

    def listen(event, duration, **kw):
        if event.startswith(("/jax/core/compile", "/jax/compilation_cache")):
            events.append(event)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield events
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert not events, f"JAX built programs before refusing: {sorted(set(events))}"


@pytest.fixture
def memory_16gib(monkeypatch):
    """The memory available, as this table's messages assume (16 GiB)."""
    from jaxgait import _validate

    monkeypatch.setattr(_validate, "available_memory", lambda: 16 * GIB)


def _fake_store(path, identity):
    """A directory holding a jaxgait sweep store's marks (no arrays): enough to clash."""
    import zarr

    from jaxgait.sweep._store import FORMAT

    g = zarr.open_group(str(path), mode="w")
    g.attrs.update({"jaxgait_sweep": FORMAT, "identity": json.dumps(identity)})


def _fake_survey(base, seed):
    """A saved survey of the default runner (no starts solved) with ``seed``."""
    from jaxgait.gait._survey import _empty, default_ranges

    model, params = running.running_model(), running.default_params()
    ranges = dict(model.survey_ranges())
    assert set(ranges) == set(default_ranges(model, params, 0.45))  # nothing computed
    _empty(model, params, 0.45, seed, ranges, 1e-6, 1e-8, gait.NewtonOptions(),
           np.zeros((4, 5)), np.zeros(4), ()).save(str(base))


# (argv, words the one line must hold, set-up in the working directory)
CLI_CASES = [
    pytest.param(["sweep", "--grid", "K_hip=0.1:0.3:2", "--out", "/proc/S.zarr"],
                 ["--out /proc/S.zarr", "cannot write"], None, marks=needs_proc, id="sweep-proc"),
    pytest.param(["survey", "--starts", "2", "--out", "/proc/s"],
                 ["--out /proc/s", "cannot write"], None, marks=needs_proc, id="survey-proc"),
    pytest.param(WALKER + ["--out", "/proc/x"], ["--out /proc/x", "cannot write"], None,
                 marks=needs_proc, id="optimise-proc"),
    pytest.param(["locus", "--param", "K_hip", "--from", "0.1", "--to", "0.3", "--out",
                  "/proc/l"], ["--out /proc/l"], None, marks=needs_proc, id="locus-proc"),
    pytest.param(["cycle", "--plot", "/proc/c.png"], ["--plot /proc/c.png"], None,
                 marks=needs_proc, id="cycle-plot-proc"),
    pytest.param(["sweep", "--grid", "K_hip=0.1:0.3:2", "--grid", "K_hip=0.2:0.4:3", "--out",
                  "S.zarr"], ["--grid K_hip", "twice"], None, id="sweep-duplicate-axis"),
    pytest.param(["sweep", "--lhs", "4", "--range", "K_hip=0.1:0.3", "--range",
                  "K_hip=0.2:0.4", "--out", "S.zarr"], ["--range K_hip", "twice"], None,
                 id="sweep-duplicate-range"),
    pytest.param(["sweep", "--grid", "K_hip=0.05:0.5:100000", "--grid", "K_leg=5:50:100000",
                  "--out", "S.zarr"], ["10,000,000,000 points", "TiB", "16.0 GiB available"],
                 None, id="sweep-too-big"),
    pytest.param(["sweep", "--grid", "K_hip=-1:0.3:3", "--out", "S.zarr"], ["K_hip", "[0, inf)"],
                 None, id="sweep-point-out-of-range"),
    pytest.param(["sweep", "--grid", "theta_ct=0.3:2:3", "--out", "S.zarr"],
                 ["theta_ct must lie in"], None, id="sweep-pinned-out-of-range"),
    pytest.param(["sweep", "--grid", "K_hip=0.1:0.3:2", "--out", "S.zarr"],
                 ["holds a different sweep", "--overwrite"], "store", id="sweep-store-clash"),
    pytest.param(["sweep", "--grid", "K_hip=0.1:0.3:2", "--out", "other"],
                 ["not a jaxgait sweep store", "--overwrite"], "other", id="sweep-not-a-store"),
    pytest.param(["sweep", "--grid", "K_hip=0.1:0.3:2", "--out", "file"],
                 ["is a file"], "file", id="sweep-out-is-a-file"),
    pytest.param(["survey", "--starts", "4", "--seed", "0", "--out", "s"],
                 ["another definition", "--overwrite"], "survey", id="survey-clash"),
    pytest.param(["survey", "--out", "dir"], ["dir.npz is a directory"], "dir.npz",
                 id="survey-out-is-a-directory"),
    pytest.param(["transient", "--mode", "foo"], ["--mode", "foo", "totter", "closed:I"], None,
                 id="transient-mode"),
    pytest.param(["transient", "--mode", "closed:9"], ["--mode closed:I", "[0, 5)"], None,
                 id="transient-closed-mode-index"),
    pytest.param(["basin", "--mode", "foo"], ["--mode", "foo", "totter"], None,
                 id="basin-mode"),
    pytest.param(["basin", "--mode", "closed:0"], ["--mode closed:0", "open-loop"], None,
                 id="basin-closed-mode"),
    pytest.param(["cycle", "--model", "walking", "--set", "gamma=0.3"],
                 ["--set gamma", "solved for", "alpha0"], None, id="walker-gamma"),
    pytest.param(["transient", "--mode", "foo", "--model", "walking"], ["--mode", "swing"],
                 None, id="walker-transient-mode"),
    pytest.param(["animate", "--out", "/proc/a.gif"], ["--out '/proc/a.gif'", "cannot write"],
                 None, marks=needs_proc, id="animate-proc"),
    pytest.param(["animate", "--model", "slip", "--out", "a.gif"], ["slip", "no drawing"],
                 None, id="animate-no-drawing"),
    pytest.param(["animate", "--model", "walking", "--out", "a.gif", "--perturb", "totter:0.1"],
                 ["--perturb", "speed, swing"], None, id="animate-walker-mode"),
    pytest.param(["animate", "--out", "a.webm"], ["--out", ".gif, .mp4"], None,
                 id="animate-suffix"),
    pytest.param(["cycle", "--set", "K_hip=0.3", "--set", "K_hip=0.4"],
                 ["--set K_hip", "twice"], None, id="cycle-duplicate-set"),
    pytest.param(["survey", "--range", "theta_f=2:3", "--range", "theta_f=2.1:3"],
                 ["--range theta_f", "twice"], None, id="survey-duplicate-range"),
]


@pytest.mark.parametrize("argv, words, setup", CLI_CASES)
def test_cli_refuses_before_the_work(argv, words, setup, tmp_path, monkeypatch, memory_16gib):
    monkeypatch.chdir(tmp_path)
    if setup == "store":
        _fake_store(tmp_path / "S.zarr", {"definition": {"kind": "grid"}})
    elif setup == "other":
        (tmp_path / "other").mkdir()
        (tmp_path / "other" / "data.txt").write_text("x")
    elif setup == "file":
        (tmp_path / "file").write_text("x")
    elif setup == "survey":
        _fake_survey(tmp_path / "s", seed=1)
    elif setup == "dir.npz":
        (tmp_path / "dir.npz").mkdir()
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    out, err = io.StringIO(), io.StringIO()
    with no_jax_programs(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    err = err.getvalue()
    assert rc == 2 and out.getvalue() == "", (rc, out.getvalue(), err)
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"jaxgait {argv[0]}: error:"), err
    assert "compiling" not in err and "overwrite=True" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written


# ------------------------------------------------------------------ the Python front doors
M, P = running.running_model(), running.default_params()
BIG = {"K_hip": np.linspace(0.05, 0.5, 10 ** 5), "K_leg": np.linspace(5.0, 50.0, 10 ** 5)}


def _space():
    return design.DesignSpace(M, P, {"K_hip": (0.1, 0.4)}, pinned_value=0.45)


PY_CASES = [
    pytest.param(lambda: gait.steady_cycle(M, P, float("nan")), ValueError, ["theta_ct"],
                 id="steady_cycle-nan"),
    pytest.param(lambda: gait.steady_cycle(M, P, "abc"), TypeError, ["theta_ct", "'abc'"],
                 id="steady_cycle-string"),
    pytest.param(lambda: gait.steady_cycle(M, P, 0.45, guess=["a"] * 5), TypeError, ["guess"],
                 id="steady_cycle-guess-string"),
    pytest.param(lambda: gait.find_cycle(M, P, "abc"), TypeError, ["theta_ct", "'abc'"],
                 id="find_cycle-pinned-string"),
    pytest.param(lambda: gait.find_cycle(M, P, float("inf")), ValueError, ["theta_ct"],
                 id="find_cycle-pinned-inf"),
    pytest.param(lambda: gait.find_cycle(M, P, solved_guess="x"), TypeError, ["gamma_guess"],
                 id="find_cycle-solved_guess-string"),
    pytest.param(lambda: gait.find_cycle(M, P, guess="x"), TypeError, ["guess"],
                 id="find_cycle-guess-string"),
    pytest.param(lambda: gait.find_cycle(M, P, guess=[0.45, np.nan, 1.6, -1.2, 0.9]),
                 ValueError, ["guess must be finite"], id="find_cycle-guess-nan"),
    pytest.param(lambda: gait.find_cycle(M, "foo"), TypeError, ["params", "RunningModel"],
                 id="find_cycle-params-string"),
    pytest.param(lambda: gait.find_cycle(M, P, guess=np.zeros((3, 5)) + 0.45), ValueError,
                 ["guess", "batch of 3", "one problem"], id="find_cycle-guess-batch"),
    pytest.param(lambda: running.find_cycle(P, 0.45, guess=np.zeros((3, 5)) + 0.45),
                 ValueError, ["guess", "batch of 3"], id="running.find_cycle-guess-batch"),
    pytest.param(lambda: control.lqr(("a", "b")), TypeError, ["A", "'a'"], id="lqr-strings"),
    pytest.param(lambda: control.lqr((np.eye(2) * 1j, np.ones((2, 1)))), TypeError,
                 ["A", "complex"], id="lqr-complex"),
    pytest.param(lambda: control.lqr((0.5 * np.eye(2), np.ones((2, 1))), Q="x"), TypeError,
                 ["Q"], id="lqr-Q-string"),
    pytest.param(lambda: sweep.run_sweep(M, P, sweep.grid(BIG), "S.zarr"), ValueError,
                 ["10,000,000,000 points", "16.0 GiB available"], id="run_sweep-too-big"),
    pytest.param(lambda: sweep.grid(BIG).points(), ValueError,
                 ["10,000,000,000 points", "16.0 GiB available"], id="grid.points-too-big"),
    pytest.param(lambda: sweep.latin_hypercube(10 ** 12, K_hip=(0.1, 0.5)).points(),
                 ValueError, ["1,000,000,000,000 points"], id="lhs.points-too-big"),
    pytest.param(lambda: sweep.run_sweep(M, P, sweep.grid(K_hip=[0.1, 0.2]), "/proc/S.zarr"),
                 ValueError, ["path /proc/S.zarr"], marks=needs_proc, id="run_sweep-proc"),
    pytest.param(lambda: sweep.run_sweep(M, P, sweep.grid(K_hip=[0.1, 0.2]), "S.zarr",
                                         pinned_value="x"),
                 TypeError, ["theta_ct"], id="run_sweep-pinned-string"),
    pytest.param(lambda: sweep.run_sweep(M, "foo", sweep.grid(K_hip=[0.1, 0.2]), "S.zarr"),
                 TypeError, ["params"], id="run_sweep-params-string"),
    pytest.param(lambda: gait.survey(M, P, path="/proc/s"), ValueError, ["path /proc/s"],
                 marks=needs_proc, id="survey-proc"),
    pytest.param(lambda: gait.survey(M, P, "abc"), TypeError, ["theta_ct"],
                 id="survey-pinned-string"),
    pytest.param(lambda: design.optimise(_space(), lambda s, p: s.solved, history="/proc/h"),
                 ValueError, ["history /proc/h"], marks=needs_proc, id="optimise-proc"),
    pytest.param(lambda: design.optimise(_space(), lambda s, p: s.solved, guess="x"),
                 TypeError, ["guess"], id="optimise-guess-string"),
]


@pytest.mark.parametrize("call, error, words", PY_CASES)
def test_python_front_doors_refuse_before_the_work(call, error, words, tmp_path, monkeypatch,
                                                   memory_16gib):
    monkeypatch.chdir(tmp_path)
    with no_jax_programs(), pytest.raises(error) as e:
        call()
    msg = str(e.value)
    assert len(msg.splitlines()) == 1, msg
    for w in words:
        assert w in msg, (w, msg)
    assert os.listdir(tmp_path) == []


def test_a_batch_of_guesses_needs_a_batch_of_problems(tmp_path):
    """What the refused single-problem batch of guesses asks for, said on purpose: a batch of
    parameters (or pinned values) of the guesses' length passes the checks."""
    from jaxgait._validate import cycle_inputs

    batch = jax.tree.map(lambda a: np.full(3, a), P)
    pv, g, sg = cycle_inputs(M, batch, 0.45, np.zeros((3, 5)) + 0.45, np.zeros(3))
    assert g.shape == (3, 5) and sg.shape == (3,)
    cycle_inputs(M, P, np.full(3, 0.45), np.zeros((3, 5)) + 0.45)  # a batch of θ_CT
    with pytest.raises(ValueError, match="batch of 2, the problems' batch is params 3"):
        cycle_inputs(M, batch, 0.45, np.zeros((2, 5)) + 0.45)


def test_memory_estimate_and_messages(monkeypatch):
    from jaxgait import _validate
    from jaxgait.sweep._plan import setup_bytes

    avail = _validate.available_memory()
    assert avail is None or avail > 0
    assert setup_bytes(10, 2, 13) == 8 * 10 * (3 * 2 + 13 + 2)
    assert _validate.format_bytes(512) == "512 B"
    assert _validate.format_bytes(1.5 * GIB) == "1.5 GiB"
    monkeypatch.setattr(_validate, "available_memory", lambda: None)  # unknown: not refused
    _validate.fits_in_memory(1e30, "anything")
