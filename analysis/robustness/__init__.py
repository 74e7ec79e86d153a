"""Do the backward-Q claims survive MuJoCo's physics variants? ``python -m analysis.robustness``.

Runs the variant study that ``analysis/robustness.toml`` fixes: each of its claims (plan v3's,
``analysis/plan.toml``) on each of its task's variants (``bqlmj.variants``), under
``mujoco-native`` and plan v3's preset, on plan v3's seed, so that run k of a variant pairs with
run k of the base, plan v3's confirmatory run on ``mujoco-native`` (``analysis/report/mujoco-native/``,
whose journal is read and never written). The question per cell is the change
Delta e = e_variant - e_base (``stats.confirmatory.change_effect``): unchanged, weakened, vanished,
reversed, strengthened or inconclusive, Bonferroni over a task's claims on a variant, with the
cell's power against "the base effect vanished" and its MDE, both from its own runs.

``--design`` sets the runs per cell before any run of the study: the base's spreads, a cost pilot
(a few runs of every cell on the exploratory seed, their times alone), and the allocator
(``allocate``) within the plan's budget; it writes ``design.json`` and the ``[runs]`` table for the
plan. Without it: the study at the plan's counts, journaled (``--resume``; the compact
``runs.jsonl.gz`` is committed), into ``robustness.md``, ``robustness.csv``, ``robustness.png``
and ``drift.csv`` (how far the finer integrations drift from the paper's Euler: ``analysis.drift``). ``--quick``: a
smoke test into scratch, every verdict ``smoke``.

The package, one question per module: ``plan`` (the study's plan), ``cells``, ``decide`` (the
change per cell), ``design`` (the pilot and the allocator), ``report`` and ``cli``; the
integrations' drift is ``analysis.drift``.
"""

from analysis.robustness.cli import main
from analysis.robustness.design import allocate, design
from analysis.robustness.plan import OUT, PLAN, Study, load

__all__ = ["OUT", "PLAN", "Study", "allocate", "design", "load", "main"]
