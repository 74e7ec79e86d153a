"""``python -m analysis.robustness``: see ``analysis.robustness.cli``."""

import sys

from analysis.robustness.cli import main

sys.exit(main())
