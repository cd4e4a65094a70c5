"""Piecewise-smooth branches: regime changes are stepped across and located.

The branch of ``F(u, p) = u − g(p)`` with ``g(p) = p`` for ``p < 1`` and ``1 − 3(p − 1)``
beyond has a kink at ``p = 1`` where the tangent turns by ~117°: without a regime function
the step control halves until ``ds_min`` (the corrector "turns too sharply"); with one
(``regime_fn = p > 1``) the trace crosses it at ordinary steps and reports the switch, whose
position is known exactly (p = 1, u = 1).
"""
import jax.numpy as jnp
import numpy as np

import continuation


def kinked(u, p):
    g = jnp.where(p < 1.0, p, 1.0 - 3.0 * (p - 1.0))
    return u - g


def _trace(regime_fn):
    return continuation.trace(kinked, jnp.array([0.5]), 0.5, p_min=0.0, p_max=2.0,
                              regime_fn=regime_fn,
                              options=continuation.ContinuationOptions(
                                  ds=0.05, max_steps=100, ds_min=1e-4, ds_max=0.1))


def test_without_regime_function_the_kink_stops_the_branch():
    br = _trace(None)
    assert br.stop_reason == "corrector_failed"
    assert br.p[-1] < 1.0 + 1e-9


def test_regime_change_is_crossed_and_located():
    br = _trace(lambda u, p, ex: bool(p > 1.0))
    assert br.stop_reason == "p_max", br.message
    kinks = [sp for sp in br.special_points if sp.kind == "regime_change"]
    assert len(kinks) == 1
    sp = kinks[0]
    # the last point of the old regime, within the located bracket (≤ locate_tol = 1e-10 in
    # arclength where the corrector converges up to the kink; Newton can fail right at it,
    # so allow 1e-6) of the kink at p = 1, u = 1; it solves F = 0 to the corrector tolerance
    assert 1.0 - 1e-6 < sp.p <= 1.0 and abs(float(sp.u[0]) - sp.p) < 1e-12
    assert sp.bracket < 1e-6
    assert sp.extras["regime_from"] is False and sp.extras["regime_to"] is True
    # ordinary steps on both sides, no crawl towards the kink: the arclength is
    # 0.5·√2 + √10 ≈ 3.87, i.e. ≥ 39 points at ds_max = 0.1; allow 10 more for the start
    assert len(br.p) < 50
    np.testing.assert_allclose(br.u[:, 0], np.where(br.p < 1, br.p, 1 - 3 * (br.p - 1)),
                               atol=1e-12)
