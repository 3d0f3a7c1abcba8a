"""The ``uvms`` command line: :func:`main` parses the arguments and runs one verb.

One module per verb (``run.py``, ``compare.py``, ...), each with a
``register(subparsers)``; :mod:`uvms.cli.main` lists them, :mod:`uvms.cli.console`
holds what they print with (progress bar, status lines, the tracking table).
"""

from .main import main

__all__ = ["main"]
