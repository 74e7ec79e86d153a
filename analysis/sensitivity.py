"""Sensitivity of the claims to the choices the paper leaves open.

Each alternative changes one choice for the methods it concerns (the others keep their
runs); the claims are re-evaluated and every verdict that changes is listed. Run on the
``equations`` physics (the choices are not physics) with the paper's run counts, on the
cliff walk and the mountain car; the cart-pole's temperature and initial Q are the
subject of ``cartpole_gap.py``, which runs those alternatives for Q-learning and Sarsa.
"""

from __future__ import annotations

from dataclasses import replace

from analysis import claims as C
from bqlmj import methods

ALL = ("q", "sarsa", "adaptive-q", "sa-q", "eql", "esl")
SCHEDULED = ("q", "sarsa", "sa-q")
ALTERNATIVES = [  # (name, overrides per task, the base methods it concerns)
    (
        "temperature decays faster (t_decay 0.95)",
        {"cliffwalk": {"t_decay": 0.95}, "mountaincar": {"t_decay": 0.95}},
        SCHEDULED,
    ),
    (
        "temperature decays slower (t_decay 0.995)",
        {"cliffwalk": {"t_decay": 0.995}, "mountaincar": {"t_decay": 0.995}},
        SCHEDULED,
    ),
    ("initial Q = 1 (optimistic) instead of 0", {"cliffwalk": {"q_init": 1.0}, "mountaincar": {"q_init": 1.0}}, ALL),
    (
        "fuzzy balancer: narrower memberships (qtilde_high / 2, dv_width / 2)",
        {"cliffwalk": {"qtilde_high": 5.0, "dv_width": 0.5}, "mountaincar": {"qtilde_high": 5.0, "dv_width": 0.5}},
        ("eql", "esl"),
    ),
    (
        "fuzzy balancer: consequents T 0.2 / 0.02 instead of 0.5 / 0.05",
        {"cliffwalk": {"t_low": 0.2, "t_vlow": 0.02}, "mountaincar": {"t_low": 0.2, "t_vlow": 0.02}},
        ("eql", "esl"),
    ),
    (
        "adaptive-q: TH_P 10, TH_N -10, C 10, beta 2, k 2",
        {
            "cliffwalk": dict(th_p=10.0, th_n=-10.0, adaptive_c=10.0, beta=2.0, k=2.0),
            "mountaincar": dict(th_p=10.0, th_n=-10.0, adaptive_c=10.0, beta=2.0, k=2.0),
        },
        ("adaptive-q",),
    ),
]


def _cell_for(ctx, overrides, concerned):
    def cell_for(task, method, **over):
        o = overrides.get(task, {})
        if o and methods.get(method)[0].name in concerned:
            return ctx.cell(task, method, **{**o, **over})
        return ctx.cell(task, method, **over)

    return cell_for


def _ctx(ctx):
    return replace(ctx, physics="equations")


def cells(ctx):
    ctx = _ctx(ctx)
    out = C.cells(ctx)
    for _, overrides, concerned in ALTERNATIVES:
        out += C.cells(ctx, _cell_for(ctx, overrides, concerned))
    return out


def report(ctx, store) -> str:
    ctx = _ctx(ctx)
    base = {r["claim"].split(" than ")[0]: r for r in C.evaluate(ctx, store)}
    lines = [
        "### Sensitivity to the paper's open choices (equations physics)\n",
        f"Each alternative changes one choice of the preset `{ctx.preset}` for the methods it concerns; "
        "verdicts compared as if every claim were held out.\n",
        "| alternative | verdicts changed (claim: default -> alternative) |",
        "|---|---|",
    ]
    for name, overrides, concerned in ALTERNATIVES:
        changed = []
        for r in C.evaluate(ctx, store, _cell_for(ctx, overrides, concerned)):
            key = r["claim"].split(" than ")[0]
            if key in base and base[key]["held_out_verdict"] != r["held_out_verdict"]:
                changed.append(f"{r['claim']}: {base[key]['held_out_verdict']} -> {r['held_out_verdict']}")
        lines.append(f"| {name} | {'; '.join(changed) if changed else 'none'} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    from analysis.common import section_only

    raise SystemExit(section_only("sensitivity", __doc__))
