"""``python -m analysis.survival``: see ``analysis.survival.cli``."""

import sys

from analysis.survival.cli import main

sys.exit(main())
