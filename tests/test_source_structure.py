"""Checks on the shape of the source, read with :mod:`ast` only (nothing is imported, so it is fast).

Scope: the packages ``jaxgait/`` and ``continuation/`` and the scripts in ``benchmarks/`` and
``studies/``. Tests are exempt (they test internals).

**Private imports.** A name is *private* when a component of its dotted path after ``jaxgait``
(module or imported name) starts with ``_`` (dunder names excepted). The rules:

- A module inside subpackage ``jaxgait.P`` (``gait``, ``running``, ``walking``, ``hybrid``,
  ``sweep``, ``design``, ``control``, …) may import ``jaxgait.P._x`` and the library's shared
  top-level internals :data:`SHARED_INTERNALS` (``jaxgait._x``), never ``jaxgait.Q._y`` of another
  subpackage ``Q``. Relative imports count as their absolute equivalent; function-level imports
  count too.
- ``jaxgait/cli/`` imports public names of the library only (not even ``jaxgait._x``; its own
  ``jaxgait.cli._x`` modules are allowed): it is a client of the library like any user.
- ``benchmarks/`` and ``studies/`` import public names only, except the few instrumentation
  imports of :data:`INSTRUMENTATION_IMPORTS` (profilers that wrap a private function to time
  it), each listed with its reason and failing the test once unused.
- ``continuation/`` imports nothing from ``jaxgait`` (it is model-agnostic).
- The model-agnostic layers above the gait layer (:data:`ON_THE_GAIT_LAYER`: ``control``)
  import no model package (:data:`MODEL_PACKAGES`: ``running``, ``walking``, ``slip``), public
  names included: what they need of a model is a :class:`~jaxgait.gait.GaitModel` method (the
  runner's landing map is ``RunningModel.landing_stride``).

**Import circles.** The module graph has one node per module (a package is its ``__init__``) and
an edge ``A -> B`` for every import statement in ``A`` (module level, function level or under
``if TYPE_CHECKING``) that names something of ``B``, where the target is resolved as follows:
``import a.b`` and ``from a import b`` with ``a.b`` a module give ``a.b``; ``from a import name``
gives the module that *defines* ``name``, found by following the re-exports of package
``__init__`` files (``from ._api import find_cycle as find_cycle`` in ``jaxgait/gait/__init__.py``
sends ``from jaxgait.gait import find_cycle`` on to ``jaxgait.gait._api``); a name defined in the
package ``__init__`` itself, or one not found, gives the ``__init__``. The implicit import of
parent packages that Python performs is not an edge, so a package ``__init__`` re-exporting its
submodules is not a circle with them. A circle is a strongly connected component of this graph
with more than one module (or a module importing itself); there must be none.

**Function length.** No function or method (nested ones included, measured from its ``def`` line
to its last line) is longer than :data:`MAX_LINES` lines unless listed in
:data:`LONG_FUNCTION_EXCEPTIONS` with a reason; an exception that no longer applies (the function
is gone, or now short enough) fails too, so the list only shrinks.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCANNED = ("jaxgait", "continuation", "benchmarks", "studies")
PACKAGES = ("jaxgait", "continuation")

# The top-level private modules of jaxgait that every subpackage (not the CLI) may import: small
# shared utilities with no model knowledge. A new top-level ``jaxgait/_x.py`` must be added here
# (or made private to one subpackage), so that sharing it is a decision.
SHARED_INTERNALS = frozenset(
    {
        "_animate",  # matplotlib animations behind jaxgait.plotting.animate
        "_compile",  # compiler options and the persistent compilation cache
        "_config",  # float64 and environment configuration
        "_deprecate",  # the deprecated aliases' warnings (one release)
        "_exported",  # the store of lowered programs (jax.export) behind the compilation cache
        "_linalg",  # small dense linear algebra helpers
        "_plotting",  # matplotlib helpers behind jaxgait.plotting
        "_progress",  # progress bars of the long drivers
        "_signals",  # Ctrl-C handling of the long drivers
        "_small",  # tiny numeric helpers
        "_status",  # the shared Status enumeration and its words
        "_validate",  # argument checks that raise ValueError at the API boundary
        "_version",  # the package version (read by sweep stores without importing jaxgait)
    }
)

MAX_LINES = 80

# (path relative to the repository, qualified name) -> reason. Keep each reason to one line.
_SCRIPT = "script driver: one study's sequence of measurements, printed and saved in order"
LONG_FUNCTION_EXCEPTIONS = {
    # Integrators' and Newton's inner loops: one traced body each, whose pieces share many
    # traced locals; splitting them costs clarity and compile time.
    ("jaxgait/hybrid/_integrate.py", "integrate_phase"): "the hybrid integrator's traced loop",
    ("jaxgait/running/_stride.py", "advance_stride"): "the runner's resumable stride loop",
    # Benchmark and study scripts.
    ("benchmarks/bench_accuracy.py", "main"): _SCRIPT,
    ("benchmarks/bench_control.py", "main"): _SCRIPT,
    ("benchmarks/bench_gradient.py", "main"): _SCRIPT,
    ("benchmarks/bench_running.py", "main"): _SCRIPT,
    ("benchmarks/bench_running.py", "newton_profile"): _SCRIPT,
    ("benchmarks/bench_sweep.py", "study_atlas"): _SCRIPT,
    ("benchmarks/bench_sweep.py", "study_restarts"): _SCRIPT,
    ("benchmarks/profile_atlas.py", "main"): _SCRIPT,
    ("studies/compare_predictors.py", "main"): _SCRIPT,
    ("studies/design_studies.py", "_verify_one"): _SCRIPT,
    ("studies/design_studies.py", "main"): _SCRIPT,
    ("studies/identify_figure2.py", "main"): _SCRIPT,
    ("studies/running_figures.py", "families"): "the study's table: one Family entry per figure",
}

# (path, private module imported) -> reason: the only private imports a benchmark may make,
# for instrumentation that wraps a private function to time or capture it (no public hook
# exists).  Each must still be used; a new one is a decision, not an accident.
INSTRUMENTATION_IMPORTS = {
    ("benchmarks/profile_atlas.py", "jaxgait.gait._queue"): "times the queue's executables",
    ("benchmarks/profile_atlas.py", "jaxgait.sweep._job"): "times the job's guesses and pools",
    ("benchmarks/profile_atlas.py", "jaxgait.sweep._store"): "times the store's reads, writes",
    ("benchmarks/bench_sweep.py", "jaxgait.sweep._job"): "captures the warm-started pools",
}


# subpackages written for any GaitModel, and the model packages they must not import
ON_THE_GAIT_LAYER = ("control",)
MODEL_PACKAGES = ("running", "walking", "slip")


def _files(top):
    base = ROOT / top
    if not base.is_dir():
        return []
    return sorted(p for p in base.rglob("*.py") if "results" not in p.relative_to(base).parts)


def _module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_package(path):
    return path.name == "__init__.py"


class _Source:
    """All scanned files, parsed once."""

    def __init__(self):
        self.trees = {}  # module name -> ast
        self.paths = {}  # module name -> path
        self.packages = set()
        for top in SCANNED:
            for path in _files(top):
                name = _module_name(path)
                self.trees[name] = ast.parse(path.read_text(), filename=str(path))
                self.paths[name] = path
                if _is_package(path):
                    self.packages.add(name)

    def relpath(self, module):
        return self.paths[module].relative_to(ROOT).as_posix()

    def absolute(self, module, node):
        """The absolute module named by an ``ImportFrom`` node inside ``module``."""
        if node.level == 0:
            return node.module
        package = module if module in self.packages else module.rpartition(".")[0]
        base = package.split(".")
        if node.level > 1:
            base = base[: len(base) - (node.level - 1)]
        return ".".join(base + ([node.module] if node.module else []))

    def imports(self, module):
        """``(line, dotted target as written, resolved absolute module path, imported name)``."""
        out = []
        for node in ast.walk(self.trees[module]):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    out.append((node.lineno, alias.name, alias.name, None))
            elif isinstance(node, ast.ImportFrom):
                base = self.absolute(module, node)
                for alias in node.names:
                    out.append((node.lineno, f"{base}.{alias.name}", base, alias.name))
        return out

    def defining_module(self, module, name, seen=()):
        """The module that defines ``name`` as imported by ``from module import name``."""
        if f"{module}.{name}" in self.trees:
            return f"{module}.{name}"
        if module not in self.packages or (module, name) in seen:
            return module
        for node in self.trees[module].body:
            if isinstance(node, ast.ImportFrom):
                for alias in node.names:
                    if (alias.asname or alias.name) == name:
                        source = self.absolute(module, node)
                        if source in self.trees:
                            return self.defining_module(source, alias.name, seen + ((module, name),))
                        return module
        return module


@pytest.fixture(scope="module")
def source():
    return _Source()


def _private(dotted):
    parts = dotted.split(".")
    return parts[0] == "jaxgait" and any(
        p.startswith("_") and not (p.startswith("__") and p.endswith("__")) for p in parts[1:]
    )


def _violation(module, dotted):
    """Why importing ``dotted`` from ``module`` breaks the rules, or None."""
    parts = dotted.split(".")
    importer = module.split(".")
    if importer[0] == "continuation":
        return "continuation/ imports nothing from jaxgait" if parts[0] == "jaxgait" else None
    if not _private(dotted):
        return None
    if importer[0] in ("benchmarks", "studies"):
        return f"{importer[0]}/ imports public names only"
    if importer[:2] == ["jaxgait", "cli"]:
        if parts[:2] == ["jaxgait", "cli"]:
            return None  # its own modules
        return "jaxgait/cli/ imports public names only"
    first = parts[1]
    if first.startswith("_"):
        if first in SHARED_INTERNALS:
            return None
        return f"jaxgait.{first} is not a shared internal (SHARED_INTERNALS)"
    if len(importer) >= 2 and importer[1] == first:
        return None
    return f"private name of jaxgait.{first} imported outside its package"


def _instrumentation(path, dotted):
    return next((key for key in INSTRUMENTATION_IMPORTS
                 if key[0] == path and (dotted + ".").startswith(key[1] + ".")), None)


def test_no_private_import_of_another_package(source):
    found, used = [], set()
    for module in sorted(source.trees):
        path = source.relpath(module)
        for line, dotted, _, _ in source.imports(module):
            why = _violation(module, dotted)
            if why and _instrumentation(path, dotted):
                used.add(_instrumentation(path, dotted))
            elif why:
                found.append(f"{path}:{line}: {dotted} ({why})")
    assert not found, "private imports across packages:\n" + "\n".join(found)
    stale = sorted(set(INSTRUMENTATION_IMPORTS) - used)
    assert not stale, f"stale entries in INSTRUMENTATION_IMPORTS (remove them): {stale}"


def test_the_private_import_rule_can_fail():
    # The rule itself, on imports written the ways the source writes them.
    assert _violation("jaxgait.control._placement", "jaxgait.running._model.RunningModel")
    assert _violation("jaxgait.cli._sweep", "jaxgait._validate.writable_dir")
    assert _violation("benchmarks.bench_sweep", "jaxgait.sweep._run.CONVERGED")
    assert _violation("continuation._palc", "jaxgait.gait.find_cycle")
    assert _violation("jaxgait.sweep._run", "jaxgait._nonexistent.name")
    assert _violation("jaxgait.sweep._run", "jaxgait.gait._api._positive_int")
    assert not _violation("jaxgait.sweep._run", "jaxgait.sweep._job._Job")
    assert not _violation("jaxgait.sweep._run", "jaxgait._validate.positive_int")
    assert not _violation("jaxgait.cli._sweep", "jaxgait.cli._common.UsageError")
    assert not _violation("jaxgait.cli._sweep", "jaxgait.sweep.StartCode")


def _model_import(module, dotted):
    """Why ``module`` (of a layer on the gait layer) may not import ``dotted``, or None."""
    importer, parts = module.split("."), dotted.split(".")
    if importer[0] != "jaxgait" or len(importer) < 2 or importer[1] not in ON_THE_GAIT_LAYER:
        return None
    if parts[0] == "jaxgait" and len(parts) >= 2 and parts[1] in MODEL_PACKAGES:
        return f"jaxgait.{importer[1]} sits on the gait layer: no import of jaxgait.{parts[1]}"
    return None


def test_control_imports_no_model_package(source):
    found = [f"{source.relpath(m)}:{line}: {dotted} ({why})"
             for m in sorted(source.trees) for line, dotted, _, _ in source.imports(m)
             if (why := _model_import(m, dotted))]
    assert not found, "model imports in the gait-layer packages:\n" + "\n".join(found)
    # the rule itself can fail (relative, absolute, function-level imports alike)
    node = ast.parse("from ..running import landing_stride").body[0]
    dotted = f"{source.absolute('jaxgait.control._placement', node)}.landing_stride"
    assert _model_import("jaxgait.control._placement", dotted)
    assert _model_import("jaxgait.control", "jaxgait.walking._exact.exact_step")
    assert not _model_import("jaxgait.control._placement", "jaxgait.gait.find_cycle")
    assert not _model_import("jaxgait.models._running", "jaxgait.running.RunningModel")


def test_relative_imports_resolve_to_their_absolute_module(source):
    # ``from ..gait._api import x`` inside jaxgait/sweep/_run.py is ``jaxgait.gait._api``.
    node = ast.parse("from ..gait._api import x\nfrom . import _job\nfrom .. import gait").body
    assert source.absolute("jaxgait.sweep._run", node[0]) == "jaxgait.gait._api"
    assert source.absolute("jaxgait.sweep._run", node[1]) == "jaxgait.sweep"
    assert source.absolute("jaxgait.sweep", node[2]) == "jaxgait"
    # a package's re-export leads to the defining module
    assert source.defining_module("jaxgait.gait", "find_cycle") == "jaxgait.gait._api"
    assert source.defining_module("jaxgait.sweep", "_job") == "jaxgait.sweep._job"


def test_shared_internals_list_is_current(source):
    on_disk = {m.split(".")[1] for m in source.trees if m.count(".") == 1 and m.startswith("jaxgait._")}
    assert on_disk == SHARED_INTERNALS, (
        f"top-level private modules not listed: {sorted(on_disk - SHARED_INTERNALS)}; "
        f"listed but gone: {sorted(SHARED_INTERNALS - on_disk)}"
    )


def _graph(source):
    edges = {m: {} for m in source.trees if m.split(".")[0] in PACKAGES}
    for module in edges:
        for line, dotted, base, name in source.imports(module):
            if name is None:
                target = dotted if dotted in source.trees else None
            elif base in source.trees:
                target = source.defining_module(base, name)
            else:
                target = None
            if target in edges:
                edges[module].setdefault(target, line)
    return edges


def _strongly_connected(edges):
    """Tarjan's algorithm, iterative."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                out.append(sorted(component))
    return out


def test_strongly_connected_finds_a_circle():
    # The detector itself must be able to fail: a three-module circle and a self-import.
    edges = {"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}, "e": {"e": 1}}
    components = _strongly_connected(edges)
    assert ["a", "b", "c"] in components and ["d"] in components and ["e"] in components


def test_no_import_circle(source):
    edges = _graph(source)
    circles = [c for c in _strongly_connected(edges) if len(c) > 1 or c[0] in edges[c[0]]]
    lines = []
    for circle in circles:
        lines.append(" <-> ".join(circle))
        for module in circle:
            for target, line in sorted(edges[module].items()):
                if target in circle:
                    lines.append(f"    {source.relpath(module)}:{line} imports {target}")
    assert not circles, "import circles:\n" + "\n".join(lines)


def _function_lengths(tree):
    out = {}

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    out[name] = child.end_lineno - child.lineno + 1
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def test_no_long_function(source):
    lengths = {
        (source.relpath(m), name): n for m in source.trees for name, n in _function_lengths(source.trees[m]).items()
    }
    long = {key: n for key, n in lengths.items() if n > MAX_LINES}
    unlisted = sorted(f"{p} {q}: {long[p, q]} lines" for p, q in long if (p, q) not in LONG_FUNCTION_EXCEPTIONS)
    stale = sorted(
        f"{p} {q}: " + (f"now {lengths[p, q]} lines" if (p, q) in lengths else "gone")
        for p, q in LONG_FUNCTION_EXCEPTIONS
        if (p, q) not in long
    )
    assert not unlisted, f"functions over {MAX_LINES} lines (split them or list them with a reason):\n" + "\n".join(
        unlisted
    )
    assert not stale, "stale entries in LONG_FUNCTION_EXCEPTIONS (remove them):\n" + "\n".join(stale)
