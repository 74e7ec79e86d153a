"""analysis.findings_figures: the findings drawn, held to the csv files they come from."""

import csv
import math
import shutil

import pytest

from analysis import findings, findings_figures as ff
from analysis.plan import load as load_plan
from analysis.robustness import OUT as VARIANTS

REPORT = findings.REPORT


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(x):
    try:
        v = float(x)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


@pytest.fixture(scope="module")
def figures():
    out = ff.figures(REPORT, VARIANTS, load_plan())
    yield out
    import matplotlib.pyplot as plt

    plt.close("all")


def test_every_committed_report_has_its_figure(figures):
    assert sorted(figures) == ["claims-equations.png", "claims-mujoco-native.png", "physics-delta.png", "variants.png"]


@pytest.mark.parametrize("physics, folder", [("equations", ""), ("mujoco-native", "mujoco-native")])
def test_claims_figure_rows_are_the_claims_csv(figures, physics, folder):
    """Every shift claim of claims.csv, family by family in its order, with its e and interval
    (none for "not testable here"), then every trend of trends.csv with its tau."""
    _, panels = figures[f"claims-{physics}.png"]
    claims, trends = read(REPORT / folder / "claims.csv"), read(REPORT / folder / "trends.csv")
    drawn = [r for rows in panels.values() for r in rows]
    want = [r for f in ff.FAMILIES for r in claims if r["family"] == f and not r.get("control_share")] + trends
    assert [r.label for r in drawn] == [r["id"] for r in want]
    for d, r in zip(drawn, want):
        assert d.verdict == r["verdict"]
        if r["verdict"] == "not testable here":
            assert d.x is None
        else:
            assert (d.x, d.lo, d.hi) == tuple(
                number(r[k]) for k in ("tau" if "tau" in r else "effect", "ci_lo", "ci_hi")
            )


def test_delta_and_variants_rows_are_their_csv(figures):
    for name, path, label in (
        ("physics-delta.png", REPORT / "mujoco-native" / "physics_delta.csv", lambda r: r["id"]),
        ("variants.png", VARIANTS / "robustness.csv", lambda r: f"{r['id']} · {r['variant']}"),
    ):
        (rows,) = figures[name][1].values()
        want = read(path)
        assert [(d.label, d.x, d.lo, d.hi, d.verdict) for d in rows] == [
            (label(r), number(r["delta"]), number(r["ci_lo"]), number(r["ci_hi"]), r["verdict"]) for r in want
        ]


def test_what_is_drawn_is_the_rows(figures):
    """On every panel: the row labels top to bottom, each interval a line from lo to hi at its row,
    and the word at its right that begins with the verdict."""
    for name, (fig, panels) in figures.items():
        axes = [ax for ax in fig.axes if ax.get_yticks().size]
        assert len(axes) == len(panels), name
        for ax, rows in zip(axes, panels.values()):
            labels = [t.get_text() for t in ax.get_yticklabels()]
            assert labels == [r.label for r in rows], name
            lines = {
                float(line.get_ydata()[0]): tuple(map(float, line.get_xdata()))
                for line in ax.lines
                if len(line.get_xdata()) == 2 and line.get_ydata()[0] == line.get_ydata()[1]
            }
            words = {float(t.get_position()[1]): t.get_text() for t in ax.texts}
            for y, r in zip(range(len(rows) - 1, -1, -1), rows):
                assert words[y].startswith(r.verdict), (name, r)
                if r.x is not None:
                    assert lines[y] == (r.lo, r.hi), (name, r)
                    assert ff.COLOURS[r.verdict] in {line.get_color() for line in ax.lines if line.get_ydata()[0] == y}
                else:
                    assert y not in lines


def test_write_draws_the_figures_beside_the_readme_it_writes(tmp_path):
    """--write with another README puts the figures where that page's links point, never into
    the clone's report (a test writes only into scratch)."""
    committed = {p.name: p.stat().st_mtime_ns for p in (REPORT / "findings").iterdir()}
    readme, doc = tmp_path / "README.md", tmp_path / "physics.md"
    shutil.copy(findings.ROOT / "README.md", readme)
    shutil.copy(findings.PHYSICS_DOC, doc)
    assert findings.main(["--write", "--readme", str(readme), "--physics-doc", str(doc)]) == 0
    written = sorted(p.name for p in (tmp_path / "analysis" / "report" / "findings").iterdir())
    assert written == sorted(committed)
    assert all(f"({findings.FIGURES.as_posix()}/{n})" in readme.read_text() for n in written)
    assert {p.name: p.stat().st_mtime_ns for p in (REPORT / "findings").iterdir()} == committed
