"""The SLIP runner (:mod:`jaxgait.slip`) described for the registry: three parameters,
nothing pinned or solved, the generic cycle and locus reports of the gait layer."""
from __future__ import annotations

import math

from ._report import stride_output
from ._spec import ModelSpec, Parameter

PARAMETERS = (
    Parameter("k", "k", 20.0, 0.0, math.inf, False, False, "leg stiffness k·l0/(m·g)"),
    Parameter("alpha0", "α0", 1.15, 0.0, math.pi / 2, False, False,
              "leg angle from the ground at touchdown (rad)"),
    Parameter("E", "E", 2.0, 0.0, math.inf, False, False,
              "energy / (m·g·l0), conserved; E > sin(alpha0)"),
)


def make(values: dict):
    """``(SlipModel(), SlipParams)`` from ``values`` (the others at their defaults);
    ``ValueError`` for a set the model refuses."""
    from jaxgait.slip import SlipModel, SlipParams

    model = SlipModel()
    params = SlipParams(**{**{p.name: p.default for p in PARAMETERS},
                           **{k: float(v) for k, v in values.items()}})
    return model, model.validate(params)


def slip_spec(name: str = "slip") -> ModelSpec:
    """The SLIP runner's :class:`ModelSpec` (under another ``name`` for a second
    registration, e.g. through an entry point)."""
    return ModelSpec(
        name=name, title="SLIP runner", citation="Seyfarth et al. 2002",
        parameters=PARAMETERS, make=make,
        quantities={"t_stance": stride_output("t_stance", "stance time")},
        help={"cycle_head": "parameters of the SLIP runner (spring-loaded inverted pendulum, "
                            "Seyfarth et al. 2002; units m = g = l0 = 1), --set NAME=VALUE:",
              "cycle": "the apex height y is the state; nothing is pinned or solved.",
              "locus": "--param: one of k, alpha0, E.  The family starts from the cycle at "
                       "--from and writes branch.npz, family.npz, family.json, "
                       "root_locus.png and cycle_outputs.png into --out.",
              "survey": "SLIP runner (Seyfarth et al. 2002)"})


SPEC = slip_spec()
