"""The ``jaxgait`` command line, called in-process (``jaxgait.cli.main``) so that its JAX
compilations are shared: one running solve (with its figure) and one walking solve serve every
test that needs a cycle; the usage errors exit before computing anything."""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import jaxgait
from jaxgait.cli import main

# keys the README documents for `jaxgait cycle --json` (running), and the shape both share
README_KEYS = {"status", "state", "gamma", "s", "tau0", "tau_c", "tau_b", "speed",
               "omega_sc_tau0", "impulse", "eigenvalues", "modes", "energy", "slip_sequence",
               "specific_resistance", "residual", "iterations", "params"}
COMMON_KEYS = {"biped", "status", "message", "state", "gamma", "tau0", "speed", "eigenvalues",
               "modes", "stable", "max_abs_z", "params"}
WALKING_KEYS = {"model", "alpha0", "omega", "omega_F", "s"}  # the walking report's own


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _no_nan(obj):
    if isinstance(obj, dict):
        return all(_no_nan(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_no_nan(v) for v in obj)
    if isinstance(obj, float):
        return math.isfinite(obj)
    return obj != "nan"


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    png = tmp_path_factory.mktemp("cli") / "cycle.png"
    rc, out, err = _run(["cycle", "--json", "--plot", str(png)])
    return rc, json.loads(out), png


@pytest.fixture(scope="module")
def walking():
    rc, out, err = _run(["cycle", "--model", "walking", "--json"])
    return rc, json.loads(out)


def test_running_cycle_json(running):
    rc, r, _ = running
    assert rc == 0 and r["status"] == "converged" and r["biped"] == "running"
    assert README_KEYS | COMMON_KEYS <= set(r)
    assert list(r["state"]) == ["theta_c", "theta_f", "omega_c", "omega_f", "ldot_c"]
    assert len(r["eigenvalues"]) == len(r["modes"]) == 5 and "speed" in r["modes"]
    assert r["params"]["mu"] == "inf"  # JSON has no infinity
    assert r["stable"] == (r["max_abs_z"] < 1)
    assert _no_nan({k: v for k, v in r.items() if k != "params"})


def test_walking_cycle_json_same_shape(walking):
    rc, r = walking
    assert rc == 0 and r["status"] == "converged" and r["biped"] == "walking"
    assert COMMON_KEYS | WALKING_KEYS <= set(r)
    assert list(r["state"]) == ["alpha", "omega_c", "omega_f"]
    assert r["modes"] == ["z1", "z2", "z3"] and len(r["eigenvalues"]) == 3
    assert r["stable"] and r["speed"] > 0 and r["model"] == "linearised"
    assert _no_nan(r)


def test_plot_writes_png(running):
    png = running[2]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_failed_solve_exit_1_no_eigenvalues(running):
    rc, out, err = _run(["cycle", "--set", "K_leg=1"])
    assert rc == 1
    assert "status: max iterations" in out and "why:" in out and "what to try:" in out
    for word in ("eigenvalue", "stab", "nan", "|z|"):
        assert word not in out.lower()
    rc, out, _ = _run(["cycle", "--set", "K_leg=1", "--json"])
    r = json.loads(out)
    assert rc == 1 and r["status"] == "max iterations"
    assert not {"eigenvalues", "modes", "stable"} & set(r) and _no_nan(r)


def test_animate_writes_a_gif_of_the_cycle(running, tmp_path):
    """``jaxgait animate`` at a tiny size: one image per frame, the stride period that of
    ``jaxgait cycle``'s report (computed before, by the model's own report)."""
    from PIL import Image

    gif = tmp_path / "cycle.gif"
    rc, out, err = _run(["animate", "--strides", "2", "--frames-per-stride", "4", "--dpi",
                         "20", "--out", str(gif), "--json"])
    assert rc == 0, err
    r = json.loads(out)
    assert r["strides"] == 2 and r["frames"] == 9 and r["perturbation"] is None
    assert r["period"] == pytest.approx(running[1]["tau0"], rel=1e-8)
    with Image.open(gif) as im:
        assert im.n_frames == 9


def test_walking_no_cycle_exit_1(walking):
    rc, out, _ = _run(["cycle", "--model", "walking", "--set", "T_C=0.5"])
    assert rc == 1 and "status: no cycle" in out and "eigenvalue" not in out


@pytest.mark.parametrize("argv, words", [
    (["cycle", "--set", "K_lg=3"], ["K_lg", "K_leg"]),  # unknown name: lists the known ones
    (["cycle", "--set", "K_leg=-1"], ["K_leg", "(0, inf)"]),  # out of range: names the range
    (["cycle", "--set", "K_leg=abc"], ["K_leg", "(0, inf)"]),
    (["cycle", "--set", "K_leg=nan"], ["K_leg", "(0, inf)"]),
    (["cycle", "--model", "walking", "--set", "R=1"], ["R", "[0.0, 1.0)"]),
    (["cycle", "--model", "walking", "--set", "K_leg=3"], ["K_leg", "m_H"]),
    (["cycle", "--set", "gamma=0.1"], ["gamma"]),  # solved for: no effect
    (["cycle", "--exact"], ["--exact"]),
    (["cycle", "--model", "walking", "--theta-ct", "0.5"], ["--theta-ct"]),
    (["cycle", "--theta-ct", "2"], ["--theta-ct"]),
    (["cycle", "--plot", "cycle.xyz"], [".xyz", ".png"]),
    (["cycle", "--plot", "no_such_dir/cycle.png"], ["no_such_dir", "does not exist"]),
    (["locus", "--param", "K_hip", "--from", "0.1", "--to", "0.3", "--out", "no_such_dir/x"],
     ["no_such_dir"]),
    (["locus", "--param", "K_hip", "--from", "0.1", "--to", "-1"], ["K_hip", "[0, inf)"]),
    (["locus", "--param", "nope", "--from", "0", "--to", "1"], ["nope", "theta_ct"]),
    (["cycle", "--no-such-option"], ["--no-such-option"]),
    (["animate", "--out", "a.png"], ["--out", ".gif", ".mp4"]),
    (["animate", "--model", "slip", "--out", "a.gif"], ["slip", "no drawing"]),
    (["animate", "--out", "no_such_dir/a.gif"], ["no_such_dir", "does not exist"]),
    (["animate", "--out", "a.gif", "--perturb", "wobble:0.1"], ["--perturb", "totter"]),
    (["animate", "--out", "a.gif", "--perturb", "totter"], ["MODE:AMPLITUDE"]),
    (["animate", "--out", "a.gif", "--strides", "0"], ["--strides", "[1, 200]"]),
    (["animate", "--out", "a.gif", "--set", "mu=0.6"], ["finite mu"]),
    (["animate", "--out", "a.gif", "--set", "gamma=0.1"], ["gamma"]),
])
def test_usage_errors_exit_2(argv, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _run(argv)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    assert os.listdir(tmp_path) == []  # checked before anything was computed or written


def test_help_lists_parameters():
    rc, out, _ = _run(["cycle", "--help"])
    assert rc == 0
    for name, default, allowed, _ in jaxgait.running.parameter_table():
        assert any(line.split()[:1] == [name] and allowed in line for line in out.splitlines())
    assert "l_θ" in out and "μ" in out
    rc, out, _ = _run(["cycle", "--model", "walking", "--help"])
    assert rc == 0
    for name in ("alpha0",) + tuple(jaxgait.walking.PARAMETER_NAMES):
        assert any(line.split()[:1] == [name] for line in out.splitlines()), name
    assert "(-0.5, 0.5)" in out  # w's allowed range


def test_walker_ranges_match_walkerparams():
    """The walking package's public range table (what the registry's walking spec and the
    CLI's --help show) agrees with what ``WalkerParams`` accepts and refuses."""
    from jaxgait.walking import PARAMETER_RANGES, WalkerParams

    def ok(name, v):
        others = {"m_H": 0.0} if name == "m_T" else {}  # m_H + m_T < 1 (default m_H = 0.7)
        try:
            WalkerParams(**{name: v}, **others)
            return True
        except ValueError:
            return False

    for name, (lo, hi, lo_inc, hi_inc) in PARAMETER_RANGES.items():
        if name == "alpha0":
            continue
        for bound, inc, step in ((lo, lo_inc, 1e-9), (hi, hi_inc, -1e-9)):
            if math.isfinite(bound):
                assert ok(name, bound) == inc, (name, bound)
                assert ok(name, bound + step) and not ok(name, bound - step), (name, bound)


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"jaxgait {jaxgait.__version__}"


def test_enable_compile_cache(tmp_path, monkeypatch):
    import jax

    old = jax.config.jax_compilation_cache_dir
    old_min = jax.config.jax_persistent_cache_min_compile_time_secs
    try:
        monkeypatch.setenv("JAXGAIT_NO_COMPILE_CACHE", "1")
        assert jaxgait.enable_compile_cache(tmp_path) is None
        assert jax.config.jax_compilation_cache_dir == old
        monkeypatch.delenv("JAXGAIT_NO_COMPILE_CACHE")
        monkeypatch.setenv("JAXGAIT_COMPILE_CACHE", str(tmp_path / "env"))
        assert jaxgait.enable_compile_cache() == str(tmp_path / "env")
        assert jaxgait.enable_compile_cache(tmp_path / "arg") == str(tmp_path / "arg")
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "arg")
        assert jax.config.jax_persistent_cache_min_compile_time_secs == 1.0  # JAX's default
        jaxgait.enable_compile_cache(tmp_path / "arg", min_compile_time_secs=0)
        assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.0
        for bad in (-1.0, float("nan")):
            with pytest.raises(ValueError, match="min_compile_time_secs"):
                jaxgait.enable_compile_cache(tmp_path / "bad", min_compile_time_secs=bad)
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "arg")  # unchanged
    finally:
        jax.config.update("jax_compilation_cache_dir", old)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", old_min)


def test_python_m_and_a_clean_import():
    """One subprocess: importing jaxgait changes no JAX option but x64 (the compile cache
    is off until asked for) and no XLA flag; ``enable_fast_compile`` sets its flag only before
    the backend exists; and ``python -m jaxgait.cli --version`` runs."""
    code = ("import jax, os, runpy, sys\n"
            "before = dict(jax.config.values)\n"
            "import jaxgait\n"
            "after = dict(jax.config.values)\n"
            "changed = sorted(k for k in after if after[k] != before.get(k))\n"
            "assert changed == ['jax_enable_x64'], changed\n"
            "assert 'XLA_FLAGS' not in os.environ\n"
            "assert jaxgait.enable_fast_compile() is True\n"
            "assert os.environ['XLA_FLAGS'] == '--xla_cpu_use_fusion_emitters=false'\n"
            "jax.numpy.ones(2).block_until_ready()  # the backend reads XLA_FLAGS here\n"
            "os.environ['XLA_FLAGS'] = ''\n"
            "assert jaxgait.enable_fast_compile() is False and os.environ['XLA_FLAGS'] == ''\n"
            "sys.argv = ['jaxgait', '--version']\n"
            "runpy.run_module('jaxgait.cli', run_name='__main__', alter_sys=True)\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX", "XLA_FLAGS"))}
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       cwd=root, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"jaxgait {jaxgait.__version__}"


def test_enable_fast_compile_leaves_a_chosen_setting(monkeypatch):
    """The caller's own choice of the option, or JAXGAIT_NO_FAST_COMPILE, wins."""
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=true")
    assert jaxgait.enable_fast_compile() is False
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_use_fusion_emitters=true"
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
    assert jaxgait.enable_fast_compile() is True
    monkeypatch.setenv("JAXGAIT_NO_FAST_COMPILE", "1")
    assert jaxgait.enable_fast_compile() is False


def test_stable_ranges_increasing_whichever_way_the_branch_ran():
    """A locus traced downward (--from 0.5 --to 0.303) used to print "0.5 ≤ K_hip ≤ 0.303"."""
    from jaxgait.cli._common import stable_ranges

    p = [0.5, 0.45, 0.4, 0.35, 0.303]
    margin = [0.9, 0.95, 1.1, 0.8, 0.9]
    assert stable_ranges(p, margin) == [(0.303, 0.35), (0.45, 0.5)]
    assert stable_ranges(p[::-1], margin[::-1]) == [(0.303, 0.35), (0.45, 0.5)]


def test_walking_locus_traces_both_ways_from_its_start(tmp_path):
    """Item 9: the walker's starting cycle (α0 = 0.3) sits at γ ≈ 0.0112, inside the range
    asked for; the locus covers the whole range on both sides of it (it used to trace only
    toward --to, from the start) and says what it covered.  A reversed range: the branch
    runs from --from to --to, the stable intervals are printed in increasing order."""
    import continuation

    out_dir = tmp_path / "locus"
    rc, out, err = _run(["locus", "--model", "walking", "--param", "gamma", "--from", "0.013",
                         "--to", "0.009", "--json", "--out", str(out_dir)])
    assert rc == 0, err
    r = json.loads(out)
    assert (r["from"], r["to"]) == pytest.approx((0.013, 0.009), abs=1e-12)
    assert 0.009 < r["start"] < 0.013  # both directions were needed
    assert r["covered"] == pytest.approx([0.009, 0.013], abs=1e-12)
    br = continuation.Branch.load(out_dir / "branch.npz")
    p = np.asarray(br.p)
    assert len(p) == r["points"] and np.all(np.diff(p) < 0)  # --from → --to, no fold here
    assert np.min(np.abs(p - r["start"])) < 1e-12  # the start point is on it, once
    assert all(a <= b for a, b in r["stable_ranges"])
    assert r["stable_ranges"] == sorted(r["stable_ranges"])


# ------------------------------------------------------------------ Ctrl-C (items 10, 11)
_LOCUS = ["locus", "--model", "walking", "--param", "gamma", "--from", "0.005", "--to", "0.02"]
#: the command line with a SIGINT sent to itself (a real signal, through the real handler)
#: once the continuation has accepted 10 points: the trace takes well under a second when
#: warm, too short a window to hit from outside
_SELF_INTERRUPT = (
    "import os, signal, sys\n"
    "import continuation\n"
    "orig = continuation.trace\n"
    "def trace(*a, **k):\n"
    "    def cb(br):\n"
    "        if len(br) == 10:\n"
    "            os.kill(os.getpid(), signal.SIGINT)\n"
    "    return orig(*a, **dict(k, callback=cb))\n"
    "continuation.trace = trace\n"
    "from jaxgait.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n")


def _cli_process(args, code=None):
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ, PYTHONUNBUFFERED="1", MPLBACKEND="Agg")
    head = ["-c", code] if code else ["-m", "jaxgait.cli"]
    return subprocess.Popen([sys.executable] + head + args, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=root)


def _interrupt_lines(err):
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if "interrupted" in ln]
    assert "Traceback" not in err, err[-2000:]
    assert len(lines) == 1, err[-2000:]
    return lines[0]


@pytest.mark.parametrize("signame, exit_code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_sigint_while_the_library_loads_exits_130(signame, exit_code):
    """Ctrl-C (or SIGTERM) 0.6 s after the console script starts — inside the import of JAX
    (1–3 s here; it used to end in a raw traceback from JAX's import machinery, and a SIGTERM
    ended it with no word): exit 130 (143), one line, no traceback.  The installed
    ``jaxgait`` script is used when it sits beside this Python (CI's fresh install), else its
    entry module (the same ``main``)."""
    import shutil
    import signal
    import time

    script = shutil.which("jaxgait", path=os.path.dirname(sys.executable))
    code = None if script else "import sys, _jaxgait_cli; sys.exit(_jaxgait_cli.main())"
    if script:
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        p = subprocess.Popen([script, "cycle"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=root, env=dict(os.environ, MPLBACKEND="Agg"))
    else:
        p = _cli_process(["cycle"], code=code)
    time.sleep(0.6)
    p.send_signal(getattr(signal, signame))
    _, err = p.communicate(timeout=60)
    assert p.returncode == exit_code, err[-2000:]
    line = _interrupt_lines(err)
    assert line.startswith("jaxgait") and "nothing" in line, line


def test_sigint_during_compilation_exits_130(tmp_path):
    """Ctrl-C one second after the command said "compiling …" (the starting cycle's
    compilation): exit 130, one line saying so, no traceback, nothing written."""
    import signal
    import threading
    import time

    out_dir = tmp_path / "locus"
    p = _cli_process(_LOCUS + ["--out", str(out_dir)])
    err = []
    first = threading.Event()

    def read():
        for line in p.stderr:
            err.append(line)
            if "compiling …" in line:
                first.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert first.wait(60), "".join(err)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    rc = p.wait(30)
    reader.join(5)
    err = "".join(err)
    assert rc == 130, err[-2000:]
    line = _interrupt_lines(err)
    assert line.startswith("jaxgait locus: interrupted") and "nothing written" in line
    assert not out_dir.exists()


def test_sigint_during_the_trace_keeps_the_branch(tmp_path):
    """Ctrl-C during the continuation: exit 130 (it used to exit 0), the branch traced so
    far written, one line saying what was kept."""
    import continuation

    out_dir = tmp_path / "locus"
    p = _cli_process(_LOCUS + ["--out", str(out_dir)], code=_SELF_INTERRUPT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-2000:]
    line = _interrupt_lines(err)
    assert "kept the 10 cycles" in line and "branch.npz" in line, line
    br = continuation.Branch.load(out_dir / "branch.npz")
    assert len(br) == 10 and br.stop_reason == "interrupted"
    assert sorted(os.listdir(out_dir)) == ["branch.npz"]


def test_sigterm_during_the_trace_keeps_the_branch(tmp_path, monkeypatch, sigterm_self):
    """SIGTERM (kill, timeout, a batch scheduler) as Ctrl-C: the branch traced so far kept,
    one line saying so, exit 143 (in-process: the walking locus's compilations are those of
    the test above)."""
    import continuation

    trace = continuation.trace

    def interrupted_trace(*a, **k):
        def cb(br):
            if len(br) == 10:
                sigterm_self()
        return trace(*a, **dict(k, callback=cb))

    monkeypatch.setattr(continuation, "trace", interrupted_trace)
    out_dir = tmp_path / "locus"
    rc, out, err = _run(_LOCUS + ["--out", str(out_dir)])
    assert rc == 143, err[-2000:]
    line = _interrupt_lines(err)
    assert line.startswith("jaxgait locus: interrupted (SIGTERM) — kept the 10 cycles"), line
    br = continuation.Branch.load(out_dir / "branch.npz")
    assert len(br) == 10 and br.stop_reason == "interrupted"
    assert sorted(os.listdir(out_dir)) == ["branch.npz"]


def test_the_watchdog_exits_with_the_signal_s_code(monkeypatch, capsys):
    """The forced exit (a signal during a compilation) ends with 130 after Ctrl-C, 143 after
    SIGTERM, its one line naming SIGTERM."""
    import signal

    from jaxgait.cli._interrupt import Interrupts

    codes = []
    monkeypatch.setattr(os, "_exit", codes.append)
    for signum in (None, signal.SIGINT, signal.SIGTERM):
        intr = Interrupts("sweep")
        intr.signum = signum
        intr._force_exit()
    assert codes == [130, 130, 143]
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln]
    assert [ln.startswith("jaxgait sweep: interrupted") for ln in lines] == [True] * 3
    assert "(SIGTERM)" in lines[2] and "SIGTERM" not in lines[0] + lines[1]


def test_spinner_runs_on_a_terminal_until_anything_else_is_written():
    """Issue 13 item 11: "compiling …" with a spinner on a terminal, from the first second;
    it stops (and clears its line) at the command's first other write — a progress bar or its
    results — and never writes into a pipe or a log."""
    import time

    from jaxgait.cli._common import Spinner, StopOnWrite

    class Term(io.StringIO):
        def isatty(self):
            return True

    term = Term()
    spin = Spinner(term, interval=0.05)
    out = StopOnWrite(term, spin)
    spin.start()
    time.sleep(0.4)
    shown = term.getvalue()
    assert shown.count("compiling …") >= 3 and "\r" in shown, shown
    out.write("result line\n")
    after = term.getvalue()
    time.sleep(0.2)
    assert term.getvalue() == after  # stopped for good
    assert after.endswith("\rresult line\n")  # its line cleared before the output
    pipe = io.StringIO()
    quiet = Spinner(pipe, interval=0.05)
    quiet.start()
    time.sleep(0.2)
    quiet.stop()
    assert pipe.getvalue() == ""
