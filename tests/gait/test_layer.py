"""The gait layer on toy models whose cycles, multipliers and bifurcations are known in closed
form: an affine map ``x⁺ = A(p) x + b`` has the one fixed point ``x* = (I − A)⁻¹ b`` and
multipliers ``eig A``; with ``A = [[a, 0], [0, q]]`` a multiplier crosses −1 (a flip) exactly
at ``a = −1``.  No integration, so everything compiles in a second.
"""
from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
import pytest

import jaxgait
from jaxgait import Status
from jaxgait.gait import GaitFamily, GaitModel, find_cycle, trace_family
from toy_models import Affine, P, PinnedAffine


BASE = P(a=0.3, q=0.5, b0=1.0, b1=-2.0)


def fixed_point(p):
    return np.array([p.b0 / (1 - p.a), p.b1 / (1 - p.q)])


@pytest.mark.parametrize("driver", ["queue", "while"])
def test_cycles_and_multipliers_of_an_affine_map(driver):
    sets = P(a=np.array([0.3, -0.5, 0.8]), q=np.array([0.5, 0.2, -0.9]), b0=1.0, b1=-2.0)
    sol = find_cycle(Affine(), sets, driver=driver, chunk_size=4)
    assert np.all(np.asarray(sol.status) == Status.OK)
    for i in range(3):
        pi = P(*(np.asarray(f)[i] if np.ndim(f) else f for f in sets))
        np.testing.assert_allclose(np.asarray(sol.state[i]), fixed_point(pi), atol=1e-12)
        np.testing.assert_allclose(np.sort_complex(np.asarray(sol.modes.eigenvalues[i])),
                                   np.sort_complex(np.array([pi.a, pi.q], complex)), atol=1e-14)
    # a model without a solved parameter reports NaN for it; the default gait label is 0
    assert np.all(np.isnan(np.asarray(sol.solved)))
    assert np.all(np.asarray(sol.gait) == 0)


def test_queue_progress_shows_the_finishing_stage(capsys):
    """Issue 13 item 11: the bar says when it compiles, counts cycles solved, then says it is
    finishing (the eigenvalues and outputs of each solved lane, compiled at its first call)
    and counts the cycles finished, so a bar at 100 % "solved" does not sit silently.  (Newton
    options of its own: the queue's executables are cached per options, and this test needs
    its compilations to happen here.)"""
    from jaxgait.gait import NewtonOptions

    n = 6
    sets = P(a=np.full(n, 0.5), q=np.linspace(0.1, 0.6, n), b0=np.ones(n), b1=np.ones(n))
    sol = find_cycle(Affine(), sets, driver="queue", chunk_size=2, workers=1, progress=True,
                     newton=NewtonOptions(max_iterations=17))
    assert np.all(np.asarray(sol.status) == Status.OK)
    err = capsys.readouterr().err
    assert "compiling the Newton step" in err
    assert "(finishing)" in err and f"finished {n}/{n}" in err, err[-400:]


def test_pinned_coordinate_and_solved_parameter():
    """With x0 pinned at 0.5 and b0 solved: b0 = (1 − a)·0.5, x1 = b1/(1 − q)."""
    sol = find_cycle(PinnedAffine(), P(a=0.3, q=0.5, b0=0.0, b1=-2.0), 0.5)
    assert int(sol.status) == Status.OK
    np.testing.assert_allclose(float(sol.solved), 0.7 * 0.5, atol=1e-12)
    np.testing.assert_allclose(np.asarray(sol.state), [0.5, -4.0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(sol.dS_dsolved), [1.0, 0.0], atol=1e-14)


def test_failures_carry_their_status_and_throw_raises():
    bad = BASE._replace(q=1.5)
    sol = find_cycle(Affine(), bad)
    assert int(sol.status) == Status.NO_EVENT
    with pytest.raises(jaxgait.SolveError, match="no event"):
        find_cycle(Affine(), bad, throw=True)


def test_bad_requests_are_refused_at_the_front_door():
    with pytest.raises(ValueError, match="guess must have shape"):
        find_cycle(Affine(), BASE, guess=np.zeros(3))
    with pytest.raises(ValueError, match="driver"):
        find_cycle(Affine(), BASE, driver="threads")
    with pytest.raises(ValueError, match="chunk_size"):
        find_cycle(Affine(), BASE, chunk_size=0)
    with pytest.raises(ValueError, match="no pinned coordinate"):
        find_cycle(Affine(), BASE, 0.3)
    with pytest.raises(ValueError, match="x0 must lie"):
        find_cycle(PinnedAffine(), BASE, np.nan)
    # chunk sizes from numpy are integers too
    assert int(find_cycle(Affine(), BASE, chunk_size=np.int64(2)).status) == Status.OK


def test_a_model_must_be_well_posed():
    class Under(GaitModel):
        state_names: ClassVar[tuple] = ("x0", "x1")
        pinned: ClassVar[int] = 0  # one unknown for two equations

        def stride(self, x, p):
            return x, {}, jnp.int32(0)

        def default_guess(self, p, pinned_value=None):
            return jnp.zeros(2), jnp.zeros(())

    with pytest.raises(ValueError, match="1 unknowns .* for 2 cycle equations"):
        Under()


def test_family_locates_the_flip_and_round_trips(tmp_path):
    """Continuing in a from 0 to −1.5: the multiplier a crosses −1 at a = −1 exactly."""
    fam = trace_family(Affine(), "a", 0.0, -1.5, BASE, ds=0.1, max_steps=100)
    flips = [sp for sp in fam.branch.special_points if sp.kind == "flip"]
    assert len(flips) == 1 and abs(flips[0].p + 1.0) < 1e-9
    boundary = [sp for sp in fam.branch.special_points if sp.kind == "stability_boundary"]
    assert len(boundary) == 1 and abs(boundary[0].p + 1.0) < 1e-9
    np.testing.assert_allclose(fam.states[:, 0], BASE.b0 / (1 - fam.p), atol=1e-12)
    # each tracked curve is one multiplier: the first is a itself, the second q throughout
    col_q = int(np.argmin(np.abs(np.abs(fam.eigenvalues[0]) - BASE.q)))
    np.testing.assert_allclose(fam.eigenvalues[:, col_q], BASE.q, atol=1e-14)
    np.testing.assert_allclose(fam.eigenvalues[:, 1 - col_q], fam.p, atol=1e-14)
    np.testing.assert_allclose(fam.outputs["norm"],
                               np.linalg.norm(np.stack([BASE.b0 / (1 - fam.p),
                                                        np.full_like(fam.p, -4.0)], 1), axis=1),
                               atol=1e-12)
    back = GaitFamily.load(fam.save(str(tmp_path / "fam")))
    for name in ("p", "states", "solved", "eigenvalues", "labels", "neutral"):
        np.testing.assert_array_equal(getattr(back, name), getattr(fam, name))
    assert back.end == fam.end and back.mode_names == fam.mode_names
    assert [sp.kind for sp in back.branch.special_points] == [
        sp.kind for sp in fam.branch.special_points]


def test_readme_lists_every_status_word():
    """The README's status table is the registry's: every registered word appears in it."""
    import pathlib

    import jaxgait.running  # noqa: F401  (registers the models' codes)
    import jaxgait.walking  # noqa: F401

    readme = (pathlib.Path(__file__).parents[2] / "README.md").read_text()
    table = readme[readme.index("| status | kind |"):]
    table = table[:table.index("\n\n")]
    for info in jaxgait.all_statuses():
        assert f"| {info.word} | {info.kind} ({type(info.member).__name__})" in table, info
