"""The ledger (``analysis/report/ledger.csv``): one row per confirmatory run of any plan, on any
physics, appended in one write; read back into the report's table of every plan ever run."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from analysis.stats.confirmatory import SIZED_VERDICTS

LEDGER = Path(__file__).parents[1] / "report" / "ledger.csv"
LEDGER_FIELDS = (
    "date",
    "plan_sha256",
    "frozen_in",
    "seed",
    "physics",
    "claims",
    *SIZED_VERDICTS,
    "trends",
    "trends_replicated",
    "trends_reversed",
    "trends_no_effect",
    "trends_inconclusive",
    "wall_s",
)


def ledger_problem(path: Path) -> str | None:
    """Why ``path`` cannot take a ledger row (None: it can): a file that exists must be a ledger,
    its first line the ledger's header, so that no row is appended to a file that is not one."""
    if not path.exists():
        return None
    if not path.is_file():
        return f"--ledger {path} is not a file"
    with open(path, errors="replace") as fh:
        head = fh.readline().rstrip("\n")
    if head and head != ",".join(LEDGER_FIELDS):
        return f"--ledger {path} is not a ledger (its first line is not the ledger's header): nothing appended"
    return None


def read_ledger(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return list(csv.DictReader(io.StringIO(path.read_text())))


def append_ledger(path: Path, row: dict) -> None:
    """One row per confirmatory run; the header is written with the first. A single O_APPEND
    write: two runs at once cannot interleave their rows."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, LEDGER_FIELDS, lineterminator="\n")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        if os.fstat(fd).st_size == 0:
            w.writeheader()
        w.writerow({k: row.get(k, "") for k in LEDGER_FIELDS})
        os.write(fd, buf.getvalue().encode())
    finally:
        os.close(fd)


def ledger_lines(rows: list[dict]) -> list[str]:
    out = [
        "| date | plan sha256 | frozen in | physics | claims | replicated | larger | smaller | no effect | reversed "
        "| inconclusive | not testable | trends (replicated) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['date']} | `{r['plan_sha256'][:16]}` | `{(r['frozen_in'] or 'not frozen')[:10]}` | "
            f"{r['physics']} | {r['claims']} | {r['replicated']} | {r['larger']} | {r['smaller']} | "
            f"{r['no effect']} | {r['reversed']} | {r['inconclusive']} | {r['not testable here']} | "
            f"{r['trends']} ({r['trends_replicated']}) |"
        )
    return out + [""]
