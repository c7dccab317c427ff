"""``python -m egocp``: the ``egocp`` command."""

import sys

from egocp.cli import main

sys.exit(main())
