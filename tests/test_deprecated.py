"""One front door per concept (issue 29 item 3): the old names are deprecated aliases for one
release.  Each warns (``DeprecationWarning`` pointing at the caller's line, naming the
replacement) and computes what its front door computes: the same object, or the same traced
program (``jax.make_jaxpr``: equal programs give equal results bit for bit, without compiling
anything).  The placement's deprecated ``options=`` is checked in
``tests/control/test_survey_and_placement.py`` (it needs the placement's compiled map).
"""
import warnings

import jax
import pytest

from jaxgait import gait
from jaxgait import running as R
from jaxgait import walking as W


@pytest.mark.parametrize("old, new", [("steady_cycle", "linear_steady_cycle"),
                                      ("stepping_stones", "stepping_stone_walk"),
                                      ("SteppingStones", "SteppingStoneWalk")])
def test_walking_aliases_are_their_front_doors(old, new):
    with pytest.warns(DeprecationWarning, match=rf"walking\.{old} is deprecated .*"
                                                rf"use jaxgait\.walking\.{new}") as rec:
        obj = getattr(W, old)
    assert obj is getattr(W, new)
    assert rec[0].filename == __file__  # stacklevel: the caller's line
    with pytest.warns(DeprecationWarning, match=new):
        exec(f"from jaxgait.walking import {old}", {})
    # the front door itself does not warn
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        getattr(W, new)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        W.nonexistent  # noqa: B018


def test_running_solve_cycle_is_the_gait_door():
    """``running.solve_cycle(x, γ, params, stride_options=o)`` is
    ``gait.solve_cycle(RunningModel(o), x, γ, params)``: the same program."""
    x0, g0 = R.paper_guess(0.45)
    p = R.default_params()
    with pytest.warns(DeprecationWarning, match=r"running\.solve_cycle is deprecated .*"
                                                r"gait\.solve_cycle\(RunningModel") as rec:
        old = jax.make_jaxpr(lambda x, g, q: R.solve_cycle(x, g, q))(x0, g0, p)
    assert rec[0].filename == __file__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = jax.make_jaxpr(lambda x, g, q: gait.solve_cycle(R.RunningModel(), x, g, q))(
            x0, g0, p)
    assert str(old) == str(new)
    assert "while" in str(new)  # the whole Newton loop, not a stub (one trace costs ~15 s)
