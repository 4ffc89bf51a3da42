"""``python -m massprops``: the ``massprops`` command."""

import sys

from massprops.cli import main

sys.exit(main())
