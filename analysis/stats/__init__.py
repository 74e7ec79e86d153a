"""The two statistical rules of analysis/, one module each (arrays in, numbers and dicts out):

- ``analysis.stats.exploratory``: Mann-Whitney's rank test, the Hodges-Lehmann shift, Holm
  across a family (the reports made before the plan: ``analysis.reproduce``, ``claims``,
  ``robustness``);
- ``analysis.stats.confirmatory``: the plan's rule (``analysis/plan.toml``): effects on the
  baseline's gap, the paper's effect with its own error, sized verdicts, Bonferroni within a
  family, repeated intervals at interim looks (``analysis.confirm``).
"""
