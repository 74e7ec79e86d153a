"""Where the physics matters: do the claims survive MuJoCo and its variants? ``python -m analysis.survival``.

Runs the campaign that ``analysis/survival.toml`` fixes, under plan v4's change rule
(``stats.confirmatory.relative_change``, margin ``change_margin`` x the base's e). A row is one of
plan v4's claims on a base physics and a changed one, run k of both on plan v4's seed (paired):

- a physics row: the equations (the base) against ``mujoco-native``, the cart-pole's claims;
- a variant cell: ``mujoco-native`` (the base) against one of ``bqlmj.variants`` on it.

The rows are sequential: ``looks`` equally spaced looks up to each row's runs per arm (the plan's
``[runs]``), O'Brien-Fleming z at alpha / m per family (a physics rows' family; a task's claims on
one variant); a row whose verdict is decided (unchanged, weakened, vanished, reversed,
strengthened) and not knife-edge at a look draws no more runs. Plan v4's confirmatory runs
(``report/``, ``report/mujoco-native/``) are borrowed, read and never written.

``--design`` sets the runs per row before any run of the campaign: a cost pilot (a few runs of every
arm on the exploratory seed, timed in thread CPU in this process, so that the machine's load cannot
skew them; steps per run from the paired pilot runs against the base's journal), each row's power
for both of its outcomes (the effect kept: "unchanged"; lost: "vanished" or "reversed") from the
base's spreads, and the plan's budget; it writes ``design.json`` and the ``[runs]`` table. Without
it: the campaign, journaled (``--resume``; the compact ``runs.jsonl.gz`` and ``session.json`` are
committed between sittings), into ``survival.md``, ``survival.csv`` and ``survival.png``.
``--quick``: a smoke test into scratch, every verdict ``smoke``.

The package, one question per module: ``plan`` (the rows and the campaign's plan), ``cells``,
``decide`` (the looks and each row's verdict), ``design`` (the pilot, the powers, the runs),
``report`` and ``cli``.
"""

from analysis.survival.cells import arms, contexts
from analysis.survival.cli import main
from analysis.survival.decide import run_looks
from analysis.survival.design import cost_per_run, row_powers
from analysis.survival.plan import HERE, OUT, PLAN, Row, Survival, load

__all__ = [
    "HERE",
    "OUT",
    "PLAN",
    "Row",
    "Survival",
    "arms",
    "contexts",
    "cost_per_run",
    "load",
    "main",
    "row_powers",
    "run_looks",
]
