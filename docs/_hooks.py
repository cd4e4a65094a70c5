"""mkdocs hooks: the generated pages of the site (``hooks:`` in ``mkdocs.yml``).

- the API pages: ``<!-- gen:api PACKAGE -->`` becomes a mkdocstrings ``::: PACKAGE`` block
  whose ``members`` are the package's public names — its ``__all__`` where it has one, else
  the names its ``__init__.py`` re-exports (``from ._x import name as name``) or defines —
  read from the source with :mod:`ast` (griffe then documents them statically: nothing of
  jaxgait runs for the API pages);
- the CLI reference: ``<!-- gen:cli -->`` becomes the ``--help`` of ``jaxgait`` and of each
  subcommand, from :func:`jaxgait.cli.build_parser` (importing it compiles nothing);
- the status table: ``<!-- gen:statuses -->`` becomes a table of every registered status
  (``jaxgait.all_statuses()``, after importing every public package: each registers its own);
- the notebooks in ``notebooks/`` are added as pages ``notebooks/NAME.ipynb`` (rendered by
  mkdocs-jupyter, not executed: the test suite executes them).

The helpers are plain functions so that ``tests/test_docs.py`` can compare the built pages
with the same public names.
"""
from __future__ import annotations

import argparse
import ast
import html
import os
import pathlib
import re
import sys

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = pathlib.Path(__file__).resolve().parents[1]
# the packages with a page of their own in the API reference
API_PACKAGES = ("jaxgait", "jaxgait.running", "jaxgait.walking", "jaxgait.gait",
                "jaxgait.hybrid", "jaxgait.sweep", "jaxgait.design", "jaxgait.control",
                "jaxgait.plotting", "jaxgait.models", "jaxgait.slip", "continuation")


def _source(package: str) -> pathlib.Path:
    path = ROOT.joinpath(*package.split("."))
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def public_names(package: str) -> list[str]:
    """The public names of ``package`` in source order: its ``__all__`` if it defines one,
    else every name its module re-exports with an ``as`` import or defines at top level,
    private names (``_x``) left out."""
    tree = ast.parse(_source(package).read_text())
    names: list[str] = []
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return [ast.literal_eval(e) for e in node.value.elts]
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names += [a.asname for a in node.names if a.asname]
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            names.append(node.name)
        elif isinstance(node, ast.Assign):
            names += [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.append(node.target.id)
    seen: dict[str, None] = {}
    for n in names:
        if not n.startswith("_"):
            seen.setdefault(n, None)
    return list(seen)


def documented_names(package: str) -> list[str]:
    """The names ``package``'s API page documents: its public names less the packages that
    have a page of their own (``jaxgait.gait`` is on its page, not on ``jaxgait``'s)."""
    return [n for n in public_names(package) if f"{package}.{n}" not in API_PACKAGES]


def api_block(package: str) -> str:
    members = ", ".join(documented_names(package))
    return (f"::: {package}\n    options:\n      members: [{members}]\n"
            "      show_submodules: true\n")


def _import_jaxgait():
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))


def subcommand_parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """``{name: parser}`` of the subcommands of ``parser``, in the order they were added."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def cli_markdown() -> str:
    """Each command's ``--help`` as it prints at 100 columns."""
    _import_jaxgait()
    os.environ["COLUMNS"] = "100"
    from jaxgait.cli import build_parser

    parser = build_parser()
    parts = ["## `jaxgait`\n", "```text\n" + parser.format_help().rstrip() + "\n```\n"]
    for name, sub in subcommand_parsers(parser).items():
        parts += [f"## `jaxgait {name}`\n", "```text\n" + sub.format_help().rstrip() + "\n```\n"]
    return "\n".join(parts)


def import_every_package() -> list[str]:
    """Import every public subpackage and module of jaxgait (each registers its statuses on
    import); their names."""
    _import_jaxgait()
    import importlib
    import pkgutil

    import jaxgait

    names = [f"jaxgait.{m.name}" for m in pkgutil.iter_modules(jaxgait.__path__)
             if not m.name.startswith("_")]
    for name in names:
        importlib.import_module(name)
    return names


def status_rows() -> list[tuple[int, str, str, str, str]]:
    """``(code, word, kind, enum member, why)`` for every registered status (``why``: the
    message after its word, or a dash)."""
    import_every_package()
    import jaxgait

    rows = []
    for info in jaxgait.all_statuses():
        # a message is "word: why (what to try)" or the word alone
        why = info.message[len(info.word):].lstrip(": ") or "—"
        rows.append((int(info.member), info.word, info.kind,
                     f"{type(info.member).__name__}.{info.member.name}", why))
    return rows


def statuses_markdown() -> str:
    def cell(text: str) -> str:
        return html.escape(text, quote=False).replace("|", "\\|")

    lines = ["| code | status (word) | kind | enum member | meaning (and what to try) |",
             "|---:|---|---|---|---|"]
    for code, word, kind, member, message in status_rows():
        lines.append(f"| {code} | {cell(word)} | {kind} | `{member}` | {cell(message)} |")
    return "\n".join(lines) + "\n"


_MARKER = re.compile(r"<!--\s*gen:(api|cli|statuses)\s*([\w.]*)\s*-->")


def _expand(match: re.Match) -> str:
    kind, arg = match.group(1), match.group(2)
    if kind == "api":
        return api_block(arg)
    if kind == "cli":
        return cli_markdown()
    return statuses_markdown()


def on_page_markdown(markdown, page, config, files):
    return _MARKER.sub(_expand, markdown)


# the docstrings cross-reference in reStructuredText roles (:func:`name`); on the site the
# name alone shows, as code
_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):<code>~?")


def on_page_content(html_text, page, config, files):
    return _ROLE.sub("<code>", html_text)


@event_priority(100)  # before mkdocs-jupyter's on_files, which wraps the notebooks it renders
def on_files(files, config):
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        uri = f"notebooks/{path.name}"
        if files.get_file_from_path(uri) is None:
            files.append(File(uri, str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files
