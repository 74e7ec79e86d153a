"""The confirmatory reproduction under the frozen plan: ``python -m analysis.confirm``.

Runs every claim and trend of ``analysis/plan.toml`` at the plan's run counts, on the seed
its sha256 fixes, decides each with the plan's rule (``analysis/stats/confirmatory.py``: sized verdicts
on the baseline's gap, Bonferroni within each family) and writes ``REPRODUCTION.md``,
``claims.csv``, ``trends.csv`` and Tables 1-6 into ``--out``, and a row into the ledger
(``analysis/report/ledger.csv``). ``--exploratory`` runs the same claims on the
exploratory seed at the paper's run counts and writes ``power.csv``: each claim's power
there and the runs it needs for the plan's power, with the counts that fit the plan's
budget (how the plan's counts were set). ``--quick`` is a smoke test into scratch.

The package, one question per module: ``kinds`` (each kind of claim: its runs, decision, needs and
table row), ``session`` (run counts, looks, cells), ``allocate`` (the plan's counts from the
exploratory runs), ``ledger``, ``report`` and ``cli``.
"""

from analysis.confirm.allocate import allocate
from analysis.confirm.cli import main
from analysis.confirm.kinds import KINDS, TREND, decide_claim, decide_claims, decide_trends, kind
from analysis.confirm.ledger import LEDGER, LEDGER_FIELDS
from analysis.confirm.report import how_to_read, report, rows_sha256, table_lines, trend_lines
from analysis.confirm.session import TABLES, Session

__all__ = [
    "KINDS",
    "LEDGER",
    "LEDGER_FIELDS",
    "TABLES",
    "TREND",
    "Session",
    "allocate",
    "decide_claim",
    "decide_claims",
    "decide_trends",
    "how_to_read",
    "kind",
    "main",
    "report",
    "rows_sha256",
    "table_lines",
    "trend_lines",
]
