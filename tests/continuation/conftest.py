"""Make ``import continuation`` find the package, not this test folder.

This folder has no ``__init__.py``, so pytest puts ``tests/`` on ``sys.path`` and
``tests/continuation`` would shadow the real package as a namespace package (the editable
install's finder runs after the path finder).  A regular package anywhere on ``sys.path`` wins
over a namespace portion, so putting the repository root on the path is enough.
"""
import pathlib
import sys

_ROOT = str(pathlib.Path(__file__).resolve().parents[2])
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)
