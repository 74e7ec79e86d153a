"""The findings as figures, drawn from the csv files the README's findings block reads.

- ``claims-<physics>.png`` per primary physics: one panel per family (Tables 2, 4, 6, BQSA read as
  Eq. 9, and the trends of Figs. 5 and 13), a row per claim: our e with its interval, the paper's e
  with its own standard error (hollow), the no-effect margin as a grey band, the verdict as colour
  and word (rliable's interval plots).
- ``physics-delta.png``: Delta e = e_MuJoCo - e_equations per claim with its interval, each row's
  own change margin (plan v4: relative to the equations' e) as a grey bar.
- ``variants.png``: Delta e per claim and physics variant with its interval, the study's margin and
  each cell's power.

``python -m analysis.findings --write`` writes them beside its text. Each figure is made by a
function that returns the matplotlib figure and the rows it drew (``Drawn``), so a test can hold
the drawing to the csv.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

COLOURS = {
    "replicated": "#2a9d4b", "larger": "#1b6b33", "smaller": "#e08a1e", "no effect": "#7f7f7f",
    "reversed": "#c8302c", "inconclusive": "#6b8fbf", "not testable here": "#bbbbbb",
    "unchanged": "#2a9d4b", "weakened": "#e08a1e", "vanished": "#c8302c", "strengthened": "#1b6b33",
    "no base effect": "#bbbbbb",
}  # fmt: skip
FAMILIES = {
    "table2": "Cliff walk: Table 2 against 1",
    "table4": "Mountain car: Table 4 against 3",
    "table6": "Cart-pole: Table 6 against 5",
    "bqsa-eq9": "BQSA read as Eq. (9), secondary",
}


@dataclass(frozen=True)
class Row:
    """One drawn row: its label, the point and interval (None: not drawn), the verdict."""

    label: str
    x: float | None
    lo: float | None
    hi: float | None
    verdict: str


def _f(x: str) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def claim_rows(claims: list[dict], family: str) -> list[Row]:
    """A family's shift claims in the csv's order ("always" claims, a share of runs, are not on
    the e scale: left out, and named in the figure's note)."""
    rows = [r for r in claims if r["family"] == family and not r.get("control_share")]
    return [
        Row(r["id"], None, None, None, r["verdict"])
        if r["verdict"] == "not testable here"  # no interval was made: the plan said so before the runs
        else Row(r["id"], _f(r["effect"]), _f(r["ci_lo"]), _f(r["ci_hi"]), r["verdict"])
        for r in rows
    ]


def _panel(ax, rows: list[Row], paper=None, band=None, bars=None, right=None):
    """Rows top to bottom: the interval and point in the verdict's colour, the verdict (or ``right``)
    as a word at the right; ``paper``: (x, sd) per row, hollow; ``band``: a +-band behind all;
    ``bars``: a +-half-width per row behind it."""
    import matplotlib.transforms as mt

    n = len(rows)
    ys = list(range(n - 1, -1, -1))
    if band is not None:
        ax.axvspan(-band, band, color="#e6e6e6", zorder=0)
    ax.axvline(0, color="#999999", lw=0.8, zorder=1)
    words = mt.blended_transform_factory(ax.transAxes, ax.transData)
    for i, (y, r) in enumerate(zip(ys, rows)):
        c = COLOURS.get(r.verdict, "#333333")
        if bars is not None and bars[i] is not None:
            ax.barh(y, 2 * bars[i], left=-bars[i], height=0.7, color="#e6e6e6", zorder=0)
        if paper is not None and paper[i][0] is not None:
            px, psd = paper[i]
            ax.errorbar(px, y - 0.22, xerr=psd or None, fmt="o", mfc="white", mec="#555555", ecolor="#999999",
                        ms=4, lw=1, zorder=2)  # fmt: skip
        if r.x is not None:
            ax.plot([r.lo, r.hi], [y, y], color=c, lw=2.2, solid_capstyle="butt", zorder=3)
            ax.plot([r.x], [y], "o", color=c, ms=5, zorder=4)
        word = right[i] if right is not None else r.verdict
        ax.text(1.01, y, word, transform=words, va="center", fontsize=7.5, color=c)
    xs = [v for r in rows for v in (r.lo, r.hi, r.x) if v is not None]
    xs += [p[0] for p in paper or () if p[0] is not None] + [-(band or 0), band or 0]
    xs += [v for b in bars or () if b is not None for v in (-b, b)]
    pad = 0.06 * (max(xs) - min(xs) or 1)
    ax.set_xlim(min(xs) - pad, max(xs) + pad)  # the paper's whiskers may run past: its own sd, clipped
    ax.set_yticks(ys)
    ax.set_yticklabels([r.label for r in rows], fontsize=7.5)
    ax.set_ylim(-0.7, n - 0.3)
    ax.tick_params(axis="x", labelsize=7.5)
    ax.grid(axis="x", color="#eeeeee", lw=0.6)


def claims_figure(claims: list[dict], trends: list[dict], margin: float, trend_margin: float, title: str):
    """Per family one panel of its claims on the e scale; the trends on Kendall's tau. Returns
    (figure, {panel title: [Row, ...]})."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = {FAMILIES[f]: claim_rows(claims, f) for f in FAMILIES if claim_rows(claims, f)}
    trend_rows = [Row(r["id"], _f(r["tau"]), _f(r["ci_lo"]), _f(r["ci_hi"]), r["verdict"]) for r in trends]
    if trend_rows:
        panels["Figs. 5 and 13: better when alpha_b is smaller, gamma_b bigger"] = trend_rows
    heights = [len(rows) + 1.5 for rows in panels.values()]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.5, 0.21 * sum(heights) + 1.0), squeeze=False,
                             gridspec_kw={"height_ratios": heights})  # fmt: skip
    paper = {r["id"]: (_f(r["paper_e"]), _f(r["paper_sd"])) for r in claims}
    for ax, (name, rows) in zip(axes[:, 0], panels.items()):
        is_trend = rows is trend_rows
        _panel(ax, rows, paper=None if is_trend else [paper[r.label] for r in rows],
               band=trend_margin if is_trend else margin)  # fmt: skip
        ax.set_title(name, fontsize=9, loc="left")
        ax.set_xlabel("Kendall's tau" if is_trend else "e: share of the baseline's gap closed", fontsize=7.5)
    always = [r for r in claims if r.get("control_share")]
    note = "; ".join(f"{r['id']}: {float(r['effect']):.2f} of its runs optimal ({r['b']}: "
                     f"{float(r['control_share']):.2f})" for r in always)  # fmt: skip
    fig.suptitle(title, fontsize=10)
    fig.text(0.01, 0.003, "filled: ours with its interval; hollow: the paper's e ± its standard error; grey band: "
             f"no effect (|e| < {margin:g}; trends |tau| < {trend_margin:g})" + (f". {note}" if note else ""),
             fontsize=7, wrap=True)  # fmt: skip
    fig.tight_layout(rect=(0, 0.02, 0.9, 0.98))
    return fig, panels


def _delta_panel(name: str, drawn: list[Row], xlabel: str, title: str, width: float, **panel):
    """One panel of Delta e rows (``_panel``'s ``panel`` options: the margin as a band or bars, the
    words at the right); ``width``: the share of the figure the plot takes, the rest for the words."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 0.2 * len(drawn) + 1.4))
    _panel(ax, drawn, **panel)
    ax.set_xlabel(xlabel, fontsize=7.5)
    ax.set_title(title, fontsize=9, loc="left")
    fig.tight_layout(rect=(0, 0, width, 1))
    return fig, {name: drawn}


def delta_figure(rows: list[dict], change_margin: float):
    """Delta e per claim, each row's margin (change_margin x |the equations' e|) as its bar."""
    drawn = [Row(r["id"], _f(r["delta"]), _f(r["ci_lo"]), _f(r["ci_hi"]), r["verdict"]) for r in rows]
    bars = [abs(_f(r["e_base"]) or 0.0) * change_margin if r["verdict"] != "no base effect" else None for r in rows]
    title = f"From the equations to MuJoCo (plan v4: unchanged inside ±{change_margin:g} x the equations' e, grey)"
    return _delta_panel("physics", drawn, "Delta e = e_MuJoCo - e_equations (paired runs)", title, 0.88, bars=bars)


def variants_figure(rows: list[dict], margin: float):
    """Delta e per claim and variant, the study's absolute margin as a band, each cell's power."""
    drawn = [
        Row(f"{r['id']} · {r['variant']}", _f(r["delta"]), _f(r["ci_lo"]), _f(r["ci_hi"]), r["verdict"]) for r in rows
    ]
    words = [f"{r['verdict']}, power {_f(r['power']) or 0:.2f}" for r in rows]
    title = f"On MuJoCo's physics variants (robustness plan v1, archived: unchanged inside ±{margin:g}, grey)"
    xlabel = "Delta e = e_variant - e_base (paired runs)"
    return _delta_panel("variants", drawn, xlabel, title, 0.8, band=margin, right=words)


def figures(report: Path, variants: Path, plan) -> dict:
    """Every figure the committed reports give: file name -> (figure, drawn rows)."""
    out = {}
    margin, trend = plan.rule["margin"], plan.rule["trend_margin"]
    for physics, folder, on in (
        ("equations", report, "the paper's equations"),
        ("mujoco-native", report / "mujoco-native", "MuJoCo"),
    ):
        if (folder / "claims.csv").exists():
            trends = read(folder / "trends.csv") if (folder / "trends.csv").exists() else []
            title = "The held-out claims on " + on
            out[f"claims-{physics}.png"] = claims_figure(read(folder / "claims.csv"), trends, margin, trend, title)
    if (report / "mujoco-native" / "physics_delta.csv").exists():
        delta = read(report / "mujoco-native" / "physics_delta.csv")
        out["physics-delta.png"] = delta_figure(delta, plan.rule["change_margin"])
    if (variants / "robustness.csv").exists():
        from analysis.robustness import load as load_study

        out["variants.png"] = variants_figure(read(variants / "robustness.csv"), load_study().test["margin"])
    return out
