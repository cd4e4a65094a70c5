"""``jaxgait lqr`` / ``jaxgait transient`` on the command line (in-process; the printed
eqs 24–25 and the usage errors need no JAX compilation)."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from jaxgait.cli import main
from jaxgait.control import EQ24_GRADIENT, EQ25_CONTROL_GRADIENT


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("controls, cols", [("l_theta", [0]), ("l_theta,T_T", [0, 1]),
                                            ("T_T", [1])])
def test_lqr_eq24_json(controls, cols):
    rc, out, _ = _run(["lqr", "--matrices", "eq24", "--controls", controls, "--json"])
    assert rc == 0
    r = json.loads(out)
    K = np.array([list(r["gain"][c].values()) for c in controls.split(",")])
    B = EQ25_CONTROL_GRADIENT[:, cols]
    # the printed eigenvalues are those of A − BK with the printed gain (computed here)
    z = np.linalg.eigvals(EQ24_GRADIENT - B @ K)
    zr = np.array([complex(*v) for v in r["eigenvalues"]])
    np.testing.assert_allclose(np.sort_complex(zr), np.sort_complex(z), atol=1e-10)
    assert r["stable"] == bool(np.max(np.abs(z)) < 1) and r["riccati_residual"] < 1e-8
    # Table 4 layout: a complex pair once, every mode counted
    assert sum(len(m["modes"]) for m in r["modes"]) == 5


def test_lqr_eq24_words():
    rc, out, _ = _run(["lqr", "--matrices", "eq24"])
    assert rc == 0
    assert "Riccati residual" in out and "closed loop: stable" in out and "Δl_theta" in out


@pytest.mark.parametrize("argv, words", [
    (["lqr", "--q", "-1", "--matrices", "eq24"], "--q must be ≥ 0"),
    (["lqr", "--r", "0", "--matrices", "eq24"], "--r must be > 0"),
    (["lqr", "--matrices", "eq24", "--controls", "T_X"], "--controls must be"),
    (["lqr", "--matrices", "eq24", "--model", "walking"], "printed eqs 24–25"),
    (["transient", "--strides", "0"], "--strides must lie in"),
    (["transient", "--mode", "closed:x"], "needs an integer"),
    (["transient", "--loop", "open", "--mode", "closed:0"], "needs --loop closed"),
    (["transient", "--amplitude", "nan"], "finite"),
])
def test_usage_errors_exit_2(argv, words):
    rc, out, err = _run(argv)
    assert rc == 2 and words in err, err


@pytest.mark.parametrize("argv, words", [
    (["basin", "--span", "0"], "--span must be > 0"),
    (["basin", "--grid", "1"], "--grid must lie in"),
])
def test_basin_usage_errors_exit_2(argv, words):
    rc, out, err = _run(argv)
    assert rc == 2 and words in err, err
