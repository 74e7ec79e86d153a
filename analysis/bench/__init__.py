"""The benchmarks: ``python -m analysis.bench`` (``__main__``: bqlmj's loops against baselines run in
the same process), ``yardsticks`` (the hand-written baselines, which share no code with bqlmj) and
``trees.sh`` (whole runs timed in two checkouts)."""
