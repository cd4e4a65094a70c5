"""The walker's bracketed Newton (``jaxgait/walking/_roots.py``) against known roots: the
iterate never leaves the bracket, a zero slope or a step out of the bracket falls back to
bisection, and the side test serves a function that decreases across its root.

The tolerance (1e-9, not rounding) is the present algorithm's: an iterate that lands on the
root to rounding (``t − f/f′ == t``) counts as a step out of the open bracket, so the
iteration then bisects towards the root (the error halves per step) instead of staying
there — kept as it is for the walker's results to stay bit for bit."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgait.walking._roots import bracketed_newton


def _value_and_slope(f):
    return lambda t: jax.jvp(f, (t,), (jnp.ones_like(t),))


CASES = [  # f, lo, hi, root (independent: closed form)
    (lambda x: -jnp.cos(x), 1.0, 2.0, np.pi / 2),
    (lambda x: x**3 - 2.0, 0.0, 3.0, 2.0 ** (1 / 3)),
    (lambda x: (x - 1.0) ** 3 - 1e-3, 0.0, 2.0, 1.1),  # f'(1) = 0 at the first midpoint
    (lambda x: jnp.tanh(40 * (x - 0.3)), -5.0, 5.0, 0.3),  # Newton overshoots from afar
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_finds_the_known_root_inside_the_bracket(case):
    f, lo, hi, root = CASES[case]
    for n in (1, 2, 5, 10):
        t = float(bracketed_newton(_value_and_slope(f), lo, hi, n))
        assert lo <= t <= hi
    t = float(bracketed_newton(_value_and_slope(f), lo, hi, 60))
    assert abs(t - root) <= 1e-9


def test_side_test_for_a_decreasing_function():
    # 2 − x on [0, 5] is positive on lo's side: ``on_lo_side`` says which sign lo has
    t = bracketed_newton(_value_and_slope(lambda x: 2.0 - x), 0.0, 5.0, 60,
                         on_lo_side=lambda v: jnp.sign(v) == 1.0)
    assert abs(float(t) - 2.0) <= 1e-9
    # with the default side test (lo where f < 0) the bracket is read the wrong way round
    wrong = bracketed_newton(_value_and_slope(lambda x: 2.0 - x), 0.0, 5.0, 60)
    assert abs(float(wrong) - 2.0) > 1e-3
