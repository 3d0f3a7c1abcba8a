"""``python -m uvms.cli``: the same as the ``uvms`` command."""

import sys

from .main import main

sys.exit(main())
