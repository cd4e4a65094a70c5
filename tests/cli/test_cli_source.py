"""The command line knows no model (issue 29): ``jaxgait/cli/*.py`` holds no model name as a
string and imports only public names of other packages.

Checked over the source with :mod:`ast`, so that only string constants count, not comments
or identifiers.  Docstrings are left out of the name check: they are documentation (a usage
example may name a built-in model) and no behaviour can depend on them; every other string
constant, f-string parts included, is checked.  The names are the registry's built-ins and a
few spellings of them.
"""
from __future__ import annotations

import ast
import pathlib

CLI = pathlib.Path(__file__).resolve().parents[2] / "jaxgait" / "cli"
MODEL_NAMES = {"running", "walking", "slip"}
OURS = {"jaxgait", "continuation"}  # the project's packages (others' privates are theirs)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _docstrings(tree) -> set:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                             ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and \
                    isinstance(first.value.value, str):
                out.add(id(first.value))
    return out


def _sources():
    files = sorted(CLI.glob("*.py"))
    assert len(files) >= 8, files  # the check looks at the real package
    return [(f, ast.parse(f.read_text(), str(f))) for f in files]


def test_cli_holds_no_model_name():
    found = []
    for path, tree in _sources():
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                    id(node) not in docs:
                words = node.value.strip(" .,:;()'\"").lower()
                if words in MODEL_NAMES or words in {f"--model {n}" for n in MODEL_NAMES}:
                    found.append(f"{path.name}:{node.lineno}: {node.value!r}")
    assert not found, "model names in jaxgait/cli: " + "; ".join(found)


def test_the_checks_can_fail():
    """The checks can fail: a literal ``"walking"`` is found, a docstring is not; a private
    name is private, a dunder is not."""
    tree = ast.parse('"""running in a docstring"""\nx = "walking"\n')
    docs = _docstrings(tree)
    hits = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str) and id(n) not in docs and n.value in MODEL_NAMES]
    assert hits == ["walking"]
    assert _private("_check_names") and _private("_validate") and not _private("__version__")


def test_cli_imports_only_public_names():
    bad = []
    for path, tree in _sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:  # within jaxgait.cli: its own modules
                    continue
                parts = (node.module or "").split(".")
                if parts[0] not in OURS:
                    continue
                if any(_private(p) for p in parts) or any(_private(a.name) for a in node.names):
                    bad.append(f"{path.name}:{node.lineno}: from {node.module} import "
                               + ", ".join(a.name for a in node.names))
            elif isinstance(node, ast.Import):
                for a in node.names:
                    parts = a.name.split(".")
                    if parts[0] in OURS and any(_private(p) for p in parts):
                        bad.append(f"{path.name}:{node.lineno}: import {a.name}")
    assert not bad, "private imports in jaxgait/cli: " + "; ".join(bad)
