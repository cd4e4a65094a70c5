"""The documentation site builds, strictly, and its generated pages are complete.

``mkdocs build --strict`` (a subprocess, into a temporary folder) must succeed with no
warning: no broken link, no missing cross-reference, no docstring griffe cannot read.  The
built pages are then compared with the library itself, imported here (not with the hook's
own lists):

- every public package has an API page, and the page documents every public name of the
  package: the names its ``__init__.py`` re-exports or defines (``docs/_hooks.py``'s reading of
  the source) are each a heading of the page, exist on the imported module, and include every
  public non-module attribute the imported module has;
- the CLI page has every subcommand that ``jaxgait --help`` lists, with every option string of
  its parser;
- the status page has one row per registered status — code, word, kind — and no other;
- every notebook in ``notebooks/`` is a page, and the changelog page is ``CHANGELOG.md``;
- the README stays short (≤ 200 lines), keeps the quick start's two commands, and names no
  machine path; neither does any page source.

The build (the session fixture ``site``, shared with tests/test_browser.py and across the
pytest-xdist workers) takes ~40 s on 2 cores (griffe reads the sources statically: nothing is
compiled but the handful of eager operations that importing jaxgait runs for the CLI and status
pages).  The gallery (docs/gallery.md) lists every figure of both papers, each with its notebook
or what is missing, and links every notebook.
"""
from __future__ import annotations

import html
import importlib
import importlib.util
import inspect
import os
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
QUICK_START = ("pip install . && jaxgait locus --param K_hip --from 0.05 --to 0.5",
               "pip install '.[test]' && python -m pytest")
PAGE = {"jaxgait": "jaxgait", "continuation": "continuation"}  # else the last component


def _hooks():
    spec = importlib.util.spec_from_file_location("jaxgait_docs_hooks", ROOT / "docs" / "_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build_site(out: pathlib.Path) -> tuple[int, str]:
    """``mkdocs build --strict -d out``: ``(return code, log)``."""
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.fixture(scope="session")
def site(tmp_path_factory):
    """The built site, once per test session: the pytest-xdist workers share one build (the
    first to ask builds it under a file lock in the session's common temporary folder, the
    others wait and reuse it), so tests/test_browser.py costs no second build."""
    import fcntl
    import json

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # pytest-N/, shared by the session's workers (popen-gwK/ each)
    out, record = base / "docs-site", base / "docs-site.json"
    with open(base / "docs-site.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not record.exists():
            code, log = build_site(out)
            record.write_text(json.dumps({"returncode": code, "log": log}))
        result = json.loads(record.read_text())
    assert result["returncode"] == 0, result["log"]
    assert "WARNING" not in result["log"], result["log"]
    return out


def _page(site, uri: str) -> str:
    return (site / uri / "index.html").read_text()


def _text(fragment: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", fragment)).strip()


@pytest.mark.parametrize("package", _hooks().API_PACKAGES)
def test_api_page_documents_every_public_name(site, package):
    hooks = _hooks()
    names = hooks.documented_names(package)
    module = importlib.import_module(package)
    # the source's public names are the module's: each exists, and none is missing
    for name in names:
        assert hasattr(module, name), f"{package}.{name} in __init__.py but not on the module"
    runtime = {n for n, v in vars(module).items()
               if not n.startswith("_") and not inspect.ismodule(v)}
    assert runtime <= set(names), f"{package}: public but undocumented: {runtime - set(names)}"
    page = _page(site, "api/" + PAGE.get(package, package.rsplit(".", 1)[-1]))
    ids = set(re.findall(r'id="([^"]+)"', page))
    missing = [n for n in names if f"{package}.{n}" not in ids]
    assert not missing, f"{package}: no heading for {missing}"


def test_cli_page_has_every_subcommand_and_option(site):
    import argparse

    from jaxgait.cli import build_parser

    parser = build_parser()
    listed = re.search(r"\{([a-z,]+)\}", parser.format_usage()).group(1).split(",")
    page = _text(_page(site, "reference/cli"))
    subs = {a.dest: a for a in parser._actions if isinstance(a, argparse._SubParsersAction)}
    choices = next(iter(subs.values())).choices
    assert set(listed) == set(choices)
    for name in listed:
        assert f"usage: jaxgait {name}" in page, name
        section = page[page.index(f"usage: jaxgait {name}"):]
        end = section.find("usage: jaxgait ", 1)  # the next subcommand's help
        section = section if end < 0 else section[:end]
        for action in choices[name]._actions:
            for option in action.option_strings:
                pattern = rf"(?<![\w-]){re.escape(option)}(?![\w-])"
                assert re.search(pattern, section), (name, option)


def _public_packages() -> list[str]:
    import pkgutil

    import jaxgait

    return [f"jaxgait.{m.name}" for m in pkgutil.iter_modules(jaxgait.__path__)
            if not m.name.startswith("_")]


def test_every_public_package_has_an_api_page():
    """A new public package needs its page: docs/api/NAME.md, the nav, and API_PACKAGES in
    docs/_hooks.py (the command line is documented by the CLI reference instead)."""
    documented = set(_hooks().API_PACKAGES)
    assert {"jaxgait", "continuation"} <= documented
    missing = [p for p in _public_packages() if p != "jaxgait.cli" and p not in documented]
    assert not missing, f"no API page for {missing}"


def test_status_page_is_the_registry(site):
    import jaxgait

    for package in _public_packages():  # each registers its statuses on import
        importlib.import_module(package)
    registry = {(int(i.member), i.word, i.kind) for i in jaxgait.all_statuses()}
    page = _page(site, "reference/statuses")
    rows = set()
    for row in re.findall(r"<tr>(.*?)</tr>", page, flags=re.S):
        cells = [_text(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row, flags=re.S)]
        if cells:
            rows.add((int(cells[0]), cells[1], cells[2]))
    assert rows == registry


def test_notebooks_and_changelog_are_pages(site):
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        assert (site / "notebooks" / nb.stem / "index.html").exists(), nb.name
    first_entry = next(line for line in (ROOT / "CHANGELOG.md").read_text().splitlines()
                       if line.startswith("## "))
    assert _text(first_entry[3:]) in _text(_page(site, "changelog"))


def test_readme_is_short_and_keeps_the_quick_start():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", readme, flags=re.S).group(1)
    assert block.splitlines() == list(QUICK_START)


def test_no_machine_paths_in_readme_or_pages():
    sources = [ROOT / "README.md", ROOT / "mkdocs.yml", *sorted((ROOT / "docs").rglob("*.md"))]
    for path in sources:
        text = path.read_text()
        for bad in ("/tmp/", "/work/", "/root/", "/home/"):
            assert bad not in text, f"{path.relative_to(ROOT)} names {bad}"


GALLERY_FIGURES = {"running": 23, "walking": 22}  # the number of figures in each paper


def test_gallery_lists_every_figure_of_both_papers(site):
    """docs/gallery.md: one table per paper, each figure 1…N (sub-panels a, b, c allowed) with
    a status; a figure a notebook makes links that notebook's page, one that none makes says
    what is missing; every notebook in ``notebooks/`` is linked from the gallery."""
    page = _page(site, "gallery")
    page = page[page.index("<article"):page.index("</article>")]  # not the navigation's links
    sections = re.split(r"<h2[^>]*>", page)[1:]
    tables = {}
    for section in sections:
        title = _text(section[:section.index("</h2>")]).lower()
        paper = next((p for p in GALLERY_FIGURES if p in title), None)
        if paper:
            tables[paper] = section
    assert set(tables) == set(GALLERY_FIGURES), list(tables)
    for paper, section in tables.items():
        seen = set()
        for row in re.findall(r"<tr>(.*?)</tr>", section, flags=re.S):
            cells = re.findall(r"<td[^>]*>(.*?)</td>", row, flags=re.S)
            if not cells:
                continue
            number, caption, status, notebook, missing = cells
            figure = re.fullmatch(r"(\d+)([a-c]?)", _text(number))
            assert figure, (paper, _text(number))
            seen.add(int(figure.group(1)))
            assert _text(caption), (paper, _text(number))
            assert _text(status) in ("yes", "part", "no", "diagram"), (paper, _text(number))
            links = re.findall(r'href="([^"]+)"', notebook)
            if _text(status) in ("yes", "part"):
                assert links and all(re.match(r"(\.\./)?notebooks/\w+/", h) for h in links), \
                    (paper, _text(number), links)
            if _text(status) == "no":
                assert not links and _text(missing) not in ("", "—"), (paper, _text(number))
        assert seen == set(range(1, GALLERY_FIGURES[paper] + 1)), (paper, sorted(seen))
    linked = set(re.findall(r'href="(?:\.\./)?notebooks/(\w+)/', page))
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        assert nb.stem in linked, f"notebooks/{nb.name} is not linked from docs/gallery.md"
