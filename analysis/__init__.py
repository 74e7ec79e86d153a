"""The paper's tables and figures re-run, the confirmatory reproduction and the benchmarks
(``python -m analysis.<tool>`` from a clone). They need the ``analysis`` extra: scipy and
matplotlib (``pip install -e '.[analysis]'``)."""

import sys

try:
    import matplotlib  # noqa: F401
    import scipy  # noqa: F401
except ImportError as e:
    message = f"analysis needs the analysis extra ({e.name} is missing): pip install -e '.[analysis]'"
    if sys.argv and sys.argv[0] == "-m":  # python -m analysis.X: one line, not a traceback
        print(f"python -m analysis: error: {message}", file=sys.stderr)
        raise SystemExit(2) from None
    raise ImportError(message) from None
