"""The model registry (:mod:`jaxgait.models`): names, refusals, the built-ins' parameter
records against the models' own classes, and entry-point discovery (in-process, a throw-away
``*.dist-info`` on ``sys.path``).  Nothing here compiles a JAX program."""
from __future__ import annotations

import math

import pytest

from jaxgait import models
from jaxgait.models import Parameter, get_model, model_names, register_model


def test_builtins_and_default():
    names = model_names()
    assert names[0] == models.DEFAULT_MODEL
    assert {"running", "walking", "slip"} <= set(names)
    # (other test files of the same process may have registered models of their own)
    with pytest.raises(ValueError, match=r"model must be one of running\b.*\bwalking\b.*"
                                         r"\bslip\b.*got 'nope'"):
        get_model("nope")


def test_register_refuses_a_second_model_of_a_name():
    spec = get_model("slip")
    assert register_model(spec) is spec  # the same spec again: a no-op
    other = models.slip_spec("slip")
    with pytest.raises(ValueError, match="registered already"):
        register_model(other)
    with pytest.raises(TypeError, match="ModelSpec"):
        register_model("slip")


def test_parameter_ranges():
    p = Parameter("k", "k", 1.0, 0.0, math.inf, False, False, "stiffness")
    assert p.allowed == "(0, inf)" and p.contains(1e-300) and not p.contains(0.0)
    assert not p.contains(float("nan"))
    with pytest.raises(ValueError, match=r"k must lie in \(0, inf\), got -1"):
        p.check(-1)


@pytest.mark.parametrize("name", ["running", "walking", "slip"])
def test_parameter_records_agree_with_the_model_classes(name):
    """Each finite bound of a built-in's records: the model's own classes (``make``) accept a
    value just inside and refuse one just outside, as the record says — the records are not
    a mirror that can drift.  (Not the pinned coordinate, which the model's classes do not
    hold; not SLIP's E, which its model couples to alpha0.)"""
    spec = get_model(name)
    checked = 0
    for p in spec.parameters:
        if p is spec.pinned or (name == "slip" and p.name == "E"):
            continue
        others = {"m_H": 0.0} if (name == "walking" and p.name == "m_T") else {}
        for bound, inc, step in ((p.lower, p.lower_inclusive, 1e-9),
                                 (p.upper, p.upper_inclusive, -1e-9)):
            if not math.isfinite(bound):
                continue
            spec.make({**others, p.name: bound + step})  # inside: accepted
            for v, ok in ((bound, inc), (bound - step, False)):
                if ok:
                    spec.make({**others, p.name: v})
                else:
                    with pytest.raises(ValueError):
                        spec.make({**others, p.name: v})
                assert p.contains(v) == ok, (p.name, v)
            checked += 1
    assert checked >= 2


def test_built_model_is_the_library_default():
    from jaxgait.running import default_params
    from jaxgait.walking import WalkerParams

    run = get_model("running").build({})
    assert run.params.as_dict() == default_params().as_dict() and run.pinned == 0.45
    walk = get_model("walking").build({"m_H": 0.5})
    assert walk.params.walker == WalkerParams(m_H=0.5) and walk.pinned == 0.3
    with pytest.raises(ValueError, match="unknown slip parameter"):
        get_model("slip").build({"K_leg": 1.0})


def test_quantities_of_the_running_biped():
    q = models.quantities(get_model("running"), get_model("running").build({}).model)
    assert list(q)[:3] == ["gamma", "max_abs_z", "soft_radius"]
    assert {"speed", "tau0", "K_hip", "theta_ct"} <= set(q)


ENTRY_MODULE = '''
from jaxgait.models import ModelSpec, Parameter
from jaxgait.slip import SlipModel, SlipParams

SPEC = ModelSpec(name="ep_toy", title="toy", citation="-",
                 parameters=(Parameter("k", "k", 20.0),), make=lambda v: (SlipModel(), None))
'''


def test_entry_points_are_discovered_once_and_a_broken_one_is_left_out(tmp_path, monkeypatch):
    from jaxgait.models import _registry

    (tmp_path / "ep_toy_pkg.py").write_text(ENTRY_MODULE)
    info = tmp_path / "ep_toy_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-toy-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[jaxgait.models]\nep_toy = ep_toy_pkg:SPEC\nbroken = no_such_module_xyz:SPEC\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(_registry, "_MODELS", dict(_registry._MODELS))
    monkeypatch.setitem(_registry._LOADED, "entry_points", False)
    with pytest.warns(RuntimeWarning, match="'broken'.*left out"):
        names = model_names()
    assert "ep_toy" in names and "broken" not in names
    assert get_model("ep_toy").title == "toy"
    model_names()  # loaded once: no second warning (pytest's -W error would raise)
