"""The documentation site, served and loaded in a real browser (headless Chromium).

The site that tests/test_docs.py builds (its session fixture ``site``: one build per test
session, shared with the pytest-xdist workers) is served by an ``http.server`` thread on
127.0.0.1 (a free port) and driven by playwright-python against the system's Chromium (Debian's
``chromium`` package; playwright's own browser download is never used).  Checked:

- the home page, an API page, the CLI page, the gallery index and two gallery (notebook)
  pages load with no console error, no uncaught script error, no failed request and no HTTP
  error, show their content, and every ``<img>`` has a non-zero natural width (lazy images are
  made eager and decoded first);
- the site search (mkdocs-material's: a web worker that fetches ``search/search_index.json``)
  finds ``find_cycle`` and links its API entry;
- the same checks flag a broken page (a missing image, a console error, a script error, a
  404): they can fail;
- a full-page screenshot of a gallery page (``notebooks/root_loci``) is saved as a test
  artefact: ``$JAXGAIT_TEST_ARTEFACTS/gallery-root_loci.png`` when that variable names a folder
  (created if missing), else ``gallery-root_loci.png`` in the test's pytest temporary folder
  (``pytest-of-USER/pytest-N/test_gallery_screenshot0/``, kept for the last 3 sessions).

Without Chromium (``chromium`` on PATH, or ``$JAXGAIT_CHROMIUM``) or playwright the tests skip
with the reason on a developer machine, and *fail* where a browser is required:
``JAXGAIT_REQUIRE_BROWSER=1`` (``.ci/run`` exports it and installs Chromium first), or ``CI``
set (unless ``JAXGAIT_REQUIRE_BROWSER=0``).  The checks take ~10–15 s beyond the site's build.
"""
from __future__ import annotations

import dataclasses
import functools
import http.server
import os
import pathlib
import re
import shutil
import threading

import pytest

from test_docs import site  # noqa: F401  (the session's one build of the site)

PAGES = {  # uri → a CSS selector that only the rendered page's content matches
    "": "a[href='getting-started/']",
    "api/running/": "[id='jaxgait.running.find_cycle']",
    "reference/cli/": "code:has-text('usage: jaxgait locus')",
    "gallery/": "table td",
    "notebooks/root_loci/": ".jp-Notebook, .jupyter-wrapper",
    "notebooks/walking/": ".jp-Notebook, .jupyter-wrapper",
}
#: pages whose content has images (the gallery's two animations), and how many at least
PAGES_WITH_IMAGES = {"gallery/": 2}
SCREENSHOT_PAGE = "notebooks/root_loci/"
LOAD_TIMEOUT_MS = 30_000


def _browser_required() -> bool:
    flag = os.environ.get("JAXGAIT_REQUIRE_BROWSER", "")
    if flag in ("0", "1"):
        return flag == "1"
    return os.environ.get("CI", "").lower() not in ("", "0", "false", "no")


def _unavailable(reason: str):
    if _browser_required():
        pytest.fail(f"{reason}; a browser is required here (JAXGAIT_REQUIRE_BROWSER=1 or CI "
                    "set): install Debian's chromium (.ci/run does) and the test extra")
    pytest.skip(f"{reason} (set JAXGAIT_REQUIRE_BROWSER=1 to make this a failure)")


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium (the system's executable) driven by playwright."""
    executable = (os.environ.get("JAXGAIT_CHROMIUM") or shutil.which("chromium")
                  or shutil.which("chromium-browser"))
    if not executable:
        _unavailable("no Chromium executable (chromium on PATH, or $JAXGAIT_CHROMIUM)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright-python is not installed (pip install '.[test]')")
    with sync_playwright() as pw:
        # playwright adds --no-sandbox by default (Chromium refuses to run as root without it)
        chromium = pw.chromium.launch(executable_path=executable, headless=True)
        yield chromium
        chromium.close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the base class's signature
        pass


@pytest.fixture(scope="module")
def base_url(browser, request):
    """The built site served on 127.0.0.1 at a free port (the build is asked for only once a
    browser is known to be there, so a skip costs no build)."""
    root = request.getfixturevalue("site")
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()
    thread.join(timeout=10)


@dataclasses.dataclass
class PageReport:
    """What went wrong while a page loaded: console errors, uncaught script errors, failed
    requests, HTTP errors, and the images (``(src, naturalWidth)``) of the loaded page."""

    console_errors: list = dataclasses.field(default_factory=list)
    script_errors: list = dataclasses.field(default_factory=list)
    failed_requests: list = dataclasses.field(default_factory=list)
    http_errors: list = dataclasses.field(default_factory=list)
    images: list = dataclasses.field(default_factory=list)

    @property
    def problems(self) -> list:
        broken = [src for src, width in self.images if not width]
        return (self.console_errors + self.script_errors + self.failed_requests
                + self.http_errors + [f"image with naturalWidth 0: {src}" for src in broken])


_IMAGES_JS = """async () => {
    const images = [...document.images];
    for (const img of images) img.loading = "eager";
    await Promise.all(images.map((img) => img.decode().catch(() => null)));
    return images.map((img) => [(img.currentSrc || img.src).slice(0, 200), img.naturalWidth]);
}"""


def _watch(page) -> PageReport:
    report = PageReport()
    page.on("console", lambda m: m.type == "error" and report.console_errors.append(
        f"console error: {m.text}"))
    page.on("pageerror", lambda e: report.script_errors.append(f"script error: {e}"))
    page.on("requestfailed", lambda r: report.failed_requests.append(
        f"request failed: {r.url} ({r.failure})"))
    page.on("response", lambda r: r.status >= 400 and report.http_errors.append(
        f"HTTP {r.status}: {r.url}"))
    return report


def _load(page, url: str, report: PageReport) -> PageReport:
    # "load": the page, its styles, scripts and images; the search index that the theme's
    # worker fetches afterwards is checked by test_search_finds_find_cycle
    page.goto(url, wait_until="load", timeout=LOAD_TIMEOUT_MS)
    report.images = [tuple(i) for i in page.evaluate(_IMAGES_JS)]
    return report


@pytest.fixture(scope="module")
def context(browser):
    """One browser context (its cache shared by the pages: the theme's assets load once)."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    yield ctx
    ctx.close()


@pytest.fixture
def page(context):
    tab = context.new_page()
    yield tab
    tab.close()


@pytest.mark.parametrize("uri", list(PAGES))
def test_page_loads_cleanly(page, base_url, uri):
    report = _load(page, base_url + uri, _watch(page))
    assert not report.problems, f"/{uri}: " + "\n".join(report.problems)
    assert page.locator(PAGES[uri]).count() > 0, f"/{uri}: no {PAGES[uri]!r}: not rendered"
    assert page.title(), f"/{uri}: no title"
    if uri in PAGES_WITH_IMAGES:  # the check of the images has something to check
        assert len(report.images) >= PAGES_WITH_IMAGES[uri], (uri, report.images)


def test_search_finds_find_cycle(page, base_url):
    report = _load(page, base_url, _watch(page))
    box = page.locator("input.md-search__input")
    box.fill("find_cycle")  # the worker loads the index on first use; results follow it
    page.locator(".md-search-result__item").first.wait_for(timeout=LOAD_TIMEOUT_MS)
    hrefs = [a.get_attribute("href") or "" for a in
             page.locator(".md-search-result__item a").all()]
    assert any(re.search(r"#jaxgait\.(running|gait)\.find_cycle$", h) for h in hrefs), hrefs
    assert not report.problems, "\n".join(report.problems)


def test_the_checks_see_a_broken_page(page, base_url):
    """A page with a missing image, a console error and a script error, and a missing page:
    each is reported (the checks above can fail)."""
    broken = base_url + "__broken__/"
    page.route(broken, lambda route: route.fulfill(
        status=200, content_type="text/html",
        body="<!doctype html><title>b</title><img src='/no-such-image.png'>"
             "<script>console.error('planted'); undefined_function();</script>"))
    report = _load(page, broken, _watch(page))
    assert any("planted" in e for e in report.console_errors), report
    assert any("undefined_function" in e for e in report.script_errors), report
    assert any("no-such-image.png" in e for e in report.http_errors), report
    assert [w for _, w in report.images] == [0], report.images
    missing = _load(page, base_url + "no-such-page/", _watch(page))
    assert any("HTTP 404" in e for e in missing.http_errors), missing


def test_gallery_screenshot(page, base_url, tmp_path):
    """The artefact: see the module docstring for where it is saved."""
    folder = os.environ.get("JAXGAIT_TEST_ARTEFACTS")
    out = pathlib.Path(folder) if folder else tmp_path
    out.mkdir(parents=True, exist_ok=True)
    path = out / ("gallery-" + SCREENSHOT_PAGE.strip("/").split("/")[-1] + ".png")
    report = _load(page, base_url + SCREENSHOT_PAGE, _watch(page))
    page.screenshot(path=str(path), full_page=True)
    assert not report.problems, "\n".join(report.problems)
    from PIL import Image  # matplotlib's dependency

    with Image.open(path) as image:
        assert image.width == 1280 and image.height >= 900, image.size
        colours = image.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is None or len(colours) > 50, "a blank screenshot"
