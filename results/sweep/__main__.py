"""``python -m results.sweep``: the sweep's command line (``results.sweep.cli``)."""

import sys

from results.sweep.cli import main

sys.exit(main())
