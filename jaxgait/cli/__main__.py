"""``python -m jaxgait.cli``: the ``jaxgait`` command line."""
import sys

from . import main

sys.exit(main())
