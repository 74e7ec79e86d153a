"""Fig. 5 of Wang, Li & Lin (2013): BQSA on the cliff walk over alpha_b x gamma_b, (a) LE and (b) TS."""

from analysis.grid_figure import Grid

FIGURE = Grid(
    5,
    "cliffwalk",
    alpha_b=(0.1, 0.3, 0.5, 0.7, 0.9),
    gamma_b=(0.15, 0.35, 0.55, 0.75, 0.95),
    metrics=("LE", "TS"),
    paper_choice=(0.5, 0.95),
)
