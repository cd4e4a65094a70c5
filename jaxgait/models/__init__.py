"""Models that describe themselves: a registry of gait models by name.

A :class:`ModelSpec` says what a model is — its :class:`Parameter` records (symbol,
default, allowed range, meaning), the names it pins and solves, how to build the
:class:`jaxgait.gait.GaitModel` and its params pytree from a dict of values, the
:class:`Quantity` records objectives, constraints and reports can name, its
:class:`Controls` — and optionally hooks for its own reports.  The command line
(``jaxgait``) knows models only through this registry.

- Built in: ``running`` (McGeer 1989), ``walking`` (McGeer 1988), ``slip`` (the SLIP runner,
  :mod:`jaxgait.slip`).
- One call: ``register_model(spec)``.
- An installed package: an entry point in the ``jaxgait.models`` group naming a
  :class:`ModelSpec` or a zero-argument callable returning one, e.g. in ``pyproject.toml``::

      [project.entry-points."jaxgait.models"]
      my_model = "my_package.spec:SPEC"

  Entry points are loaded on the first :func:`get_model` / :func:`model_names`, once.

Live exploration (a notebook's sliders): :class:`Explorer` re-solves a model's cycle warm
as its parameters change, :class:`ExplorerView` draws it, :func:`explorer_widgets` wires
ipywidgets sliders to it.

Reports: :func:`cycle_report` and :func:`locus_report` (a spec's hooks ``"cycle"`` /
``"locus"`` where it has them, else the generic ones on :func:`jaxgait.gait.find_cycle` and
:func:`jaxgait.gait.trace_family`), :func:`quantities`.
"""
from ._registry import DEFAULT_MODEL as DEFAULT_MODEL
from ._registry import ENTRY_POINT_GROUP as ENTRY_POINT_GROUP
from ._registry import get_model as get_model
from ._registry import model_names as model_names
from ._registry import register_model as register_model
from ._report import CycleReport as CycleReport
from ._report import LocusReport as LocusReport
from ._report import LocusRequest as LocusRequest
from ._report import complex_pairs as complex_pairs
from ._report import eigen_lines as eigen_lines
from ._report import failure_lines as failure_lines
from ._report import quantities as quantities
from ._report import stable_ranges as stable_ranges
from ._report import stride_output as stride_output
from ._drawing import Drawing as Drawing
from ._drawing import StickFigure as StickFigure
from ._drawing import running_stick_figure as running_stick_figure
from ._drawing import walker_stick_figure as walker_stick_figure
from ._spec import Built as Built
from ._spec import Controls as Controls
from ._spec import ModelSpec as ModelSpec
from ._spec import Parameter as Parameter
from ._spec import Quantity as Quantity
from ._spec import range_string as range_string
from ._api import check_cycle as check_cycle
from ._api import check_locus as check_locus
from ._api import cycle_figure as cycle_figure
from ._api import cycle_report as cycle_report
from ._api import locus_parameters as locus_parameters
from ._api import locus_report as locus_report
from ._slip import slip_spec as slip_spec
from ._explore import Explorer as Explorer
from ._explore import ExploreResult as ExploreResult
from ._explore import ExplorerView as ExplorerView
from ._explore import ExplorerWidgets as ExplorerWidgets
from ._explore import explorer_widgets as explorer_widgets
from ._explore import running_poses as running_poses
from ._explore import slider_range as slider_range

__all__ = ["DEFAULT_MODEL", "ENTRY_POINT_GROUP", "Built", "Controls", "CycleReport", "Drawing",
           "ExploreResult", "Explorer", "ExplorerView", "ExplorerWidgets",
           "StickFigure", "running_stick_figure", "walker_stick_figure",
           "LocusReport", "LocusRequest", "ModelSpec", "Parameter", "Quantity",
           "check_cycle", "check_locus", "complex_pairs", "cycle_figure", "cycle_report",
           "eigen_lines", "failure_lines", "get_model", "locus_parameters", "locus_report",
           "model_names", "quantities", "range_string", "register_model", "slip_spec",
           "stable_ranges", "stride_output", "explorer_widgets", "running_poses",
           "slider_range"]
