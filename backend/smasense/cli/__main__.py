"""``python -m smasense.cli``: the ``smasense`` command."""

import sys

from smasense.cli import main

sys.exit(main())
