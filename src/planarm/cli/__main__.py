"""``python -m planarm.cli``: the ``planarm`` command."""

import sys

from . import main

sys.exit(main())
