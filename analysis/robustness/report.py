"""The report: ``robustness.md``, ``robustness.csv`` and ``robustness.png``."""

from __future__ import annotations

import hashlib
import os
import platform
from pathlib import Path

import numpy as np

from analysis.common import flat_row, fmt, panel_grid, save_png, shown
from analysis.drift import drift_lines
from analysis.robustness.plan import SMOKE, QUICK, Study
from analysis.stats.confirmatory import CHANGE_VERDICTS
from bqlmj import tasks


CODE = {
    "unchanged": "=",
    "weakened": "-",
    "vanished": "0",
    "reversed": "R",
    "strengthened": "+",
    "inconclusive": "?",
    "not testable here": "T",
    SMOKE: "S",
}


def csv_row(r: dict) -> dict:
    """A cell's row for robustness.csv: the runs per arm as base_runs_a, _b and variant_runs_a, _b."""
    n = r["n"]
    rest = {k: v for k, v in r.items() if k != "n"}
    return flat_row({"id": r["id"], "variant": r["variant"], "base_runs": n[:2], "variant_runs": n[2:], **rest})


def preset_sha256(name: str) -> str:
    from bqlmj.config import preset_path

    return hashlib.sha256(preset_path(name).read_bytes()).hexdigest()


def limit_of(r: dict, design: dict, margin: float) -> str:
    """What limits a cell, from the design (``design.json``'s cell: its runs, need and limit) and
    its base effect: the budget's cut, the base's own runs, a base effect inside the margin."""
    d = design.get((r["id"], r["variant"]))
    words = []
    if d is not None and d["limit"] == "budget":
        words.append(f"budget: {d['runs']} of the {fmt(d['need'])} runs it needs")
    elif d is not None and d["limit"] == "base":
        words.append("the base's runs: no count reaches the power")
    if np.isfinite(r["e_base"]) and r["e_base"] < margin:
        words.append(f"base e {fmt(r['e_base'], 2)} inside ±{margin}: unchanged cannot exclude vanished")
    return "; ".join(words) or "–"


def cell_lines(rows: list[dict], study: Study, design: dict) -> list[str]:
    lines = [
        "| claim | variant | runs base, variant (A; B) | e base [interval] | e variant [interval] | "
        "Delta e [interval] | verdict | power | MDE | limit |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        n = r["n"]
        lines.append(
            f"| {r['id']} | {r['variant']} | {n[0]}, {n[2]}; {n[1]}, {n[3]} | {fmt(r['e_base'], 3)} "
            f"[{fmt(r['base_ci'][0], 3)}, {fmt(r['base_ci'][1], 3)}] | {fmt(r['e_changed'], 3)} "
            f"[{fmt(r['changed_ci'][0], 3)}, {fmt(r['changed_ci'][1], 3)}] | {fmt(r['delta'], 3)} "
            f"[{fmt(r['ci'][0], 3)}, {fmt(r['ci'][1], 3)}] | **{r['verdict']}** | {fmt(r['power'], 2)} | "
            f"{fmt(r['mde'], 3)} | {limit_of(r, design, study.test['margin'])} |"
        )
    return lines


def caveat_lines(rows: list[dict], study: Study, design: dict) -> list[str]:
    """What this study's rule cannot tell, counted from its own cells."""
    margin = study.test["margin"]
    small = [r for r in rows if np.isfinite(r["e_base"]) and 0 < r["e_base"] < margin]
    blind = [r for r in small if r["verdict"] == "unchanged" and r["ci"][0] <= -r["e_base"]]
    cut = [r for r in rows if design.get((r["id"], r["variant"]), {}).get("limit") == "budget"]
    runs = sorted({design[(r["id"], r["variant"])]["runs"] for r in cut})
    return [
        "## What this rule cannot tell\n",
        f"- **Unchanged is an absolute margin** (|Delta e| < {margin}), but {len({r['id'] for r in small})} of the "
        f"{len({r['id'] for r in rows})} claims have a base effect below it ({len(small)} cells): there an effect "
        f"that vanished (Delta e = -e_base) can still read unchanged. {len(blind)} of the unchanged intervals "
        "hold the whole loss of the effect. Plan v4's rule takes a margin relative to the base effect instead.",
        "- **The power printed** is Pr(Delta e's upper limit < 0) if the effect vanished, Phi(e_base / sd - z): "
        "the chance of seeing a loss, not of the verdict 'vanished', which also asks the variant's e inside the "
        "margin.",
        f"- **The budget cut {len(cut)} cells** to {', '.join(map(str, runs)) or '–'} runs per arm (the "
        "`limit` column; `design.json` has each cell's need): their power and MDE are those of the runs they got.",
        "",
    ]


def matrix_lines(rows: list[dict], study: Study) -> list[str]:
    """Claims x variants at a glance: the verdict's code and Delta e."""
    out = []
    for task in dict.fromkeys(r["task"] for r in rows):
        vs = list(dict.fromkeys(r["variant"] for r in rows if r["task"] == task))
        out += [f"| {task} | " + " | ".join(vs) + " |", "|---|" + "---|" * len(vs)]
        for cid in dict.fromkeys(r["id"] for r in rows if r["task"] == task):
            got = {r["variant"]: r for r in rows if r["id"] == cid}
            out.append(
                f"| {cid} | "
                + " | ".join(f"**{CODE[got[v]['verdict']]}** {fmt(got[v]['delta'], 2)}" if v in got else "" for v in vs)
                + " |"
            )
        out.append("")
    return out


def figure(rows: list[dict], path: Path) -> None:
    """Per claim, e with its interval on the base and on each variant: a claim whose effect survives
    keeps its bars above 0 and level with the base's."""
    ids = list(dict.fromkeys(r["id"] for r in rows))
    fig, panels = panel_grid(len(ids), 3, (3.6, 2.9))
    for ax, cid in zip(panels.flat, ids):
        mine = [r for r in rows if r["id"] == cid]
        names = ["base", *(r["variant"] for r in mine)]
        e = [mine[0]["e_base"], *(r["e_changed"] for r in mine)]
        ci = [mine[0]["base_ci"], *(r["changed_ci"] for r in mine)]
        x = np.arange(len(names))
        for i, (ei, (lo, hi)) in enumerate(zip(e, ci)):
            colour = "black" if i == 0 else "C0" if mine[i - 1]["verdict"] in ("unchanged", SMOKE) else "C3"
            if np.isfinite(ei):
                ax.errorbar([i], [ei], yerr=[[ei - lo], [hi - ei]], fmt="o", ms=4, capsize=3, color=colour)
        ax.axhline(0.0, color="k", lw=0.6)
        if np.isfinite(e[0]):
            ax.axhline(e[0], color="0.6", lw=0.6, ls="--")
        ax.set_xticks(x, names, fontsize=7, rotation=25)
        ax.set_title(cid, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    for row in panels:
        row[0].set_ylabel("e (share of the gap closed)", fontsize=8)
    fig.suptitle("e on the base and on each variant [interval at 1 - 0.05/m]; red: not unchanged", fontsize=9)
    fig.tight_layout()
    save_png(fig, path, dpi=110, stamp=True)


def report(
    study: Study, rows: list[dict], drifts: list[dict], made: dict, argv, frozen, quick: bool, design: dict
) -> str:
    """The study's page; ``design``: (claim, variant) -> its cell of ``design.json`` (empty without one)."""
    base = study.base_plan
    test = study.test
    decided = [r for r in rows if r["verdict"] not in ("inconclusive", "not testable here", SMOKE)]
    powered = [r for r in rows if np.isfinite(r["power"]) and r["power"] >= test["power"]]
    families = ", ".join(f"{t} {study.m(t)}" for t in study.variants)
    cut = sum(p["ended"] != "finished" for p in made["parts"])
    tally = {v: sum(r["verdict"] == v for r in rows) for v in CHANGE_VERDICTS if any(r["verdict"] == v for r in rows)}
    head = (
        f"**Smoke test (`--quick`)**: {QUICK['runs']} runs per arm, small budgets, a few cells; every verdict reads "
        f"`{SMOKE}`. Not evidence.\n"
        if quick
        else "**The variant study under its plan**: claims, variants, families, rule and runs per cell were "
        "committed before these runs.\n"
    )
    lines = [
        "# Do the backward-Q claims survive MuJoCo's physics variants?\n",
        head,
        f"Plan `{study.path.name}` sha256 `{study.sha256}`, "
        + (f"frozen in commit `{frozen}`." if frozen else "**not committed as it is** (not frozen).")
        + "  ",
        f"Base: plan v3 (`{base.path.name}` sha256 `{base.sha256[:16]}…`), its confirmatory run on "
        f"`{study.doc['physics']}` (`{shown(study.base_dir)}/`); preset `{base.doc['preset']}` "
        f"(sha256 `{preset_sha256(base.doc['preset'])[:16]}…`); seed {base.seed} (plan v3's): run k of every "
        "cell uses SeedSequence(seed, spawn_key=(k,)) on the base and on every variant, so they pair.  ",
        f"Command: `python -m analysis.robustness {' '.join(argv)}`  ",
        f"Runs made {made['parts'][0]['start']} to {made['parts'][-1]['end']}: {made['runs']} runs in "
        f"{made['wall_s']} s wall over {len(made['parts'])} part(s) ({cut} cut and resumed) on "
        f"{platform.machine()}, {os.cpu_count()} "
        f"cores, Python {platform.python_version()}; load average {', '.join(str(p['load']) for p in made['parts'])} "
        f"at the parts' ends; workers {', '.join(str(p['workers']) for p in made['parts'])}.\n",
        "## Verdicts\n",
        f"{len(rows)} cells (claim x variant): {tally}. Decided: {len(decided)}. Power >= {test['power']} "
        f'against "the base effect vanished": {len(powered)} of {len(rows)}.\n',
        "How to read: e is plan v3's effect, the share of the baseline's gap to the metric's best value that "
        "the backward-Q method closes. Delta e = e_variant - e_base, from one paired bootstrap (each arm's run "
        "indices drawn once for base and variant; the base's extra runs apart), every interval estimate ± z · "
        f"sd at 1 - {test['alpha']}/m, m the task's claims on a variant ({families}). "
        f"Verdicts (`stats.confirmatory.change_verdict`, in this order): reversed (Delta e < 0 shown, the "
        f"base's e > 0 shown, the variant's e < 0 shown); vanished (Delta e < 0 shown, the base's e > 0 shown, "
        f"the variant's inside ±{test['margin']} and not above 0); unchanged (Delta e inside ±{test['margin']}); "
        "weakened (Delta e < 0 shown); strengthened (Delta e > 0 shown); inconclusive. Power: Pr(Delta e's "
        "interval excludes 0 below) if the base effect vanished, Phi(e_base / sd - z), at this cell's own sd "
        f"of Delta e; MDE: the least |Delta e| detected with power {test['power']}, (z + z_power) · sd.\n",
        *matrix_lines(rows, study),
        "Codes: **=** unchanged, **-** weakened, **0** vanished, **R** reversed, **+** strengthened, **?** "
        "inconclusive, **T** not testable here.\n",
        "![e on the base and on each variant](robustness.png)\n",
        "## Every cell\n",
        *cell_lines(rows, study, design),
        "",
        "Variants: "
        + "; ".join(f"`{v}`: {tasks.get(t).physics.variants[v].title}" for t, vs in study.variants.items() for v in vs)
        + ".\n",
    ]
    lines += caveat_lines(rows, study, design)
    lines += drift_lines(drifts)
    return "\n".join(lines) + "\n"
