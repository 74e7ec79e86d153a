"""``python -m analysis.confirm``: see ``analysis.confirm.cli``."""

import sys

from analysis.confirm.cli import main

sys.exit(main())
