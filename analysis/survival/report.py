"""The report: ``survival.md``, ``survival.csv`` and ``survival.png``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.common import fmt, panel_grid, save_png, shown
from analysis.stats.confirmatory import CHANGE_VERDICTS_V4
from analysis.survival.cells import looks_of
from analysis.survival.decide import BOOT_SEEDS, BOOT_DRAWS
from analysis.survival.plan import MUJOCO, SMOKE, QUICK, STOPS, Survival
from bqlmj import tasks


CODE = {
    "unchanged": "=",
    "weakened": "-",
    "vanished": "0",
    "reversed": "R",
    "strengthened": "+",
    "no base effect": "·",
    "inconclusive": "?",
    "not testable here": "T",
    SMOKE: "S",
}


def limit_of(r: dict, planned: dict) -> str:
    """What stopped an undecided row: no base effect, the budget's cut, max_runs, or its runs' power."""
    if r["verdict"] in STOPS:
        return "–"
    d = planned.get((r["id"], r["variant"]), {})
    words = []
    if r["verdict"] == "no base effect":
        words.append("the base's interval holds 0")
    if d.get("limit") == "budget":
        words.append(f"budget: {d['runs']} of the {fmt(d['need'])} runs per arm it needs")
    elif d.get("limit") == "max_runs":
        words.append("no count up to max_runs reaches the power")
    words.append(f"MDE {fmt(r['mde'], 3)} at {min(r['n'])} runs")
    return "; ".join(words)


def row_lines(rows: list[dict], planned: dict) -> list[str]:
    iv = lambda ci: f"[{fmt(ci[0], 3)}, {fmt(ci[1], 3)}]"  # noqa: E731
    lines = [
        "| claim | change | m | runs per arm | look | e base [interval] | e changed [interval] | holds | "
        "Delta e [interval] | ±M | power kept, lost | distance | verdict | bootstrap agrees | what limits it |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['id']} | {r['variant']} | {r['m']} | {min(r['n'])} | {r['look']} of {r['looks']} | "
            f"{fmt(r['e_base'], 3)} {iv(r['base_ci'])} | {fmt(r['e_changed'], 3)} {iv(r['changed_ci'])} | "
            f"{'yes' if r['holds'] else 'no'} | {fmt(r['delta'], 3)} {iv(r['ci'])} | "
            f"{fmt(r['rel_margin'] * r['e_base'], 2)} | {fmt(r['power_kept'], 2)}, {fmt(r['power_lost'], 2)} | "
            f"{fmt(r['distance'], 2)} | **{r['verdict']}**{' ‡' if r['knife_edge'] else ''} | "
            f"{fmt(r['bootstrap_agrees'], 2)} | {limit_of(r, planned)} |"
        )
    return lines


def matrix_lines(rows: list[dict]) -> list[str]:
    """Claims x changes at a glance, per task: the verdict's code and Delta e."""
    out = []
    for task in dict.fromkeys(r["task"] for r in rows):
        mine = [r for r in rows if r["task"] == task]
        vs = list(dict.fromkeys(r["variant"] for r in mine))
        out += [f"| {task} | " + " | ".join(vs) + " |", "|---|" + "---|" * len(vs)]
        for cid in dict.fromkeys(r["id"] for r in mine):
            got = {r["variant"]: r for r in mine if r["id"] == cid}
            cells = (f"**{CODE[got[v]['verdict']]}** {fmt(got[v]['delta'], 2)}" if v in got else "" for v in vs)
            out.append(f"| {cid} | " + " | ".join(cells) + " |")
        out.append("")
    return out


COLOUR = {"unchanged": "C0", "weakened": "C3", "vanished": "C3", "reversed": "C3", "strengthened": "C2"}


def figure(rows: list[dict], path: Path) -> None:
    """Per claim, e with its interval on each physics it was run on: the equations and mujoco-native
    (a physics row's two sides; else a variant cell's base, the one with the most runs) and each
    variant; a change's point is coloured by its row's verdict (blue unchanged, red weakened,
    vanished or reversed, green strengthened, black undecided)."""
    ids = list(dict.fromkeys(r["id"] for r in rows))
    fig, panels = panel_grid(len(ids), 4, (3.4, 2.8))
    for ax, cid in zip(panels.flat, ids):
        mine = [r for r in rows if r["id"] == cid]
        phys = next((r for r in mine if r["variant"] == MUJOCO), None)
        bases = sorted((r for r in mine if r["variant"] != MUJOCO), key=lambda r: -min(r["n"]))
        points = []  # (label, e, interval, colour)
        if phys is not None:
            points += [("equations", phys["e_base"], phys["base_ci"], "0.4")]
            points += [(MUJOCO, phys["e_changed"], phys["changed_ci"], COLOUR.get(phys["verdict"], "k"))]
        elif bases:
            points += [(MUJOCO, bases[0]["e_base"], bases[0]["base_ci"], "0.4")]
        points += [
            (r["variant"], r["e_changed"], r["changed_ci"], COLOUR.get(r["verdict"], "k"))
            for r in mine
            if r["variant"] != MUJOCO
        ]
        for i, (_, e, (lo, hi), colour) in enumerate(points):
            if np.isfinite(e) and np.isfinite(lo) and np.isfinite(hi):
                ax.errorbar([i], [e], yerr=[[e - lo], [hi - e]], fmt="o", ms=4, capsize=3, color=colour)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xticks(range(len(points)), [p[0] for p in points], fontsize=7, rotation=25)
        ax.set_title(cid, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    for row in panels:
        row[0].set_ylabel("e (share of the gap closed)", fontsize=8)
    fig.suptitle("e on each physics [interval at its row's z]; blue unchanged, red lost, black undecided", fontsize=9)
    fig.tight_layout()
    save_png(fig, path, dpi=110, stamp=True)


def report(s: Survival, rows: list[dict], made: dict, again: list, frozen, quick: bool, planned: dict) -> str:
    base, test = s.base, s.test
    rel, looks = base.rule["change_margin"], looks_of(s, quick)
    tally = {v: sum(r["verdict"] == v for r in rows) for v in (*CHANGE_VERDICTS_V4, SMOKE)}
    parts = made["parts"]
    kinds = (
        ("physics rows (the equations to mujoco-native)", [r for r in rows if r["variant"] == MUJOCO]),
        *(
            (
                f"{t} variant cells (mujoco-native to a variant)",
                [r for r in rows if r["task"] == t and r["variant"] != MUJOCO],
            )
            for t in dict.fromkeys(r["task"] for r in rows)
        ),
    )
    head = (
        f"**Smoke test (`--quick`)**: {QUICK['runs']} runs per arm, small budgets, {len(rows)} rows; every verdict "
        f"reads `{SMOKE}`. Not evidence.\n"
        if quick
        else "**The campaign under its plan**: rows, families, rule, looks and runs per row were committed before "
        "these runs.\n"
    )
    families = ", ".join(f"{f} {s.m(f)}" for f in dict.fromkeys(r.family for r in s.rows))
    lines = [
        "# Where the physics matters: the claims on MuJoCo and its variants\n",
        head,
        f"Plan `{s.path.name}` sha256 `{s.sha256}`, "
        + (f"frozen in commit `{frozen}`." if frozen else "**not committed as it is** (not frozen).")
        + "  ",
        f"Base plan: v{base.doc.get('version', '?')} (`{base.path.name}` sha256 `{base.sha256[:16]}…`), its rule and "
        f"preset `{base.doc['preset']}`; seed {base.seed}: run k of every cell uses SeedSequence(seed, "
        "spawn_key=(k,)) on both sides of a row, so they pair. Borrowed, read only: "
        f"`{shown(s.folder('equations'))}/` and `{shown(s.folder(MUJOCO))}/`.  ",
        f"To regenerate this page from the journal, with no new run: `python -m analysis.survival {' '.join(again)}`  ",
        f"Runs made {parts[0]['start']} to {parts[-1]['end']}: {made['runs']} runs in {made['wall_s']} s wall over "
        f"{len(parts)} part(s), workers {', '.join(str(p.get('workers', '?')) for p in parts)}, load "
        f"{', '.join(str(p.get('load', '?')) for p in parts)} at the parts' ends; commits "
        f"{', '.join(dict.fromkeys(p.get('commit') or '?' for p in parts))} (`session.json`).\n",
        "## Verdicts\n",
        f"{len(rows)} rows: " + ", ".join(f"{k} {v}" for k, v in tally.items() if v) + ".\n",
        *(
            f"- {name}: {sum(r['verdict'] in STOPS for r in mine)} of {len(mine)} decided; holds on the changed "
            f"physics {sum(bool(r['holds']) for r in mine)} of {len(mine)}."
            for name, mine in kinds
            if mine
        ),
        "",
        "How to read: e is plan v4's effect, the share of the baseline's gap to the metric's best value that the "
        "backward-Q method closes, on the row's base (the equations for a physics row, mujoco-native for a variant) "
        "and on its change. Delta e = e changed - e base, run k of both sides paired; sds in closed form "
        "(`stats.confirmatory.change_sds`), no resampling. Every interval at the look's O'Brien-Fleming z "
        f"for 1 - {fmt(test['alpha'])}/m over {looks} look(s), m the row's family ({families}). The rule "
        f"(`stats.confirmatory.relative_verdicts`, margin M = {fmt(rel)} x the base's e, first match): no base "
        "effect (the base's interval holds 0), reversed, vanished (Delta e < 0 shown, the changed e inside ±M), "
        f"unchanged (Delta e inside ±M: losing {fmt(rel)} of the effect is excluded), weakened, strengthened, "
        "inconclusive. Holds: the changed e's interval excludes 0. A row closes at the first look whose verdict "
        "is decided and not knife-edge (‡: within the sd's own error of a boundary). Power (simulated by the "
        "rule at the row's own sds): of 'unchanged' if the effect is kept, of 'vanished or reversed' if it is "
        f"lost. Distance: to the nearest boundary, in sd units. Bootstrap agrees: the share of {BOOT_SEEDS} paired "
        f"bootstraps ({BOOT_DRAWS} draws each, seeds 0-{BOOT_SEEDS - 1}) whose sds, in place of the closed form's, "
        "give the same verdict at the row's closing look (a check of the verdict; it decides nothing).\n",
        *matrix_lines(rows),
        "Codes: **=** unchanged, **-** weakened, **0** vanished, **R** reversed, **+** strengthened, **·** no base "
        "effect, **?** inconclusive, **T** not testable here.\n",
        "![e on the base and on each change](survival.png)\n",
        "## Every row\n",
        *row_lines(rows, planned),
        "",
        "Changes: `mujoco-native`: MuJoCo's own mj_step (semi-implicit Euler) against Eqs. (13)-(16); "
        + "; ".join(
            f"`{v}`: {tasks.get(t).physics.variants[v].title}" for t, vs in s.doc["variants"].items() for v in vs
        )
        + ".\n",
    ]
    return "\n".join(lines) + "\n"
