"""Order of the notebooks when they are run on their own (``python -m pytest notebooks``): the
two that compute (walking ~75 s, root_loci ~70 s on 2 cores) first, one per xdist worker, then
the ones that only load stored results (friction, design, identify_figure2: a few seconds
each).  In the whole suite (``python -m pytest``: ``testpaths`` holds ``tests`` and
``notebooks``) ``tests/conftest.py`` places them among the test files and this hook stands
aside."""

SLOW_FIRST = ("walking.ipynb", "root_loci.ipynb")


def pytest_collection_modifyitems(config, items):
    if not all(item.nodeid.endswith(".ipynb") for item in items):
        return

    def rank(item):
        name = item.nodeid.split("::")[0].rsplit("/", 1)[-1]
        return SLOW_FIRST.index(name) if name in SLOW_FIRST else len(SLOW_FIRST)

    items[:] = sorted(items, key=rank)
